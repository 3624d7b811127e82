#include "atlas.h"

#include <stdlib.h>

#include "pyramid.h"

/* Level k has slots * 8^k nodes; node i covers voxels [i, i+1) * (B >> k)^3.
   A node is free when its bit is set; the free nodes of each level are also
   in a min-heap by address, so a request takes the lowest free node (which is
   what lets compaction move every brick down). The heaps delete lazily: a node
   whose bit was cleared by a merge stays in its heap until it surfaces or the
   heap is swept. */
typedef struct NodeHeap {
  uint32_t *items;
  uint32_t count, capacity;
} NodeHeap;

struct lc_Atlas {
  uint32_t slots, block;
  int levels;
  uint64_t *is_free[LC_MAX_LEVELS]; /* bit per node */
  uint64_t nfree[LC_MAX_LEVELS];    /* set bits per level */
  NodeHeap heap[LC_MAX_LEVELS];
  uint64_t used;
};

static uint64_t nodes_at(const lc_Atlas *a, int k) { return (uint64_t)a->slots << (3 * k); }

static uint64_t cells_at(const lc_Atlas *a, int k) { return lc_level_cells(a->block, k); }

static int test_bit(const lc_Atlas *a, int k, uint32_t node) { return (int)(a->is_free[k][node >> 6] >> (node & 63)) & 1; }

static void set_free(lc_Atlas *a, int k, uint32_t node, int is_free)
{
  uint64_t bit = 1ull << (node & 63);
  if (is_free == test_bit(a, k, node)) return;
  a->nfree[k] += is_free ? 1 : (uint64_t)-1;
  if (is_free) a->is_free[k][node >> 6] |= bit;
  else a->is_free[k][node >> 6] &= ~bit;
}

static void sift_down(NodeHeap *h, uint32_t i)
{
  for (;;) {
    uint32_t l = 2 * i + 1, m = i;
    if (l < h->count && h->items[l] < h->items[m]) m = l;
    if (l + 1 < h->count && h->items[l + 1] < h->items[m]) m = l + 1;
    if (m == i) return;
    uint32_t t = h->items[i];
    h->items[i] = h->items[m];
    h->items[m] = t;
    i = m;
  }
}

/* Drops the nodes that are no longer free, keeping the heap order. */
static void sweep(lc_Atlas *a, int k)
{
  NodeHeap *h = &a->heap[k];
  uint32_t n = 0;
  for (uint32_t i = 0; i < h->count; i++)
    if (test_bit(a, k, h->items[i])) h->items[n++] = h->items[i];
  h->count = n;
  for (uint32_t i = n / 2; i-- > 0;) sift_down(h, i);
}

/* Marks node free at level k and queues it. */
static int push_free(lc_Atlas *a, int k, uint32_t node)
{
  NodeHeap *h = &a->heap[k];
  set_free(a, k, node, 1);
  if (h->count == h->capacity && h->count > 2 * a->nfree[k] + 64) sweep(a, k);
  if (h->count == h->capacity) {
    uint32_t cap = h->capacity ? 2 * h->capacity : 64;
    uint32_t *items = realloc(h->items, cap * sizeof *items);
    if (!items) return -1;
    h->items = items;
    h->capacity = cap;
  }
  uint32_t i = h->count++;
  for (; i > 0 && h->items[(i - 1) / 2] > node; i = (i - 1) / 2) h->items[i] = h->items[(i - 1) / 2];
  h->items[i] = node;
  return 0;
}

/* The lowest free node of level k, removed from the free set; -1 if none. */
static int64_t pop_free(lc_Atlas *a, int k)
{
  NodeHeap *h = &a->heap[k];
  while (h->count > 0) {
    uint32_t node = h->items[0];
    h->items[0] = h->items[--h->count];
    sift_down(h, 0);
    if (test_bit(a, k, node)) {
      set_free(a, k, node, 0);
      return node;
    }
  }
  return -1;
}

/* Every slot free, nothing used. The bit arrays are allocated afresh rather
   than cleared: the fine levels' arrays are large (a bit per voxel at the
   finest) and calloc leaves the pages no split ever reaches unmapped. */
static int reset(lc_Atlas *a)
{
  for (int k = 0; k < a->levels; k++) {
    free(a->is_free[k]);
    if (!(a->is_free[k] = calloc((nodes_at(a, k) + 63) / 64, sizeof(uint64_t)))) return -1;
    a->nfree[k] = 0;
    a->heap[k].count = 0;
  }
  a->used = 0;
  for (uint32_t s = 0; s < a->slots; s++)
    if (push_free(a, 0, s) != 0) return -1;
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
  if (reset(a) != 0) goto fail;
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
    free(a->heap[k].items);
  }
  free(a);
}

/* The lowest free node of level k, split from the lowest larger one when
   level k has none; -1 if none. */
static int64_t take_node(lc_Atlas *a, int k)
{
  int64_t node = pop_free(a, k);
  if (node >= 0 || k == 0) return node;
  int64_t parent = take_node(a, k - 1);
  if (parent < 0) return -1;
  uint32_t first = (uint32_t)parent * 8;
  for (uint32_t c = 1; c < 8; c++)
    if (push_free(a, k, first + c) != 0) return -1;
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
    for (uint32_t c = 0; c < 8; c++) all_free &= c + first == node || test_bit(a, k, first + c);
    if (!all_free) {
      push_free(a, k, node);
      return;
    }
    for (uint32_t c = 0; c < 8; c++) set_free(a, k, first + c, 0);
    node = first / 8;
  }
  push_free(a, 0, node);
}

uint64_t lc_atlas_used(const lc_Atlas *a) { return a->used; }

uint64_t lc_atlas_capacity(const lc_Atlas *a) { return (uint64_t)a->slots * cells_at(a, 0); }

double lc_atlas_fragmentation(const lc_Atlas *a)
{
  uint64_t free_cells = lc_atlas_capacity(a) - a->used;
  return free_cells ? 1.0 - (double)(a->nfree[0] * cells_at(a, 0)) / (double)free_cells : 0.0;
}

static int by_from(const void *pa, const void *pb)
{
  const lc_AtlasMove *a = pa, *b = pb;
  return a->from < b->from ? -1 : a->from > b->from;
}

void lc_atlas_sort_moves(lc_AtlasMove *moves, uint32_t n) { qsort(moves, n, sizeof *moves, by_from); }

int lc_atlas_compact(lc_Atlas *a, lc_AtlasMove *moves, uint32_t n)
{
  lc_atlas_sort_moves(moves, n);
  if (reset(a) != 0) return -1;
  /* In address order each brick takes the lowest free node of its level. The
     bricks before it sit below its old place, so that place is free, hence so
     is a node at or below it; above it nothing has moved yet. */
  for (uint32_t i = 0; i < n; i++) {
    int64_t to = lc_atlas_alloc(a, moves[i].level);
    if (to < 0 || to > (int64_t)moves[i].from) return -1;
    moves[i].to = (uint32_t)to;
  }
  return 0;
}

uint32_t lc_atlas_slots_for(const uint32_t *count, uint32_t block, int levels)
{
  uint64_t voxels = 0, slot = lc_level_cells(block, 0);
  for (int k = 0; k < levels; k++) voxels += (uint64_t)count[k] * lc_level_cells(block, k);
  return (uint32_t)((voxels + slot - 1) / slot);
}
