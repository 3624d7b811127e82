/* What a frame is rendered with and what it reports, shared by the OpenCL
   renderer (raycast.c) and the CPU reference (reference.c). */
#ifndef LC_RENDER_H
#define LC_RENDER_H

#include <stdint.h>

#include "lodcast.h"

/* The level of each block (row-major) under opt, checked against b: culled[i]
   is 1 when block i is culled, which keeps its coarsest level in levels[i] (one
   voxel in the atlas, so II next to it reads a real value); per_level
   (LC_MAX_LEVELS counts) and *nculled count the blocks. LC_E_RANGE names the
   first block whose level b does not have. */
int lc_render_levels(const lc_RenderOptions *opt, const lc_Brick *b, uint8_t *levels, uint8_t *culled,
                     uint32_t *per_level, uint32_t *nculled, lc_Err *err);

/* For tests: with on = 0, r takes every sample the general way (II weighs all 8
   blocks everywhere, only culled blocks are skipped), the path that the
   shortcuts (margins, uniform neighbourhoods, empty-space skipping) must agree
   with. On by default. */
void lc_renderer_set_shortcuts(lc_Renderer *r, int on);

/* For tests and benchmarks: with on = 0, r keeps nothing from frame to frame
   but the atlas (the TF is baked and the blocks' priorities computed anew), the
   path its reuse must agree with. On by default. */
void lc_renderer_set_caching(lc_Renderer *r, int on);

/* For tests and benchmarks: NB frames without gradients are cast by packets
   of `width` rays per work item (raycast_packet in kernels/raycast.cl) for
   width 2, 4, 8 or 16, by one ray per work item for 1; any other width
   restores the device's default (LC_PACKET_CPU on CPU devices, else 1). The
   plain kernels are rebuilt on the next frame. */
void lc_renderer_set_packet(lc_Renderer *r, int width);

/* The box (L0 voxels) around the blocks that skip (one mask per row-major
   block, kernels/lc_shared.h) does not skip whole: from the lowest corner of
   the first to the far corner of the last along each axis, clipped to the
   volume; lo = hi = 0 when it skips every block. Outside it a ray has nothing
   to sample (lc_FrameParams.visible_lo/hi). */
void lc_render_visible_box(const lc_BrickHeader *h, const uint64_t *skip, float lo[3], float hi[3]);

/* 1 when opt lights samples or weighs opacity by the gradient: the frame
   needs gradients (the OpenCL renderer's gradient kernel). */
int lc_render_needs_gradients(const lc_RenderOptions *opt);

/* The row-major 3x3 matrix G taking a gradient in index space (per L0 voxel)
   to world space (per world unit): the transposed inverse of the index ->
   world linear part. The kernel and the reference both take it from here. */
void lc_gradient_to_world(const lc_BrickHeader *h, double g[9]);

/* World length of one step: opt->step times the smallest spacing. */
double lc_render_step_world(const lc_RenderOptions *opt, const lc_BrickHeader *h);

/* The TF table size a frame of h takes: opt->tf_size, or when that is 0 the
   size lodcast.h describes. */
uint32_t lc_render_tf_size(const lc_RenderOptions *opt, const lc_BrickHeader *h);

/* LC_E_USAGE when a step is longer than the volume's diagonal (every ray
   could then pass between two samples), naming that length. */
int lc_render_check_step(const lc_RenderOptions *opt, const lc_BrickHeader *h, lc_Err *err);

#endif
