/* The block grid every brick file shares, writer and readers alike: a volume
   cut into B^3 blocks, each kept at levels L0..log2(B) of (B >> k)^3 cells, and
   a histogram of `bins` bins per block over the volume's stored range. */
#ifndef LC_GRID_H
#define LC_GRID_H

#include <stddef.h>
#include <stdint.h>

#include "lodcast.h"


/* 1 when B is a block edge a brick file may have (8, 16, 32 or 64), else 0. */
int lc_block_size_valid(uint32_t block);

/* Number of levels for block edge B (log2(B) + 1). */
int lc_levels_for_block(uint32_t block);

/* Cells of level k of a block of edge B: (B >> k)^3. */
size_t lc_level_cells(uint32_t block, int level);

/* Histogram bin of stored value v for `bins` bins over [lo, hi]: equal widths,
   values outside the range clamped to the first or last bin. */
uint32_t lc_hist_bin(uint32_t v, uint32_t lo, uint32_t hi, uint32_t bins);

#endif
