/* The block cache and the keymap under it: the keymap against a plain array
   through many puts and removes; the cache's LRU order exactly, the byte
   budget (held entries included) after every call of a random sequence (every byte figure an entry
   cost, bookkeeping included), held entries never evicted, duplicate inserts,
   exact counters, and threads sharing one cache (each checking the bytes it
   holds, for the sanitizers to watch). */
#include <pthread.h>
#include <stdint.h>
#include <string.h>

#include "cache.h"
#include "check.h"
#include "keymap.h"

/* ---- keymap ---- */

enum { KM_ENTRIES = 300, KM_LEVELS = 7 };

static void check_keymap(void)
{
  static uint32_t ref[KM_ENTRIES][KM_LEVELS]; /* value + 1, 0 when absent */
  lc_KeyMap m = {0};
  size_t present = 0;
  int bad = 0;
  CHECK(!lc_keymap_get(&m, (lc_BrickKey){1, 2}, NULL) && !lc_keymap_remove(&m, (lc_BrickKey){1, 2}),
        "an empty map has nothing");
  for (int op = 0; op < 200000; op++) {
    lc_BrickKey k = {rng() % KM_ENTRIES, rng() % KM_LEVELS};
    uint32_t *r = &ref[k.entry][k.level], v;
    /* Removes as often as puts, so runs are broken up everywhere. */
    if (rng() % 2) {
      uint32_t value = rng() % 1000000;
      bad += lc_keymap_put(&m, k, value) != LC_OK;
      present += *r == 0;
      *r = value + 1;
    } else {
      bad += lc_keymap_remove(&m, k) != (*r != 0);
      present -= *r != 0;
      *r = 0;
    }
    if (op % 1000 == 0)
      for (uint32_t e = 0; e < KM_ENTRIES; e++)
        for (uint32_t l = 0; l < KM_LEVELS; l++) {
          int found = lc_keymap_get(&m, (lc_BrickKey){e, l}, &v);
          bad += found != (ref[e][l] != 0) || (found && v + 1 != ref[e][l]);
        }
  }
  CHECK(bad == 0, "%d keymap answers differ from the reference", bad);
  CHECK(m.count == present, "count %zu, %zu present", m.count, present);
  CHECK(2 * m.count <= m.capacity, "at most half full: %zu of %zu", m.count, m.capacity);
  lc_keymap_clear(&m);
  CHECK(m.count == 0 && !lc_keymap_get(&m, (lc_BrickKey){0, 0}, NULL), "clear empties the map");
  lc_keymap_free(&m);
  CHECK(lc_brick_key_hash((lc_BrickKey){1, 0}) != lc_brick_key_hash((lc_BrickKey){0, 1}),
        "entry and level are not interchangeable in the hash");
}

/* ---- cache ---- */

/* bytes bytes all equal to a value of key's own, malloc'ed. */
static void *level_data(lc_BrickKey key, size_t bytes)
{
  uint8_t *p = malloc(bytes ? bytes : 1);
  if (!p) abort();
  memset(p, (int)(key.entry * 7 + key.level + 1), bytes);
  return p;
}

static int data_is(const void *data, lc_BrickKey key, size_t bytes)
{
  const uint8_t *p = data;
  for (size_t i = 0; i < bytes; i++)
    if (p[i] != (uint8_t)(key.entry * 7 + key.level + 1)) return 0;
  return 1;
}

static lc_BrickKey K(uint32_t entry) { return (lc_BrickKey){entry, 0}; }

static uint64_t cost(size_t bytes) { return lc_cache_entry_cost(bytes); }

/* The data size whose entry costs exactly `total`. */
static size_t data_costing(uint64_t total) { return (size_t)(total - cost(0)); }

static void insert(lc_Cache *c, lc_BrickKey key, size_t bytes)
{
  CHECK(lc_cache_insert_held(c, key, level_data(key, bytes), bytes, 0, NULL) == LC_OK, "insert %u", key.entry);
}

/* Acquire and release: marks key most recently used. */
static void touch(lc_Cache *c, lc_BrickKey key)
{
  CHECK(lc_cache_acquire(c, key, 1) != NULL, "touch %u", key.entry);
  lc_cache_release(c, key);
}

