#include "atlas.h"

#include <stdlib.h>

#include "pyramid.h"

/* Level k has slots * 8^k nodes; node i covers voxels [i, i+1) * (B >> k)^3. */
typedef struct NodeList {
  uint32_t *items;
  uint32_t count, capacity;
} NodeList;

struct lc_Atlas {
  uint32_t slots, block;
  int levels;
  uint8_t *is_free[LC_MAX_LEVELS]; /* per node: 1 when it is a free block of that level */
  NodeList free_list[LC_MAX_LEVELS]; /* candidates; entries whose flag was cleared are stale */
  uint64_t used;
};

static uint64_t nodes_at(const lc_Atlas *a, int k) { return (uint64_t)a->slots << (3 * k); }

static uint64_t cells_at(const lc_Atlas *a, int k) { return lc_level_cells(a->block, k); }

static int push(NodeList *l, uint32_t node)
{
  if (l->count == l->capacity) {
    uint32_t cap = l->capacity ? 2 * l->capacity : 64;
    uint32_t *items = realloc(l->items, cap * sizeof *items);
    if (!items) return -1;
    l->items = items;
    l->capacity = cap;
  }
  l->items[l->count++] = node;
  return 0;
}

lc_Atlas *lc_atlas_new(uint32_t slots, uint32_t block, int levels)
{
  if (levels < 1 || levels > LC_MAX_LEVELS || (uint64_t)slots * block * block * block > UINT32_MAX) return NULL;
  lc_Atlas *a = calloc(1, sizeof *a);
  if (!a) return NULL;
  a->slots = slots;
  a->block = block;
  a->levels = levels;
  for (int k = 0; k < levels; k++)
    if (!(a->is_free[k] = calloc(nodes_at(a, k), 1))) goto fail;
  for (uint32_t s = 0; s < slots; s++) {
    a->is_free[0][s] = 1;
    if (push(&a->free_list[0], slots - 1 - s) != 0) goto fail;
  }
  return a;
fail:
  lc_atlas_free(a);
  return NULL;
}

void lc_atlas_free(lc_Atlas *a)
{
  if (!a) return;
  for (int k = 0; k < LC_MAX_LEVELS; k++) {
    free(a->is_free[k]);
    free(a->free_list[k].items);
  }
  free(a);
}

/* A free node of level k, split from a larger one when needed; -1 if none. */
static int64_t take_node(lc_Atlas *a, int k)
{
  NodeList *l = &a->free_list[k];
  while (l->count > 0) {
    uint32_t node = l->items[--l->count];
    if (a->is_free[k][node]) {
      a->is_free[k][node] = 0;
      return node;
    }
  }
  if (k == 0) return -1;
  int64_t parent = take_node(a, k - 1);
  if (parent < 0) return -1;
  uint32_t first = (uint32_t)parent * 8;
  for (uint32_t c = 7; c >= 1; c--) {
    a->is_free[k][first + c] = 1;
    if (push(l, first + c) != 0) return -1;
  }
  return first;
}

int64_t lc_atlas_alloc(lc_Atlas *a, int level)
{
  if (level < 0 || level >= a->levels) return -1;
  int64_t node = take_node(a, level);
  if (node < 0) return -1;
  a->used += cells_at(a, level);
  return node * (int64_t)cells_at(a, level);
}

void lc_atlas_release(lc_Atlas *a, uint32_t offset, int level)
{
  a->used -= cells_at(a, level);
  uint32_t node = (uint32_t)(offset / cells_at(a, level));
  for (int k = level; k > 0; k--) {
    uint32_t first = node & ~7u;
    int all_free = 1;
    for (uint32_t c = 0; c < 8; c++) all_free &= c + first == node || a->is_free[k][first + c];
    if (!all_free) {
      a->is_free[k][node] = 1;
      push(&a->free_list[k], node);
      return;
    }
    for (uint32_t c = 0; c < 8; c++) a->is_free[k][first + c] = 0;
    node = first / 8;
  }
  a->is_free[0][node] = 1;
  push(&a->free_list[0], node);
}

uint64_t lc_atlas_used(const lc_Atlas *a) { return a->used; }

uint32_t lc_atlas_slots_for(const uint32_t *count, uint32_t block, int levels)
{
  uint64_t voxels = 0, slot = lc_level_cells(block, 0);
  for (int k = 0; k < levels; k++) voxels += (uint64_t)count[k] * lc_level_cells(block, k);
  return (uint32_t)((voxels + slot - 1) / slot);
}
