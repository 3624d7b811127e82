/* Z-order (Morton order) of a block grid: the order blocks are stored in, so
   blocks near in space are near in the file. */
#ifndef LC_ZORDER_H
#define LC_ZORDER_H

#include <stdint.h>

/* Morton code of (x, y, z), 21 bits per axis, x in the lowest bit. */
uint64_t lc_morton3(uint32_t x, uint32_t y, uint32_t z);

/* Fills order[i] with the row-major index (x + gx*(y + gy*z)) of the i-th block
   in Z-order, for all gx*gy*gz blocks. Returns 0, or -1 when out of memory. */
int lc_zorder(const uint32_t grid[3], uint32_t *order);

#endif
