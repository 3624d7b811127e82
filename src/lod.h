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

/* The checks lc_lod_select makes of opt before it reads any block: LC_OK, or
   the status and message lc_lod_select would fail with. */
int lc_lod_check_options(const lc_Brick *b, const lc_LodOptions *opt, lc_Err *err);

#endif