static void check_entry_cost(void)
{
  CHECK(cost(0) > 0 && cost(100) - cost(0) == 100, "an entry costs its bytes plus %llu of bookkeeping",
        (unsigned long long)cost(0));
  /* the bookkeeping counts: three 100-byte levels do not all fit 300 bytes */
  lc_Cache *c = lc_cache_new(300);
  for (uint32_t i = 0; i < 3; i++) insert(c, K(i), 100);
  const uint32_t fit = (uint32_t)(300 / cost(100));
  lc_CacheStats st;
  lc_cache_stats(c, &st);
  CHECK(fit < 3 && !lc_cache_contains(c, K(0)) && st.entries == fit && st.bytes == fit * cost(100) &&
            st.evictions == 3 - fit,
        "300 bytes hold %u 100-byte levels: entries %u bytes %llu", fit, st.entries, (unsigned long long)st.bytes);
  lc_cache_free(c);
}

static void check_lru_order(void)
{
  const uint64_t budget = 3 * cost(100);
  lc_Cache *c = lc_cache_new(budget);
  enum { A, B, C, D, E, F };
  insert(c, K(A), 100);
  insert(c, K(B), 100);
  insert(c, K(C), 100);
  touch(c, K(A));
  insert(c, K(D), 100);
  CHECK(!lc_cache_contains(c, K(B)) && lc_cache_contains(c, K(A)) && lc_cache_contains(c, K(C)),
        "d evicts b, the least recently used");
  insert(c, K(E), 100);
  CHECK(!lc_cache_contains(c, K(C)) && lc_cache_contains(c, K(A)), "e evicts c");
  insert(c, K(F), 100);
  CHECK(!lc_cache_contains(c, K(A)) && lc_cache_contains(c, K(D)), "f evicts a, touched before d came");
  /* one entry over budget evicts as many as it takes, oldest first */
  insert(c, K(7), data_costing(2 * cost(100)));
  CHECK(!lc_cache_contains(c, K(D)) && !lc_cache_contains(c, K(E)) && lc_cache_contains(c, K(F)) &&
            lc_cache_contains(c, K(7)),
        "the cost of two evicts d and e, not f");
  lc_CacheStats st;
  lc_cache_stats(c, &st);
  CHECK(st.evictions == 5 && st.entries == 2 && st.bytes == budget && st.budget == budget,
        "evictions %llu entries %u bytes %llu", (unsigned long long)st.evictions, st.entries,
        (unsigned long long)st.bytes);
  /* an unheld entry larger than the whole budget does not stay */
  insert(c, K(8), data_costing(budget + 1));
  CHECK(!lc_cache_contains(c, K(8)) && !lc_cache_contains(c, K(7)) && !lc_cache_contains(c, K(F)),
        "one byte over the budget evicts everything, itself included");
  lc_cache_free(c);
}

static void check_held(void)
{
  lc_Cache *c = lc_cache_new(2 * cost(100));
  insert(c, K(1), 100);
  const void *held = lc_cache_acquire(c, K(1), 0);
  for (uint32_t i = 2; i < 20; i++) insert(c, K(i), 100);
  CHECK(lc_cache_acquire(c, K(1), 1) == held && data_is(held, K(1), 100), "held survives 18 inserts with its data");
  lc_cache_release(c, K(1));
  lc_CacheStats st;
  lc_cache_stats(c, &st);
  CHECK(st.held_bytes == cost(100) && st.bytes == 2 * cost(100) && st.entries == 2 && lc_cache_contains(c, K(19)),
        "the held entry counts in the budget: held %llu bytes %llu entries %u", (unsigned long long)st.held_bytes,
        (unsigned long long)st.bytes, st.entries);
  lc_cache_release(c, K(1));
  insert(c, K(20), 100);
  lc_cache_stats(c, &st);
  CHECK(st.held_bytes == 0 && st.entries == 2 && lc_cache_contains(c, K(1)) && !lc_cache_contains(c, K(19)),
        "released, it is the most recently used: 19 goes, not 1");
  lc_cache_release(c, K(1));
  lc_cache_release(c, K(99));
  CHECK(lc_cache_contains(c, K(1)), "a release without a hold is ignored");
  lc_cache_free(c);
}

