#include "grid.h"

int lc_block_size_valid(uint32_t block) { return block == 8 || block == 16 || block == 32 || block == 64; }

int lc_levels_for_block(uint32_t block)
{
  int levels = 1;
  while ((block >>= 1) > 0) levels++;
  return levels;
}

size_t lc_level_cells(uint32_t block, int level)
{
  size_t n = block >> level;
  return n * n * n;
}

uint32_t lc_hist_bin(uint32_t v, uint32_t lo, uint32_t hi, uint32_t bins)
{
  if (v <= lo) return 0;
  if (v >= hi) return bins - 1;
  return (uint32_t)(((uint64_t)(v - lo) * bins) / ((uint64_t)hi - lo + 1));
}
