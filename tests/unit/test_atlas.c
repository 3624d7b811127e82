/* The octree buddy allocator of the brick atlas. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "atlas.h"
#include "check.h"
#include "grid.h"

/* A model of bricks in an atlas of B = 8, 4 levels (512, 64, 8, 1 voxels):
   each brick's level (-1: none) and offset, and per voxel its owner + 1, so
   that moving the bricks as a compaction says shows whether one overwrote
   another. */
enum { NBRICKS = 300, SLOTS = 24, BLK = 8, LEVELS = 4, VOXELS = SLOTS * BLK * BLK * BLK };
typedef struct Model {
  int level[NBRICKS];
  uint32_t offset[NBRICKS];
  uint16_t owner[VOXELS];
} Model;

static uint64_t cells(int k) { return lc_level_cells(BLK, k); }

/* Writes brick i's owner mark over its range; counts voxels it found taken. */
static int stamp(Model *m, int i)
{
  int taken = 0;
  for (uint64_t v = 0; v < cells(m->level[i]); v++) {
    taken += m->owner[m->offset[i] + v] != 0;
    m->owner[m->offset[i] + v] = (uint16_t)(i + 1);
  }
  return taken;
}

static void unstamp(Model *m, int i)
{
  for (uint64_t v = 0; v < cells(m->level[i]); v++) m->owner[m->offset[i] + v] = 0;
}

/* Compacts a and moves the model's bricks in the order given, as the device
   copies do; every brick must arrive whole. Returns the moves' count, -1 on failure. */
static int compact_model(lc_Atlas *a, Model *m)
{
  static lc_AtlasMove moves[NBRICKS];
  uint32_t n = 0;
  for (int i = 0; i < NBRICKS; i++)
    if (m->level[i] >= 0) moves[n++] = (lc_AtlasMove){.from = m->offset[i], .level = m->level[i], .id = (uint32_t)i};
  if (lc_atlas_compact(a, moves, n) != 0) return -1;
  int above = 0, misaligned = 0, clobbered = 0;
  for (uint32_t k = 0; k < n; k++) {
    const lc_AtlasMove *mv = &moves[k];
    above += mv->to > mv->from;
    misaligned += mv->to % cells(mv->level) != 0;
    /* The source must still be this brick's: nothing moved over it yet. */
    for (uint64_t v = 0; v < cells(mv->level); v++) clobbered += m->owner[mv->from + v] != mv->id + 1;
    unstamp(m, (int)mv->id);
    m->offset[mv->id] = mv->to;
    stamp(m, (int)mv->id);
  }
  CHECK(above == 0 && misaligned == 0 && clobbered == 0,
        "compaction: %d bricks moved up, %d misaligned, %d voxels overwritten before they moved", above, misaligned,
        clobbered);
  return (int)n;
}

/* Random raises and drops of levels; when a brick does not fit although the
   free voxels would hold it, compact and try again. The model checks every
   brick stays addressable and alone, the fill is the bricks' sum, nothing leaks. */
static void test_random_with_compaction(void)
{
  static Model m;
  memset(&m, 0, sizeof m);
  for (int i = 0; i < NBRICKS; i++) m.level[i] = -1;
  lc_Atlas *a = lc_atlas_new(SLOTS, BLK, LEVELS);
  CHECK_RNG_SEED(8);
  int overlaps = 0, compactions = 0, helped = 0, rebuilt = 0, mismatched_fill = 0;
  uint64_t model_used = 0;
  for (int step = 0; step < 20000; step++) {
    int i = (int)(rng() % NBRICKS), k = (int)(rng() % (LEVELS + 1)) - 1; /* -1: drop the brick */
    if (m.level[i] >= 0) {
      unstamp(&m, i);
      lc_atlas_release(a, m.offset[i], m.level[i]);
      model_used -= cells(m.level[i]);
      m.level[i] = -1;
    }
    if (k < 0) continue;
    /* Keep the total under the capacity most of the time: fine levels are rarer. */
    if (k == 0 && rng() % 4) k = 1 + (int)(rng() % 3);
    int64_t off = lc_atlas_alloc(a, k);
    if (off < 0 && model_used + cells(k) <= lc_atlas_capacity(a)) {
      compactions++;
      if (compact_model(a, &m) < 0) break;
      off = lc_atlas_alloc(a, k);
      helped += off >= 0;
    }
    if (off < 0) {
      rebuilt++;
      continue;
    }
    m.level[i] = k;
    m.offset[i] = (uint32_t)off;
    overlaps += stamp(&m, i) != 0 || off + cells(k) > VOXELS;
    model_used += cells(k);
    mismatched_fill += lc_atlas_used(a) != model_used;
  }
  CHECK(overlaps == 0 && mismatched_fill == 0, "random raises and drops: %d overlapping bricks, %d steps the fill "
        "was not the bricks' sum", overlaps, mismatched_fill);
  CHECK(compactions > 20 && helped > compactions / 2,
        "compaction happened (%d times) and mostly made room (%d times; %d requests still did not fit)", compactions,
        helped, rebuilt);
  uint64_t marked = 0;
  for (uint32_t v = 0; v < VOXELS; v++) marked += m.owner[v] != 0;
  CHECK(marked == model_used, "the model's bricks cover %llu voxels, their sum is %llu", (unsigned long long)marked,
        (unsigned long long)model_used);
  for (int i = 0; i < NBRICKS; i++)
    if (m.level[i] >= 0) lc_atlas_release(a, m.offset[i], m.level[i]);
  CHECK(lc_atlas_used(a) == 0 && lc_atlas_fragmentation(a) == 0, "everything released: used %llu, fragmentation %g",
        (unsigned long long)lc_atlas_used(a), lc_atlas_fragmentation(a));
  int whole = 0;
  while (lc_atlas_alloc(a, 0) >= 0) whole++;
  CHECK(whole == SLOTS, "no leak: %d of %d slots free again", whole, SLOTS);
  lc_atlas_free(a);
}