static void check_duplicates_and_counters(void)
{
  lc_Cache *c = lc_cache_new(1000);
  lc_BrickKey k = {5, 2};
  insert(c, k, 64);
  const void *first = lc_cache_acquire(c, k, 0);
  lc_cache_release(c, k);
  void *other = malloc(64);
  memset(other, 0xEE, 64);
  CHECK(lc_cache_insert_held(c, k, other, 64, 0, NULL) == LC_OK, "duplicate insert succeeds");
  const void *now = lc_cache_acquire(c, k, 0);
  CHECK(now == first && data_is(now, k, 64), "the old data stays (the new is freed: the sanitizers see it)");
  lc_cache_release(c, k);
  CHECK(lc_cache_acquire(c, (lc_BrickKey){5, 3}, 0) == NULL, "absent key: a miss");
  CHECK(lc_cache_acquire(c, (lc_BrickKey){6, 2}, 1) == NULL, "absent key, quietly");
  CHECK(lc_cache_acquire(c, k, 1) == first, "quiet hit");
  lc_cache_release(c, k);
  CHECK(lc_cache_contains(c, k) && !lc_cache_contains(c, (lc_BrickKey){2, 5}), "contains");
  const void *held = first;
  CHECK(lc_cache_insert_held(c, (lc_BrickKey){9, 0}, NULL, 0, 1, &held) == LC_E_USAGE && held == NULL,
        "NULL data is refused");
  CHECK(!lc_cache_contains(c, (lc_BrickKey){9, 0}), "and not added");
  /* an empty entry is present, not absent, and costs its bookkeeping */
  insert(c, (lc_BrickKey){9, 1}, 0);
  CHECK(lc_cache_acquire(c, (lc_BrickKey){9, 1}, 0) != NULL, "an empty entry is a hit");
  lc_cache_release(c, (lc_BrickKey){9, 1});
  lc_CacheStats st;
  lc_cache_stats(c, &st);
  CHECK(st.hits == 3 && st.misses == 1 && st.evictions == 0 && st.entries == 2 && st.bytes == cost(64) + cost(0),
        "hits %llu misses %llu evictions %llu entries %u bytes %llu", (unsigned long long)st.hits,
        (unsigned long long)st.misses, (unsigned long long)st.evictions, st.entries,
        (unsigned long long)st.bytes);
  lc_cache_free(c);
}

static void check_insert_held(void)
{
  lc_Cache *c = lc_cache_new(cost(60));
  insert(c, K(1), 60);
  const void *held = NULL;
  lc_BrickKey big = K(2);
  CHECK(lc_cache_insert_held(c, big, level_data(big, 500), 500, 2, &held) == LC_OK && held != NULL,
        "insert 500 bytes with two holds into a budget of one 60-byte level");
  CHECK(data_is(held, big, 500) && lc_cache_contains(c, big) && !lc_cache_contains(c, K(1)),
        "held over budget, and the unheld entry made room for it");
  lc_CacheStats st;
  lc_cache_stats(c, &st);
  CHECK(st.held_bytes == cost(500) && st.bytes == cost(500) && st.evictions == 1, "held %llu bytes %llu",
        (unsigned long long)st.held_bytes, (unsigned long long)st.bytes);
  lc_cache_release(c, big);
  CHECK(lc_cache_contains(c, big), "one hold left");
  lc_cache_release(c, big);
  lc_cache_stats(c, &st);
  CHECK(!lc_cache_contains(c, big) && st.evictions == 2 && st.bytes == 0, "the last release evicts the big one");
  insert(c, K(1), 60);
  const void *first = lc_cache_acquire(c, K(1), 1), *again;
  lc_cache_release(c, K(1));
  CHECK(lc_cache_insert_held(c, K(1), level_data(K(1), 60), 60, 1, &again) == LC_OK && again == first,
        "a present key hands over its old data");
  lc_cache_release(c, K(1));
  lc_cache_stats(c, &st);
  CHECK(st.hits == 0 && st.misses == 0 && st.held_bytes == 0 && st.entries == 1 && st.bytes == cost(60),
        "holds given at insert are no hits");
  lc_cache_free(c);
}

/* Random inserts, holds and releases; after every call the entries' cost is
   within the budget unless all of them are held, the bytes are the cost of
   the keys present, and no held key ever goes. */
