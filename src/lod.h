/* Level-of-detail selection: for each block, the coarsest level the TF, the view
   and a memory budget allow, or culled. Selection reads only block metadata
   (min, max, histogram, RMS error per level), never voxel data. */
#ifndef LC_LOD_H
#define LC_LOD_H

#include <stdint.h>

#include "brickfile.h"
#include "camera.h"
#include "error.h"
#include "render.h"
#include "tf.h"

typedef enum lc_LodPolicy { LC_LOD_FIXED, LC_LOD_TF, LC_LOD_VIEW, LC_LOD_HYBRID, LC_LOD_CALLBACK } lc_LodPolicy;

typedef enum lc_TfClass { LC_TF_TRANSPARENT, LC_TF_HOMOGENEOUS, LC_TF_VARYING } lc_TfClass;

/* What a policy knows of one block (given to callback policies). */
typedef struct lc_BlockInfo {
  uint32_t index;           /* row-major block index */
  uint32_t pos[3];          /* grid position */
  double centre[3];         /* world (mm) */
  double min, max, mean;    /* normalised values, [0, 1] over the volume's range */
  const uint32_t *hist;     /* bins counts of the block's L0 voxels */
  uint32_t bins;
  double rms[LC_MAX_LEVELS]; /* normalised RMS error of each level against L0 */
  int levels;
  double distance;          /* eye to centre (mm) */
  double screen_size;       /* pixels covered by one L0 voxel (diameter of its bounding sphere) */
  int in_view;              /* 0 when the block is outside the view frustum */
  lc_TfClass tf_class;
  double zeta;              /* TF significance, thesis eq. 3.7 */
} lc_BlockInfo;

/* A policy written elsewhere (Lua): sets *level to a level or to -1 to cull.
   Returns LC_OK, or an error status with err set. */
typedef int (*lc_LodCallback)(void *ctx, const lc_BlockInfo *block, int *level, lc_Err *err);

typedef struct lc_LodOptions {
  lc_LodPolicy policy;
  double threshold;         /* tf: zeta * rms; view: pixels; hybrid: zeta * rms * pixels */
  int level;                /* fixed */
  double budget_mb;         /* bytes of the selection at the stored voxel size, 2^20 per MB; <= 0: none */
  const lc_TF *tf;
  lc_Camera camera;
  uint32_t width, height;
  lc_LodCallback callback;
  void *callback_ctx;
} lc_LodOptions;

typedef struct lc_Selection {
  uint8_t *levels;          /* per row-major block: a level, or LC_LEVEL_CULLED; caller frees */
  uint32_t nblocks;
  uint32_t blocks_per_level[LC_MAX_LEVELS];
  uint32_t culled;
  uint64_t bytes;           /* of the selected levels; culled blocks count zero */
  uint64_t full_bytes;      /* every block at L0 */
  double data_reduction;    /* full_bytes / bytes (infinite when everything is culled) */
  double ms;                /* time the selection took */
} lc_Selection;

/* Selects levels for b under opt. A budget below the coarsest possible selection
   is LC_E_RANGE naming both sizes; a callback's error is passed on. On failure
   out->levels is NULL. */
int lc_lod_select(const lc_Brick *b, const lc_LodOptions *opt, lc_Selection *out, lc_Err *err);

/* Frees the selection's levels; safe twice. */
void lc_selection_free(lc_Selection *s);

/* Parses "fixed", "tf", "view", "hybrid"; -1 for anything else. */
int lc_lod_policy_parse(const char *name, lc_LodPolicy *out);

/* The name lc_lod_policy_parse reads for policy; "function" for callbacks. Never NULL. */
const char *lc_lod_policy_name(lc_LodPolicy policy);

/* The threshold a front end uses when none is given: per policy, because it
   means different things to each (see lc_LodOptions); 0 for fixed and callbacks. */
double lc_lod_default_threshold(lc_LodPolicy policy);

/* The TF significance of a block (eq. 3.7): sqrt((1/N) sum_i (a(c_i) - a(mean))^2 h_i),
   from the TF opacity at each bin centre (bin_alpha) and at the block's mean. */
double lc_lod_zeta(const uint32_t *hist, uint32_t bins, const double *bin_alpha, double mean_alpha);

#endif
