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

/* 1 when the TF's RGBA is the same everywhere on the normalised interval [lo, hi]. */
int lc_tf_constant_over(const lc_TF *tf, double vmin, double vmax, double lo, double hi);

/* 1 when the TF's opacity is zero over the normalised interval [lo, hi]. */
int lc_tf_transparent_over(const lc_TF *tf, double vmin, double vmax, double lo, double hi);

#endif
