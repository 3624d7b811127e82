/* The indexed max-heap of requests (heap.h): every move of an item updates its
   index entry, which never fails for a key already present. */
#include "heap.h"

#include <math.h>
#include <stdlib.h>

void lc_heap_free(lc_Heap *h)
{
  free(h->items);
  lc_keymap_free(&h->where);
  *h = (lc_Heap){0};
}

/* 1 when a comes out before b. */
static int before(const lc_StreamRequest *a, const lc_StreamRequest *b)
{
  if (a->priority != b->priority) return a->priority > b->priority;
  if (a->key.entry != b->key.entry) return a->key.entry < b->key.entry;
  return a->key.level < b->key.level;
}

static void place(lc_Heap *h, uint32_t i, lc_StreamRequest r)
{
  h->items[i] = r;
  lc_keymap_put(&h->where, r.key, i);
}

static void sift_up(lc_Heap *h, uint32_t i)
{
  lc_StreamRequest r = h->items[i];
  while (i > 0 && before(&r, &h->items[(i - 1) / 2])) {
    place(h, i, h->items[(i - 1) / 2]);
    i = (i - 1) / 2;
  }
  place(h, i, r);
}

static void sift_down(lc_Heap *h, uint32_t i)
{
  lc_StreamRequest r = h->items[i];
  for (;;) {
    uint32_t child = 2 * i + 1;
    if (child >= h->count) break;
    if (child + 1 < h->count && before(&h->items[child + 1], &h->items[child])) child++;
    if (!before(&h->items[child], &r)) break;
    place(h, i, h->items[child]);
    i = child;
  }
  place(h, i, r);
}

static int reserve_one(lc_Heap *h)
{
  if (h->count < h->capacity) return 0;
  uint32_t capacity = h->capacity ? 2 * h->capacity : 64;
  if (capacity <= h->capacity) return -1;
  lc_StreamRequest *grown = realloc(h->items, (size_t)capacity * sizeof *grown);
  if (!grown) return -1;
  h->items = grown;
  h->capacity = capacity;
  return 0;
}

int lc_heap_push(lc_Heap *h, lc_StreamRequest r)
{
  if (isnan(r.priority)) r.priority = -INFINITY;
  uint32_t i;
  if (lc_keymap_get(&h->where, r.key, &i)) {
    if (before(&r, &h->items[i])) {
      h->items[i].priority = r.priority;
      sift_up(h, i);
    }
    return LC_OK;
  }
  /* Room in both the array and the index first, so a failure changes nothing. */
  if (reserve_one(h) != 0 || lc_keymap_put(&h->where, r.key, h->count) != LC_OK) return LC_E_NOMEM;
  h->items[h->count++] = r;
  sift_up(h, h->count - 1);
  return LC_OK;
}

int lc_heap_pop(lc_Heap *h, lc_StreamRequest *out)
{
  if (h->count == 0) return 0;
  *out = h->items[0];
  lc_keymap_remove(&h->where, out->key);
  if (--h->count > 0) {
    h->items[0] = h->items[h->count];
    sift_down(h, 0);
  }
  return 1;
}

int lc_heap_contains(const lc_Heap *h, lc_BrickKey key) { return lc_keymap_get(&h->where, key, NULL); }

void lc_heap_clear(lc_Heap *h)
{
  h->count = 0;
  lc_keymap_clear(&h->where);
}
