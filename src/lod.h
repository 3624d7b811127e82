/* Level-of-detail selection: for each block, the coarsest level the TF, the view
   and a memory budget allow, or culled. Selection reads only block metadata
   (min, max, histogram, RMS error per level), never voxel data. */
#ifndef LC_LOD_H
#define LC_LOD_H

#include <stdint.h>

#include "lodcast.h"

/* The TF significance of a block (eq. 3.7): sqrt((1/N) sum_i (a(c_i) - a(mean))^2 h_i),
   from the TF opacity at each bin centre (bin_alpha) and at the block's mean. */
double lc_lod_zeta(const uint32_t *hist, uint32_t bins, const double *bin_alpha, double mean_alpha);

/* What a TF makes of each block of a brick, by table entry: its lc_TfClass
   and, when varying, its zeta (else 0). The tf and hybrid policies read only
   this of the TF, and it does not depend on the camera. */
typedef struct lc_LodTfPart {
  uint8_t *tf_class;
  double *zeta;
} lc_LodTfPart;

/* Fills part (arrays of nblocks, the caller's) for every block of b under tf. */
void lc_lod_tf_part(const lc_Brick *b, const lc_TF *tf, lc_LodTfPart *part);

/* lc_lod_select reading each block's class and zeta from part, made by
   lc_lod_tf_part for b and opt->tf (NULL: computed per block); the selection
   is the same, bit for bit. Callbacks compute their own. */
int lc_lod_select_part(const lc_Brick *b, const lc_LodOptions *opt, const lc_LodTfPart *part, lc_Selection *out,
                       lc_Err *err);

/* The checks lc_lod_select makes of opt before it reads any block: LC_OK, or
   the status and message lc_lod_select would fail with. */
int lc_lod_check_options(const lc_Brick *b, const lc_LodOptions *opt, lc_Err *err);

#endif
