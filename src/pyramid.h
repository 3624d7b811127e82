/* One block's multi-resolution pyramid and metadata (flat blocking after
   Ljung et al.): level k holds (B/2^k)^3 cells, each the mean of the real L0
   voxels it covers; cells with no real voxel (past the volume's edge) repeat
   the nearest real cell, so every level is a full cube. */
#ifndef LC_PYRAMID_H
#define LC_PYRAMID_H

#include <stddef.h>
#include <stdint.h>

#include "grid.h"

/* Per-block statistics, all in stored units. */
typedef struct lc_BlockStats {
  uint32_t min, max;
  double mean;
  double rms[LC_MAX_LEVELS]; /* RMS error of level k against L0 over the real voxels (eq. 3.2) */
} lc_BlockStats;

/* Reusable scratch for one block size; one per thread. It keeps a table of
   the histogram bin of every stored value for the last range built with
   (64 KiB, filled from lc_hist_bin when the range changes). */
typedef struct lc_PyramidScratch lc_PyramidScratch;

/* Scratch for blocks of edge `block`; NULL when out of memory. */
lc_PyramidScratch *lc_pyramid_scratch_new(uint32_t block);
void lc_pyramid_scratch_free(lc_PyramidScratch *s);

/* Builds the pyramid of one block. l0 holds the block's real voxels, extent
   ext[0..2] (each 1..B), x fastest with row pitch `pitch` and slice pitch
   `slice_pitch` (in voxels), of stored width `bytes` (1 or 2). levels[k] receives
   level k (lc_level_cells values of width `bytes`) for every k; hist receives
   `bins` counts over [stored_min, stored_max] of the real L0 voxels. */
void lc_pyramid_build(lc_PyramidScratch *s, const void *l0, size_t pitch, size_t slice_pitch,
                      const uint32_t ext[3], int bytes, uint32_t stored_min, uint32_t stored_max,
                      uint32_t bins, void *const levels[], lc_BlockStats *stats, uint32_t *hist);

#endif
