/* The RAM cache of decoded block levels, shared by the I/O workers (who fill
   it) and the render thread (who uploads from it). A key is a named pair
   (table entry, level). Entries are LRU-evicted so that all of them together
   stay within a byte budget; ones a caller holds (acquired and not yet
   released) are never evicted, so held ones alone may exceed it. The budget
   counts what an entry really takes: its data and its bookkeeping
   (lc_cache_entry_cost).
   Thread-safe: every call takes the cache's lock, never for longer than a
   lookup, an insert or an eviction. */
#ifndef LC_CACHE_H
#define LC_CACHE_H

#include <stddef.h>
#include <stdint.h>

#include "lodcast.h"

typedef struct lc_BrickKey {
  uint32_t entry; /* block-table entry (Z-order) */
  uint32_t level;
} lc_BrickKey;

typedef struct lc_Cache lc_Cache;

typedef struct lc_CacheStats {
  uint64_t hits, misses;        /* lc_cache_acquire found / did not find the key */
  uint64_t evictions;
  uint64_t bytes;               /* bytes the cache takes: decoded data plus per-entry bookkeeping
                                   (the sum of lc_cache_entry_cost over the entries) */
  uint64_t budget;              /* bytes the entries may take */
  uint32_t entries;
  uint64_t held_bytes;          /* of the entries held now: after a call returns, bytes is within
                                   budget, or every entry is held */
} lc_CacheStats;

/* What an entry of `bytes` decoded bytes costs against the budget and in
   lc_CacheStats.bytes: bytes plus a fixed overhead per entry. */
uint64_t lc_cache_entry_cost(size_t bytes);

/* An empty cache whose entries take at most budget bytes (more only while the
   held ones alone take more). NULL when out of memory. */
lc_Cache *lc_cache_new(uint64_t budget);

/* Frees every entry; NULL is fine. No entry may be held. */
void lc_cache_free(lc_Cache *c);

/* Adds key with the `bytes` bytes at data, which the cache takes over (it frees
   them with free()), with `holds` holds (0: none) taken before anything is
   evicted (each needs an lc_cache_release), so an entry larger than the budget
   still reaches those it is for: what a producer hands to consumers waiting
   for key. Then evicts least recently used unheld entries until the entries
   are within the budget or all held. A key already present keeps its old data (the holds go to it) and
   data is freed. Unless held is NULL, *held receives the data held, the old
   data when key was present; NULL on failure. The holds count no hit or miss.
   Returns LC_OK, or LC_E_NOMEM (data is freed then too), or LC_E_USAGE when
   data is NULL (acquire's NULL means absent, so even an empty entry needs a
   pointer). */
int lc_cache_insert_held(lc_Cache *c, lc_BrickKey key, void *data, size_t bytes, uint32_t holds,
                         const void **held);

/* The data of key, held until lc_cache_release (it is not evicted meanwhile),
   and marked most recently used; NULL (a miss) when absent. Counts a hit or a
   miss unless `quiet` (for probes that are not real requests). */
const void *lc_cache_acquire(lc_Cache *c, lc_BrickKey key, int quiet);

/* Ends one hold of key (each acquire that returned data needs one release); a
   key not held is ignored. The last hold's end makes the entry most recently
   used and evicts as lc_cache_insert_held does when the budget no longer holds. */
void lc_cache_release(lc_Cache *c, lc_BrickKey key);

/* 1 when key is present (no hold, no hit or miss counted). */
int lc_cache_contains(lc_Cache *c, lc_BrickKey key);

/* The counters and sizes now. */
void lc_cache_stats(lc_Cache *c, lc_CacheStats *out);

#endif
