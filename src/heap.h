/* The stream's request queue: a binary max-heap of lc_StreamRequest by
   priority (ties: lower entry, then lower level first, so the order is the
   same on every run), indexed by key so that a key is queued at most once and
   its priority can be raised in place. Not thread-safe: its owner locks. */
#ifndef LC_HEAP_H
#define LC_HEAP_H

#include <stdint.h>

#include "keymap.h"
#include "stream.h"

/* Owned by its user, who embeds it; zero-initialised it is an empty heap. */
typedef struct lc_Heap {
  lc_StreamRequest *items;  /* count of them, in heap order: items[0] comes first */
  uint32_t count, capacity;
  lc_KeyMap where;          /* key -> its index in items */
} lc_Heap;

/* Frees the heap's memory and leaves it empty (usable again). */
void lc_heap_free(lc_Heap *h);

/* Queues r, or raises the priority of r's key when it is queued lower (a
   higher one is kept). A NaN priority counts as -infinity. Returns LC_OK, or
   LC_E_NOMEM with the heap unchanged. */
int lc_heap_push(lc_Heap *h, lc_StreamRequest r);

/* Removes the first request into *out; 0 when the heap is empty. */
int lc_heap_pop(lc_Heap *h, lc_StreamRequest *out);

/* 1 when key is queued. */
int lc_heap_contains(const lc_Heap *h, lc_BrickKey key);

/* Removes every request, keeping the memory for reuse. */
void lc_heap_clear(lc_Heap *h);

#endif
