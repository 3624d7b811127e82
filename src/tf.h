/* Transfer functions: piecewise-linear RGBA over the normalised value (or raw
   input units), held constant beyond the end points; straight (not
   premultiplied) colour; opacity for a step of one voxel. */
#ifndef LC_TF_H
#define LC_TF_H

#include <stdint.h>

#include "error.h"

#define LC_TF_MAX_POINTS 256
#define LC_TF_DEFAULT_SIZE 1024

typedef struct lc_TF {
  int npoints;
  int raw_units;                       /* point values are input units, not [0,1] */
  double value[LC_TF_MAX_POINTS];      /* increasing */
  double rgba[LC_TF_MAX_POINTS][4];    /* each in [0,1] */
} lc_TF;

/* Builds a TF from n points {value, r, g, b, a}; values must be finite and
   non-decreasing, components in [0,1]. On error *tf is unspecified. */
int lc_tf_init(lc_TF *tf, const double (*points)[5], int n, int raw_units, lc_Err *err);

/* Looks up a preset ("ct-skin", "ct-bone", "ct-skin-bone", "mri"); LC_E_USAGE
   naming the known presets when there is no such one. */
int lc_tf_preset(lc_TF *tf, const char *name, lc_Err *err);

/* Comma-separated names of the presets. */
const char *lc_tf_preset_names(void);

/* RGBA at normalised value v (exact piecewise-linear evaluation), for a volume
   whose input range is [vmin, vmax] (used when the TF is in raw units). */
void lc_tf_eval(const lc_TF *tf, double v, double vmin, double vmax, double rgba[4]);

/* Bakes `size` RGBA entries over normalised [0,1] into table (4 floats each),
   with the opacity corrected for a step of `step` voxels: a' = 1 - (1 - a)^step. */
void lc_tf_bake(const lc_TF *tf, double vmin, double vmax, double step, uint32_t size, float *table);

/* 1 when the TF's RGBA is the same everywhere on the normalised interval [lo, hi]. */
int lc_tf_constant_over(const lc_TF *tf, double vmin, double vmax, double lo, double hi);

/* 1 when the TF's opacity is zero over the normalised interval [lo, hi]. */
int lc_tf_transparent_over(const lc_TF *tf, double vmin, double vmax, double lo, double hi);

#endif
