/* The block cache (cache.h): entries live in one array of slots, found through
   a keymap from key to slot, and the entries nobody holds are on an LRU list
   through the slots. Held entries are off that list, so eviction only ever
   takes its tail; the budget bounds the list's bytes and the held ones together. */
#include "cache.h"

#include <pthread.h>
#include <stdlib.h>

#include "keymap.h"

#define NONE UINT32_MAX /* end of a list of slots */

typedef struct Entry {
  lc_BrickKey key;
  void *data;          /* NULL: a free slot, on the free list */
  size_t bytes;
  uint32_t holds;
  uint32_t prev, next; /* LRU neighbours (prev is more recent); next links the free list too */
} Entry;

/* What an entry takes beside its data: its slot, its keymap slots (the map is
   at most half full, so two or more per key) and the malloc header of its
   data (16 bytes with glibc's rounding). Charged to the budget, or a cache of
   many small levels would hold far more memory than it was given. */
#define ENTRY_OVERHEAD (sizeof(Entry) + 2 * sizeof(lc_KeySlot) + 16)

struct lc_Cache {
  pthread_mutex_t lock;
  lc_KeyMap index;     /* key -> slot */
  Entry *slots;
  uint32_t capacity, free_head;
  uint32_t mru, lru;   /* ends of the LRU list */
  uint64_t budget;
  uint64_t lru_bytes, held_bytes;  /* entry costs, not bare data bytes */
  uint64_t hits, misses, evictions;
  uint32_t entries;
};

uint64_t lc_cache_entry_cost(size_t bytes) { return (uint64_t)bytes + ENTRY_OVERHEAD; }

lc_Cache *lc_cache_new(uint64_t budget)
{
  lc_Cache *c = calloc(1, sizeof *c);
  if (!c) return NULL;
  pthread_mutex_init(&c->lock, NULL);
  c->free_head = c->mru = c->lru = NONE;
  c->budget = budget;
  return c;
}

void lc_cache_free(lc_Cache *c)
{
  if (!c) return;
  for (uint32_t i = 0; i < c->capacity; i++) free(c->slots[i].data);
  free(c->slots);
  lc_keymap_free(&c->index);
  pthread_mutex_destroy(&c->lock);
  free(c);
}

static void lru_push_front(lc_Cache *c, uint32_t i)
{
  Entry *e = &c->slots[i];
  e->prev = NONE;
  e->next = c->mru;
  if (c->mru != NONE) c->slots[c->mru].prev = i;
  c->mru = i;
  if (c->lru == NONE) c->lru = i;
  c->lru_bytes += lc_cache_entry_cost(e->bytes);
}

static void lru_unlink(lc_Cache *c, uint32_t i)
{
  Entry *e = &c->slots[i];
  if (e->prev != NONE) c->slots[e->prev].next = e->next;
  else c->mru = e->next;
  if (e->next != NONE) c->slots[e->next].prev = e->prev;
  else c->lru = e->prev;
  c->lru_bytes -= lc_cache_entry_cost(e->bytes);
}

static void give_slot(lc_Cache *c, uint32_t i)
{
  c->slots[i] = (Entry){.data = NULL, .next = c->free_head};
  c->free_head = i;
}

/* A free slot's index (the array doubles when none is left), or NONE when out of memory. */
static uint32_t take_slot(lc_Cache *c)
{
  if (c->free_head == NONE) {
    uint32_t capacity = c->capacity ? 2 * c->capacity : 64;
    if (capacity <= c->capacity) return NONE; /* 2^32 slots: never NONE as an index */
    Entry *grown = realloc(c->slots, (size_t)capacity * sizeof *grown);
    if (!grown) return NONE;
    c->slots = grown;
    uint32_t old = c->capacity;
    c->capacity = capacity;
    /* Pushed from the top down, so the lowest new slot is taken first. */
    while (capacity-- > old) give_slot(c, capacity);
  }
  uint32_t i = c->free_head;
  c->free_head = c->slots[i].next;
  return i;
}

/* Evicts from the LRU end until all entries, held ones included, are within
   the budget, or only held ones are left: a frame holding many levels makes
   room for them rather than pushing the process over. */
