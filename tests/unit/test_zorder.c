/* Morton codes and the Z-order of block grids. */
#include <stdint.h>
#include <stdlib.h>

#include "check.h"
#include "zorder.h"

int main(void)
{
  CHECK(lc_morton3(0, 0, 0) == 0, "origin");
  CHECK(lc_morton3(1, 0, 0) == 1 && lc_morton3(0, 1, 0) == 2 && lc_morton3(0, 0, 1) == 4, "unit axes");
  CHECK(lc_morton3(3, 3, 3) == 63, "3,3,3");
  CHECK(lc_morton3(2, 0, 0) == 8, "x bit 1 -> code bit 3");
  CHECK(lc_morton3(0x1fffff, 0, 0) == 0x1249249249249249ull, "21 bits of x");

  uint32_t g2[3] = {2, 2, 2}, order2[8];
  lc_zorder(g2, order2);
  int identity = 1;
  for (uint32_t i = 0; i < 8; i++) identity &= order2[i] == i;
  CHECK(identity, "a 2x2x2 grid's Z-order is its row-major order");

  uint32_t g[3] = {5, 3, 7};
  size_t n = 5 * 3 * 7;
  uint32_t *order = malloc(n * sizeof *order);
  int *seen = calloc(n, sizeof *seen);
  lc_zorder(g, order);
  int perm = 1, sorted = 1;
  uint64_t prev = 0;
  for (size_t i = 0; i < n; i++) {
    uint32_t r = order[i];
    perm &= r < n && !seen[r];
    if (r < n) seen[r] = 1;
    uint64_t code = lc_morton3(r % 5, (r / 5) % 3, r / 15);
    sorted &= i == 0 || code > prev;
    prev = code;
  }
  CHECK(perm, "Z-order of a 5x3x7 grid is a permutation of its blocks");
  CHECK(sorted, "Z-order is increasing in Morton code");
  CHECK(order[0] == 0 && order[1] == 1 && order[2] == 5 && order[3] == 6, "first four: (0,0,0) (1,0,0) (0,1,0) (1,1,0)");
  free(order);
  free(seen);
  return check_summary();
}