static void check_budget_random(void)
{
  enum { KEYS = 64, BUDGET = 5000 };
  lc_Cache *c = lc_cache_new(BUDGET);
  uint32_t holds[KEYS] = {0};
  size_t size[KEYS] = {0};
  int over = 0, lost = 0, failed = 0, miscounted = 0;
  for (int op = 0; op < 20000; op++) {
    uint32_t i = rng() % KEYS, what = rng() % 10;
    if (what < 5) {
      size_t bytes = 1 + rng() % 700;
      if (!lc_cache_contains(c, K(i))) size[i] = bytes; /* a present key keeps its old data */
      failed += lc_cache_insert_held(c, K(i), level_data(K(i), bytes), bytes, 0, NULL) != LC_OK;
    } else if (what < 7) {
      if (lc_cache_acquire(c, K(i), 0)) holds[i]++;
    } else if (holds[i] > 0) {
      lc_cache_release(c, K(i));
      holds[i]--;
    }
    lc_CacheStats st;
    lc_cache_stats(c, &st);
    over += st.bytes > BUDGET && st.bytes != st.held_bytes;
    uint64_t present = 0, held = 0;
    uint32_t entries = 0;
    for (uint32_t k = 0; k < KEYS; k++) {
      int here = lc_cache_contains(c, K(k));
      lost += holds[k] && !here;
      present += here ? cost(size[k]) : 0;
      held += holds[k] ? cost(size[k]) : 0;
      entries += (uint32_t)here;
    }
    miscounted += st.bytes != present || st.held_bytes != held || st.entries != entries;
  }
  CHECK(failed == 0, "%d inserts failed", failed);
  CHECK(over == 0, "%d times over budget", over);
  CHECK(lost == 0, "%d times a held key went", lost);
  CHECK(miscounted == 0, "%d times the bytes or entries were not those of the keys present", miscounted);
  for (uint32_t k = 0; k < KEYS; k++)
    while (holds[k]--) lc_cache_release(c, K(k));
  lc_cache_free(c);
}

/* ---- threads ---- */

enum { THREADS = 4, THREAD_OPS = 20000, THREAD_KEYS = 200 };

typedef struct Share {
  lc_Cache *c;
  uint32_t seed;
  int bad;
  uint64_t acquires;
} Share;

static void *hammer(void *arg)
{
  Share *sh = arg;
  uint64_t state = sh->seed;
  for (int op = 0; op < THREAD_OPS; op++) {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    uint32_t r = (uint32_t)(state >> 33);
    lc_BrickKey key = {r % THREAD_KEYS, (r >> 8) % 3};
    size_t bytes = 32 + key.entry;
    if ((r >> 16) % 2) {
      lc_cache_insert_held(sh->c, key, level_data(key, bytes), bytes, 0, NULL);
    } else {
      const void *d = lc_cache_acquire(sh->c, key, 0);
      sh->acquires++;
      if (d) {
        sh->bad += !data_is(d, key, bytes);
        lc_cache_release(sh->c, key);
      }
    }
  }
  return NULL;
}

static void check_threads(void)
{
  lc_Cache *c = lc_cache_new(8000);
  pthread_t tid[THREADS];
  Share sh[THREADS];
  for (int t = 0; t < THREADS; t++) {
    sh[t] = (Share){.c = c, .seed = 1234u + (uint32_t)t};
    CHECK(pthread_create(&tid[t], NULL, hammer, &sh[t]) == 0, "start thread %d", t);
  }
  int bad = 0;
  uint64_t acquires = 0;
  for (int t = 0; t < THREADS; t++) {
    pthread_join(tid[t], NULL);
    bad += sh[t].bad;
    acquires += sh[t].acquires;
  }
  CHECK(bad == 0, "%d held levels had other bytes", bad);
  lc_CacheStats st;
  lc_cache_stats(c, &st);
  CHECK(st.held_bytes == 0 && st.bytes <= 8000 && st.evictions > 0, "after the threads: bytes %llu evictions %llu",
        (unsigned long long)st.bytes, (unsigned long long)st.evictions);
  CHECK(st.hits + st.misses == acquires && st.hits > 0, "hits %llu + misses %llu = %llu acquires",
        (unsigned long long)st.hits, (unsigned long long)st.misses, (unsigned long long)acquires);
  lc_cache_free(c);
}

int main(void)
{
  CHECK_RNG_SEED(20240611ull);
  check_keymap();
  check_entry_cost();
  check_lru_order();
  check_held();
  check_duplicates_and_counters();
  check_insert_held();
  check_budget_random();
  check_threads();
  return check_summary();
}
