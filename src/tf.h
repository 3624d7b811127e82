/* Transfer functions: piecewise-linear RGBA over the normalised value (or raw
   input units), held constant beyond the end points; straight (not
   premultiplied) colour; opacity for a step of one voxel. */
#ifndef LC_TF_H
#define LC_TF_H

#include <stdint.h>

#include "lodcast.h"


/* Bakes `size` RGBA entries over normalised [0,1] into table (4 floats each),
   with the opacity corrected for a step of `step` voxels: a' = 1 - (1 - a)^step. */
void lc_tf_bake(const lc_TF *tf, double vmin, double vmax, double step, uint32_t size, float *table);

/* Pre-integration (Engel, Kraus, Ertl 2001): the colour and opacity of a ray
   segment `length` voxels long along which the normalised value goes
   linearly from sf (its front) to sb (its back), the TF's extinction
   -ln(1 - a) per voxel integrated with attenuation (no approximation beyond
   the sub-steps, below). rgba[0..2] is the associated colour (straight colour
   times opacity, what compositing adds), rgba[3] the opacity. sf == sb gives
   the plain sample: the TF's colour times 1 - (1 - a)^length. */
void lc_tf_preintegrate(const lc_TF *tf, double vmin, double vmax, double sf, double sb, double length,
                        double rgba[4]);

/* Bakes the n x n table of lc_tf_preintegrate for segments of `step` voxels:
   entry [b * n + f] (4 floats) for front value f / (n - 1) and back value
   b / (n - 1), associated colour and opacity. */
void lc_tf_bake_preintegrated(const lc_TF *tf, double vmin, double vmax, double step, uint32_t n, float *table);

/* 1 when a and b have the same points, bit for bit (so -0 and 0 differ: a
   needless recomputation at worst); their unused point slots do not count. */
int lc_tf_same(const lc_TF *a, const lc_TF *b);

/* The baked tables of the last frame and what they were baked from. Zeroed: none. */
typedef struct lc_TfBake {
  lc_TF tf;
  double vmin, vmax, step;
  uint32_t size, tables, preint_size;
  float *table;              /* `tables` tables of `size` RGBA entries; NULL: none */
  float *preint;             /* `tables` pre-integrated tables of preint_size^2 entries; NULL: none */
} lc_TfBake;

/* Fills c->table with `tables` tables, table j baked by lc_tf_bake for a step
   of step * 2^j voxels, and when preint_size > 0 c->preint with as many
   lc_tf_bake_preintegrated tables of preint_size^2 entries, unless c holds
   them from the same inputs already (then *reused = 1). LC_OK, or LC_E_NOMEM
   with c emptied. */
int lc_tf_bake_cached(lc_TfBake *c, const lc_TF *tf, double vmin, double vmax, double step, uint32_t size,
                      uint32_t tables, uint32_t preint_size, int *reused, lc_Err *err);

/* Frees c's tables and empties it. */
void lc_tf_bake_free(lc_TfBake *c);

/* 1 when the TF's RGBA is the same everywhere on the normalised interval [lo, hi]. */
int lc_tf_constant_over(const lc_TF *tf, double vmin, double vmax, double lo, double hi);

/* 1 when the TF's opacity is zero over the normalised interval [lo, hi]. */
int lc_tf_transparent_over(const lc_TF *tf, double vmin, double vmax, double lo, double hi);

#endif