/* Two slots of L1 bricks with every other one freed: half free, no free slot.
   Compaction packs the rest into one slot and frees the other. */
static void test_fragmentation(void)
{
  static Model m;
  memset(&m, 0, sizeof m);
  for (int i = 0; i < NBRICKS; i++) m.level[i] = -1;
  lc_Atlas *a = lc_atlas_new(2, BLK, LEVELS);
  for (int i = 0; i < 16; i++) {
    m.level[i] = 1;
    m.offset[i] = (uint32_t)lc_atlas_alloc(a, 1);
    CHECK(m.offset[i] == i * cells(1), "lowest first: brick %d at %u", i, m.offset[i]);
    stamp(&m, i);
  }
  for (int i = 0; i < 16; i += 2) {
    unstamp(&m, i);
    lc_atlas_release(a, m.offset[i], 1);
    m.level[i] = -1;
  }
  CHECK(lc_atlas_fragmentation(a) == 1.0, "every free voxel outside a free slot: %g", lc_atlas_fragmentation(a));
  CHECK(lc_atlas_alloc(a, 0) < 0, "no room for an L0 brick in a half-empty, fragmented atlas");
  CHECK(compact_model(a, &m) == 8, "8 bricks to compact");
  CHECK(lc_atlas_fragmentation(a) == 0.0, "compacted: %g", lc_atlas_fragmentation(a));
  int packed = 1;
  for (int i = 1; i < 16; i += 2) packed &= m.offset[i] == (uint32_t)(i / 2) * cells(1);
  CHECK(packed, "the L1 bricks fill the first slot in their order");
  CHECK(lc_atlas_alloc(a, 0) == (int64_t)cells(0), "the second slot takes an L0 brick");
  lc_atlas_free(a);
}

/* An atlas of exactly lc_atlas_slots_for's slots holds its bricks when they
   are placed finest first, whatever the mix: what a budget-sized atlas with no
   headroom relies on when it is made anew. */
static void test_exact_fit(void)
{
  const int levels = LEVELS;
  uint32_t seed = 7;
  for (int t = 0; t < 200; t++) {
    uint32_t count[LEVELS] = {0};
    for (int k = 0; k < levels; k++) {
      seed = seed * 1664525u + 1013904223u;
      count[k] = (seed >> 8) % (k ? 90u : 6u);
    }
    const uint32_t slots = lc_atlas_slots_for(count, BLK, levels);
    lc_Atlas *a = lc_atlas_new(slots ? slots : 1, BLK, levels);
    CHECK(a != NULL, "atlas of %u slots", slots);
    if (!a) return;
    int failed = 0;
    for (int k = 0; k < levels; k++)
      for (uint32_t i = 0; i < count[k]; i++) failed += lc_atlas_alloc(a, k) < 0;
    uint64_t voxels = 0;
    for (int k = 0; k < levels; k++) voxels += count[k] * cells(k);
    CHECK(failed == 0 && lc_atlas_used(a) == voxels && lc_atlas_capacity(a) - voxels < cells(0) + (slots ? 0 : cells(0)),
          "mix %u/%u/%u/%u in %u slots: %d bricks did not fit", count[0], count[1], count[2], count[3], slots, failed);
    lc_atlas_free(a);
  }
}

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
  test_fragmentation();
  test_random_with_compaction();
  test_exact_fit();
  return check_summary();
}
