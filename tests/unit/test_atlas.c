/* The octree buddy allocator of the brick atlas. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "atlas.h"
#include "check.h"
#include "grid.h"

int main(void)
{
  /* B = 16: an L0 brick is 4096 voxels, L1 512, L2 64, L3 8, L4 1. */
  uint32_t count[5] = {3, 9, 17, 5, 11};
  uint32_t slots = lc_atlas_slots_for(count, 16, 5);
  uint64_t voxels = 3 * 4096 + 9 * 512 + 17 * 64 + 5 * 8 + 11;
  CHECK(slots == (voxels + 4095) / 4096, "slots %u for %llu voxels", slots, (unsigned long long)voxels);
  lc_Atlas *a = lc_atlas_new(slots, 16, 5);
  CHECK(a != NULL, "new");
  /* Mixed levels in a scrambled order all fit, never overlap, and are aligned. */
  uint8_t *owner = calloc((size_t)slots * 4096, 1);
  int order[] = {2, 4, 0, 1, 3, 4, 2, 1, 0, 3, 1, 2, 0, 4, 2, 1};
  uint32_t left[5];
  memcpy(left, count, sizeof left);
  int overlaps = 0, misaligned = 0, failed = 0;
  for (int round = 0; failed == 0; round++) {
    int placed = 0;
    for (size_t i = 0; i < sizeof order / sizeof order[0]; i++) {
      int k = order[i];
      if (!left[k]) continue;
      int64_t off = lc_atlas_alloc(a, k);
      if (off < 0) {
        failed = 1;
        break;
      }
      size_t n = lc_level_cells(16, k);
      misaligned += off % (int64_t)n != 0;
      for (size_t v = 0; v < n; v++) overlaps += owner[off + v]++ != 0;
      left[k]--;
      placed++;
    }
    if (!placed) break;
  }
  CHECK(!failed, "all bricks fit in the computed number of slots");
  CHECK(overlaps == 0 && misaligned == 0, "%d overlapping voxels, %d misaligned bricks", overlaps, misaligned);
  CHECK(lc_atlas_used(a) == voxels, "used %llu", (unsigned long long)lc_atlas_used(a));
  lc_atlas_free(a);
  free(owner);

  /* Freed bricks merge back: after filling one slot with 8 L1 bricks and freeing
     them all, an L0 brick fits again. */
  a = lc_atlas_new(1, 16, 5);
  int64_t off[8];
  for (int i = 0; i < 8; i++) off[i] = lc_atlas_alloc(a, 1);
  CHECK(lc_atlas_alloc(a, 1) < 0 && lc_atlas_alloc(a, 4) < 0, "a full atlas refuses");
  CHECK(lc_atlas_alloc(a, 0) < 0, "no L0 brick while L1 bricks are in use");
  for (int i = 0; i < 8; i++) lc_atlas_release(a, (uint32_t)off[i], 1);
  CHECK(lc_atlas_used(a) == 0, "empty after releases");
  CHECK(lc_atlas_alloc(a, 0) == 0, "buddies merged into the whole slot");
  lc_atlas_free(a);

  /* Partial release: one L2 brick freed inside an otherwise full slot is reused. */
  a = lc_atlas_new(1, 8, 4);
  int64_t first = lc_atlas_alloc(a, 2);
  for (int i = 0; i < 7; i++) lc_atlas_alloc(a, 2);
  for (int i = 0; i < 7; i++) lc_atlas_alloc(a, 1);
  CHECK(lc_atlas_alloc(a, 3) < 0, "full");
  lc_atlas_release(a, (uint32_t)first, 2);
  CHECK(lc_atlas_alloc(a, 2) == first, "the freed L2 brick is reused");
  lc_atlas_free(a);
  return check_summary();
}
