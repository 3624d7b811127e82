/* What a frame is rendered with and what it reports, shared by the OpenCL
   renderer (raycast.c) and the CPU reference (reference.c). */
#ifndef LC_RENDER_H
#define LC_RENDER_H

#include <stdint.h>

#include "lodcast.h"

/* The level of block `index` (row-major) under opt, checked against b; -1 when
   the block is culled. */
int lc_render_block_level(const lc_RenderOptions *opt, const lc_Brick *b, uint32_t index, int *level,
                          lc_Err *err);

/* For tests: with on = 0, r takes every sample the general way (II weighs all 8
   blocks everywhere, only culled blocks are skipped), the path that the
   shortcuts (margins, uniform neighbourhoods, empty-space skipping) must agree
   with. On by default. */
void lc_renderer_set_shortcuts(lc_Renderer *r, int on);

/* World length of one step: opt->step times the smallest spacing. */
double lc_render_step_world(const lc_RenderOptions *opt, const lc_BrickHeader *h);

/* LC_E_USAGE when a step is longer than the volume's diagonal (every ray
   could then pass between two samples), naming that length. */
int lc_render_check_step(const lc_RenderOptions *opt, const lc_BrickHeader *h, lc_Err *err);

#endif
