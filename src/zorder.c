#include "zorder.h"

#include <stdlib.h>

static uint64_t spread_bits(uint32_t v)
{
  uint64_t x = v & 0x1fffff;
  x = (x | x << 32) & UINT64_C(0x1f00000000ffff);
  x = (x | x << 16) & UINT64_C(0x1f0000ff0000ff);
  x = (x | x << 8) & UINT64_C(0x100f00f00f00f00f);
  x = (x | x << 4) & UINT64_C(0x10c30c30c30c30c3);
  x = (x | x << 2) & UINT64_C(0x1249249249249249);
  return x;
}

uint64_t lc_morton3(uint32_t x, uint32_t y, uint32_t z)
{
  return spread_bits(x) | spread_bits(y) << 1 | spread_bits(z) << 2;
}

static int compare_u64(const void *a, const void *b)
{
  uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
  return (x > y) - (x < y);
}

int lc_zorder(const uint32_t grid[3], uint32_t *order)
{
  size_t n = (size_t)grid[0] * grid[1] * grid[2];
  /* (Morton code, row-major index) pairs, sorted by code; codes are unique. */
  uint64_t *pairs = malloc(n * 2 * sizeof *pairs);
  if (!pairs) return -1;
  size_t i = 0;
  for (uint32_t z = 0; z < grid[2]; z++)
    for (uint32_t y = 0; y < grid[1]; y++)
      for (uint32_t x = 0; x < grid[0]; x++, i++) {
        pairs[2 * i] = lc_morton3(x, y, z);
        pairs[2 * i + 1] = i;
      }
  qsort(pairs, n, 2 * sizeof *pairs, compare_u64);
  for (i = 0; i < n; i++) order[i] = (uint32_t)pairs[2 * i + 1];
  free(pairs);
  return 0;
}
