/* What a frame is rendered with and what it reports, shared by the OpenCL
   renderer (raycast.c) and the CPU reference (reference.c). */
#ifndef LC_RENDER_H
#define LC_RENDER_H

#include <stdint.h>

#include "brickfile.h"
#include "camera.h"
#include "error.h"
#include "grid.h"
#include "tf.h"

#define LC_MAX_IMAGE_SIDE 8192u

/* The level of a block that is not drawn, in lc_RenderOptions.levels (and in
   the LOD selections made for it). */
#define LC_LEVEL_CULLED 255u

typedef enum lc_Sampling { LC_NB = 0, LC_II = 1 } lc_Sampling;

typedef struct lc_RenderOptions {
  uint32_t width, height;
  lc_Camera camera;
  const lc_TF *tf;
  uint32_t tf_size;         /* baked table entries (LC_TF_DEFAULT_SIZE) */
  double step;              /* voxels: world length over the smallest spacing */
  lc_Sampling sampling;
  int level;                /* uniform level when levels is NULL */
  const uint8_t *levels;    /* per block, row-major grid order, a level or LC_LEVEL_CULLED
                               (255: not drawn); may be NULL */
  double background[3];
  double ert;               /* early termination at this opacity; 1 turns it off */
} lc_RenderOptions;

typedef struct lc_RenderStats {
  double ms_select, ms_upload, ms_render, ms_readback, ms_total;
  uint64_t samples;
  uint32_t blocks_per_level[LC_MAX_LEVELS];
  uint32_t culled;
  uint64_t atlas_bytes;
  uint32_t bricks_read;     /* bricks decoded from the file for this frame */
  uint32_t atlas_writes;    /* atlas ranges written to the device */
  uint32_t table_writes;    /* block-table entries written to the device */
  int atlas_rebuilt;        /* the atlas was made anew (new volume, or no room for the change) */
  int atlas_reused;         /* the atlas from the previous frame was kept as it was */
} lc_RenderStats;

/* Defaults: 512 x 512, step 0.5, II, level 0, black, ERT 0.99, table 1024;
   the camera and TF must be set by the caller. */
lc_RenderOptions lc_render_defaults(void);

/* Checks the options that do not depend on a volume (sizes, step, ERT, TF). */
int lc_render_check_options(const lc_RenderOptions *opt, lc_Err *err);

/* The level of block `index` (row-major) under opt, checked against b; -1 when
   the block is culled. */
int lc_render_block_level(const lc_RenderOptions *opt, const lc_Brick *b, uint32_t index, int *level,
                          lc_Err *err);

/* World length of one step: opt->step times the smallest spacing. */
double lc_render_step_world(const lc_RenderOptions *opt, const lc_BrickHeader *h);

#endif