static void evict_over_budget(lc_Cache *c)
{
  while (c->lru != NONE && c->lru_bytes + c->held_bytes > c->budget) {
    uint32_t i = c->lru;
    lru_unlink(c, i);
    lc_keymap_remove(&c->index, c->slots[i].key);
    free(c->slots[i].data);
    give_slot(c, i);
    c->entries--;
    c->evictions++;
  }
}

/* Takes one hold of slot i: the entry leaves the LRU list while held. */
static void hold(lc_Cache *c, uint32_t i)
{
  Entry *e = &c->slots[i];
  if (e->holds++ > 0) return;
  lru_unlink(c, i);
  c->held_bytes += lc_cache_entry_cost(e->bytes);
}

/* Adds a new entry for key in a free slot, with `holds` holds; LC_E_NOMEM when
   no slot or index room can be had. */
static int add_entry(lc_Cache *c, lc_BrickKey key, void *data, size_t bytes, uint32_t holds, uint32_t *slot)
{
  uint32_t i = take_slot(c);
  if (i == NONE) return LC_E_NOMEM;
  if (lc_keymap_put(&c->index, key, i) != LC_OK) {
    give_slot(c, i);
    return LC_E_NOMEM;
  }
  c->slots[i] = (Entry){.key = key, .data = data, .bytes = bytes};
  c->entries++;
  lru_push_front(c, i);
  for (uint32_t k = 0; k < holds; k++) hold(c, i);
  *slot = i;
  return LC_OK;
}

int lc_cache_insert_held(lc_Cache *c, lc_BrickKey key, void *data, size_t bytes, uint32_t holds,
                         const void **held)
{
  if (held) *held = NULL;
  if (!data) return LC_E_USAGE;
  pthread_mutex_lock(&c->lock);
  uint32_t i = NONE;
  int rc = LC_OK;
  if (lc_keymap_get(&c->index, key, &i)) {
    free(data);
    for (uint32_t k = 0; k < holds; k++) hold(c, i);
  } else if ((rc = add_entry(c, key, data, bytes, holds, &i)) != LC_OK) {
    free(data);
  }
  if (held) *held = rc == LC_OK ? c->slots[i].data : NULL;
  evict_over_budget(c);
  pthread_mutex_unlock(&c->lock);
  return rc;
}

const void *lc_cache_acquire(lc_Cache *c, lc_BrickKey key, int quiet)
{
  uint32_t i;
  const void *data = NULL;
  pthread_mutex_lock(&c->lock);
  if (lc_keymap_get(&c->index, key, &i)) {
    hold(c, i);
    data = c->slots[i].data;
  }
  if (!quiet) {
    if (data) c->hits++;
    else c->misses++;
  }
  pthread_mutex_unlock(&c->lock);
  return data;
}

void lc_cache_release(lc_Cache *c, lc_BrickKey key)
{
  uint32_t i;
  pthread_mutex_lock(&c->lock);
  if (lc_keymap_get(&c->index, key, &i) && c->slots[i].holds > 0) {
    Entry *e = &c->slots[i];
    if (--e->holds == 0) {
      c->held_bytes -= lc_cache_entry_cost(e->bytes);
      lru_push_front(c, i);
      evict_over_budget(c);
    }
  }
  pthread_mutex_unlock(&c->lock);
}

int lc_cache_contains(lc_Cache *c, lc_BrickKey key)
{
  pthread_mutex_lock(&c->lock);
  int present = lc_keymap_get(&c->index, key, NULL);
  pthread_mutex_unlock(&c->lock);
  return present;
}

void lc_cache_stats(lc_Cache *c, lc_CacheStats *out)
{
  pthread_mutex_lock(&c->lock);
  *out = (lc_CacheStats){.hits = c->hits, .misses = c->misses, .evictions = c->evictions,
                         .bytes = c->lru_bytes + c->held_bytes, .budget = c->budget,
                         .entries = c->entries, .held_bytes = c->held_bytes};
  pthread_mutex_unlock(&c->lock);
}
