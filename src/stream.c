/* Streaming (stream.h): one lock guards the queue, the workers' keys in
   flight, the waiters and the failure records; the cache has its own lock,
   only ever taken inside this one (never the other way round), so the two
   cannot deadlock. Nobody polls: workers sleep on `work` until a request
   comes, waiters and drains on `done` until a read ends or the queue is
   replaced. Workers read and decode with the lock released, each with its own
   lc_BrickReader on the shared lc_Brick (pread, so no seek position is shared). */
#include "stream.h"

#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>

#include "clock.h"
#include "heap.h"
#include "keymap.h"
#include "pool.h"

#define DEFAULT_CACHE_BYTES ((uint64_t)(LC_DEFAULT_CACHE_MB * (1 << 20)))
#define DEFAULT_PIN_CAP (UINT64_C(16) << 20)
enum { MAX_IO_THREADS = 256 };

typedef struct Worker {
  lc_Stream *s;
  pthread_t thread;
  lc_BrickReader *rd;
  lc_BrickKey key;   /* being read, while busy */
  int busy;
  int keep;          /* insert the result: no request list since the pop has left key out */
} Worker;

/* A thread in lc_stream_wait, linked (from its own stack) while it waits: the
   worker that decodes its key inserts the level with a hold for it, so the
   level cannot be evicted before the waiter wakes, even when it is larger
   than the whole budget. */
typedef struct Waiter {
  lc_BrickKey key;
  const void *data;  /* set by that worker, held for the waiter */
  struct Waiter *next;
} Waiter;

struct lc_Stream {
  const lc_Brick *b;
  lc_Cache *cache;
  int pinned_level;
  /* The pinned levels, outside the cache: per level >= pinned_level, every
     block's decoded level one after the other by entry (one allocation, so a
     block's 1-byte coarsest level costs no cache entry, index slot and malloc
     header of its own). Read-only after open. */
  uint8_t *pinned[LC_MAX_LEVELS];
  uint64_t pinned_bytes;
  atomic_uint_least64_t pinned_hits; /* acquires and waits that found a pinned level (any thread's,
                                        and no lock for the render thread's acquires) */
  pthread_mutex_t lock;
  pthread_cond_t work;    /* a request was queued, or stop */
  pthread_cond_t done;    /* a read ended, or the queue was replaced */
  lc_Heap queue;
  lc_Heap spare;          /* where the next request list is built, empty between calls */
  Waiter *waiters;
  lc_KeyMap failed_at;    /* key -> its record in failures */
  lc_Err *failures;
  uint32_t nfailures, failures_capacity;
  Worker *workers;        /* nworkers of them, the first nthreads running */
  int nworkers, nthreads, stop;
  uint64_t bytes_read, decoded, dropped;
  double ms_wait;
};

lc_StreamConfig lc_stream_defaults(void)
{
  return (lc_StreamConfig){.cache_bytes = DEFAULT_CACHE_BYTES, .pin_bytes = 0, .io_threads = 0};
}

/* Decoded bytes of one level of every block. */
static uint64_t level_total(const lc_BrickHeader *h, int level)
{
  return (uint64_t)h->nblocks * lc_brick_level_bytes(h, level);
}

/* The finest level that pinning levels-1 down to it keeps within bound (0:
   the default bound); levels-1 whatever the bound. */
static int choose_pinned_level(const lc_BrickHeader *h, uint64_t bound)
{
  const int coarsest = (int)h->levels - 1;
  if (bound == 0) {
    uint64_t decoded = 0;
    for (int k = 0; k <= coarsest; k++) decoded += level_total(h, k);
    bound = decoded / 100 < DEFAULT_PIN_CAP ? decoded / 100 : DEFAULT_PIN_CAP;
  }
  int level = coarsest;
  uint64_t total = level_total(h, coarsest);
  while (level > 0 && total + level_total(h, level - 1) <= bound) total += level_total(h, --level);
  return level;
}

static int key_in_file(const lc_Stream *s, lc_BrickKey key)
{
  const lc_BrickHeader *h = lc_brick_header(s->b);
  return key.entry < h->nblocks && key.level < h->levels;
}

/* Decodes key into *out (malloc'ed; the caller takes it), NULL on failure with
   err naming the file, block and level. */
static int read_level(const lc_Brick *b, lc_BrickReader *rd, lc_BrickKey key, void **out, lc_Err *err)
{
  *out = malloc((size_t)lc_brick_level_bytes(lc_brick_header(b), (int)key.level));
  if (!*out)
    return lc_fail(err, LC_E_NOMEM, "%s: block %u level %u: out of memory", lc_brick_path(b), key.entry,
                   key.level);
  int rc = lc_brick_read_level(b, rd, key.entry, (int)key.level, *out, err);
  if (rc != LC_OK) {
    free(*out);
    *out = NULL;
  }
  return rc;
}

/* Where key's pinned level lies, or NULL when its level is not pinned. */
static uint8_t *pinned_data(const lc_Stream *s, lc_BrickKey key)
{
  if ((int)key.level < s->pinned_level) return NULL;
  return s->pinned[key.level] + (size_t)key.entry * lc_brick_level_bytes(lc_brick_header(s->b), (int)key.level);
}

/* Reads the pinned levels of every block, on this thread, a block's levels one
   after the other (they lie together in the file). */
static int pin_levels(lc_Stream *s, lc_Err *err)
{
  const lc_BrickHeader *h = lc_brick_header(s->b);
  for (int k = s->pinned_level; k < (int)h->levels; k++) {
    if (!(s->pinned[k] = malloc((size_t)level_total(h, k))))
      return lc_fail(err, LC_E_NOMEM, "%s: out of memory pinning level %d", lc_brick_path(s->b), k);
    s->pinned_bytes += level_total(h, k);
  }
  lc_BrickReader *rd = lc_brick_reader_new();
  int rc = rd ? LC_OK : lc_fail(err, LC_E_NOMEM, "%s: out of memory", lc_brick_path(s->b));
  for (uint32_t entry = 0; entry < h->nblocks && rc == LC_OK; entry++)
    for (uint32_t k = (uint32_t)s->pinned_level; k < h->levels && rc == LC_OK; k++) {
      const lc_BrickKey key = {entry, k};
      if ((rc = lc_brick_read_level(s->b, rd, entry, (int)k, pinned_data(s, key), err)) != LC_OK) break;
      s->bytes_read += lc_brick_block(s->b, entry)->csize[k];
      s->decoded++;
    }
  lc_brick_reader_free(rd);
  return rc;
}

/* The worker reading key, or NULL. */
static Worker *reading(lc_Stream *s, lc_BrickKey key)
{
  for (int i = 0; i < s->nworkers; i++)
    if (s->workers[i].busy && lc_brick_key_equal(s->workers[i].key, key)) return &s->workers[i];
  return NULL;
}

/* Keeps err as key's failure, for every later wait. Out of memory it is not
   kept, and a waiter's next look queues the key again. */
static void record_failure(lc_Stream *s, lc_BrickKey key, const lc_Err *err)
{
  if (s->nfailures == s->failures_capacity) {
    uint32_t capacity = s->failures_capacity ? 2 * s->failures_capacity : 16;
    lc_Err *grown = realloc(s->failures, (size_t)capacity * sizeof *grown);
    if (!grown) return;
    s->failures = grown;
    s->failures_capacity = capacity;
  }
  if (lc_keymap_put(&s->failed_at, key, s->nfailures) != LC_OK) return;
  s->failures[s->nfailures++] = *err;
}

/* 1 when waiter x still waits for key (one handed its data may not have woken yet). */
static int waits_for(const Waiter *x, lc_BrickKey key) { return !x->data && lc_brick_key_equal(x->key, key); }

static uint32_t waiters_for(const lc_Stream *s, lc_BrickKey key)
{
  uint32_t n = 0;
  for (const Waiter *x = s->waiters; x; x = x->next) n += (uint32_t)waits_for(x, key);
  return n;
}

/* Inserts a decoded level with one hold for each of the `waiting` threads
   waiting for it, and hands each its hold. */
static int hand_over(lc_Stream *s, lc_BrickKey key, void *data, uint32_t waiting, lc_Err *err)
{
  const void *held;
  size_t bytes = (size_t)lc_brick_level_bytes(lc_brick_header(s->b), (int)key.level);
  int rc = lc_cache_insert_held(s->cache, key, data, bytes, waiting, &held);
  if (rc != LC_OK)
    return lc_fail(err, rc, "%s: block %u level %u: out of memory in the cache", lc_brick_path(s->b), key.entry,
                   key.level);
  s->decoded++;
  for (Waiter *x = s->waiters; x; x = x->next)
    if (waits_for(x, key)) x->data = held;
  return LC_OK;
}

/* What a worker does with its read, under the lock: into the cache when a
   request list or a waiter still wants it, else thrown away. */
static void finish_read(lc_Stream *s, Worker *w, void *data, int rc, lc_Err *err)
{
  if (rc == LC_OK) {
    s->bytes_read += lc_brick_block(s->b, w->key.entry)->csize[w->key.level];
    const uint32_t waiting = waiters_for(s, w->key);
    if (w->keep || waiting > 0) {
      rc = hand_over(s, w->key, data, waiting, err);
    } else {
      free(data);
      s->dropped++;
    }
  }
  if (rc != LC_OK) record_failure(s, w->key, err);
  w->busy = 0;
  pthread_cond_broadcast(&s->done);
}

static void *worker_main(void *arg)
{
  Worker *w = arg;
  lc_Stream *s = w->s;
  pthread_mutex_lock(&s->lock);
  for (;;) {
    while (!s->stop && s->queue.count == 0) pthread_cond_wait(&s->work, &s->lock);
    if (s->stop) break;
    lc_StreamRequest r;
    lc_heap_pop(&s->queue, &r);
    w->key = r.key;
    w->busy = w->keep = 1;
    pthread_mutex_unlock(&s->lock);
    void *data;
    lc_Err err = {0};
    int rc = read_level(s->b, w->rd, r.key, &data, &err);
    pthread_mutex_lock(&s->lock);
    finish_read(s, w, data, rc, &err);
  }
  pthread_mutex_unlock(&s->lock);
  return NULL;
}

/* Makes n workers, each with its reader, and starts as many as the system
   lets (at least one). */
static int start_workers(lc_Stream *s, int n, lc_Err *err)
{
  const char *path = lc_brick_path(s->b);
  if (n > MAX_IO_THREADS) return lc_fail(err, LC_E_USAGE, "io_threads %d: at most %d", n, MAX_IO_THREADS);
  if (!(s->workers = calloc((size_t)n, sizeof *s->workers)))
    return lc_fail(err, LC_E_NOMEM, "%s: out of memory", path);
  s->nworkers = n;
  for (int i = 0; i < n; i++) {
    s->workers[i].s = s;
    if (!(s->workers[i].rd = lc_brick_reader_new())) return lc_fail(err, LC_E_NOMEM, "%s: out of memory", path);
  }
  while (s->nthreads < n && pthread_create(&s->workers[s->nthreads].thread, NULL, worker_main,
                                           &s->workers[s->nthreads]) == 0)
    s->nthreads++;
  if (s->nthreads == 0) return lc_fail(err, LC_E_NOMEM, "%s: cannot start I/O threads", path);
  return LC_OK;
}

lc_Stream *lc_stream_new(const lc_Brick *b, const lc_StreamConfig *cfg, lc_Err *err)
{
  const lc_StreamConfig defaults = lc_stream_defaults();
  if (!cfg) cfg = &defaults;
  lc_Stream *s = calloc(1, sizeof *s);
  if (!s) {
    lc_fail(err, LC_E_NOMEM, "%s: out of memory", lc_brick_path(b));
    return NULL;
  }
  s->b = b;
  pthread_mutex_init(&s->lock, NULL);
  pthread_cond_init(&s->work, NULL);
  pthread_cond_init(&s->done, NULL);
  if (!(s->cache = lc_cache_new(cfg->cache_bytes))) {
    lc_fail(err, LC_E_NOMEM, "%s: out of memory", lc_brick_path(b));
    goto fail;
  }
  s->pinned_level = choose_pinned_level(lc_brick_header(b), cfg->pin_bytes);
  if (pin_levels(s, err) != LC_OK) goto fail;
  const int cpus = lc_cpu_count() < MAX_IO_THREADS ? lc_cpu_count() : MAX_IO_THREADS;
  if (start_workers(s, cfg->io_threads > 0 ? cfg->io_threads : cpus, err) != LC_OK) goto fail;
  return s;
fail:
  lc_stream_free(s);
  return NULL;
}

void lc_stream_free(lc_Stream *s)
{
  if (!s) return;
  pthread_mutex_lock(&s->lock);
  s->stop = 1;
  pthread_cond_broadcast(&s->work);
  pthread_mutex_unlock(&s->lock);
  for (int i = 0; i < s->nthreads; i++) pthread_join(s->workers[i].thread, NULL);
  for (int i = 0; i < s->nworkers; i++) lc_brick_reader_free(s->workers[i].rd);
  free(s->workers);
  lc_heap_free(&s->queue);
  lc_heap_free(&s->spare);
  lc_keymap_free(&s->failed_at);
  free(s->failures);
  lc_cache_free(s->cache);
  for (int k = 0; k < LC_MAX_LEVELS; k++) free(s->pinned[k]);
  pthread_cond_destroy(&s->work);
  pthread_cond_destroy(&s->done);
  pthread_mutex_destroy(&s->lock);
  free(s);
}

int lc_stream_pinned_level(const lc_Stream *s) { return s->pinned_level; }

const void *lc_stream_acquire(lc_Stream *s, lc_BrickKey key, int quiet)
{
  if (!key_in_file(s, key)) return NULL;
  const void *pinned = pinned_data(s, key);
  if (!pinned) return lc_cache_acquire(s->cache, key, quiet);
  if (!quiet) atomic_fetch_add_explicit(&s->pinned_hits, 1, memory_order_relaxed);
  return pinned;
}

void lc_stream_release(lc_Stream *s, lc_BrickKey key)
{
  if (!pinned_data(s, key)) lc_cache_release(s->cache, key);
}

int lc_stream_cached(lc_Stream *s, lc_BrickKey key)
{
  return key_in_file(s, key) && (pinned_data(s, key) || lc_cache_contains(s->cache, key));
}

/* Adds r to the list being built in h unless it is refused; a key in flight
   is kept when its read ends instead. */
static void offer(lc_Stream *s, lc_Heap *h, lc_StreamRequest r)
{
  if (!key_in_file(s, r.key) || pinned_data(s, r.key) || lc_keymap_get(&s->failed_at, r.key, NULL)) return;
  Worker *w = reading(s, r.key);
  if (w) {
    w->keep = 1;
    return;
  }
  /* Out of memory the request is lost; a wait for it queues it again. */
  if (!lc_cache_contains(s->cache, r.key)) lc_heap_push(h, r);
}

void lc_stream_request(lc_Stream *s, const lc_StreamRequest *reqs, uint32_t n)
{
  pthread_mutex_lock(&s->lock);
  for (int i = 0; i < s->nworkers; i++) s->workers[i].keep = 0;
  for (uint32_t i = 0; i < n; i++) offer(s, &s->spare, reqs[i]);
  for (uint32_t i = 0; i < s->queue.count; i++) s->dropped += !lc_heap_contains(&s->spare, s->queue.items[i].key);
  lc_Heap old = s->queue;
  s->queue = s->spare;
  s->spare = old;
  lc_heap_clear(&s->spare);
  if (s->queue.count > 0) pthread_cond_broadcast(&s->work);
  /* Waiters whose key was dropped from the queue look again and queue it anew. */
  if (s->waiters) pthread_cond_broadcast(&s->done);
  pthread_mutex_unlock(&s->lock);
}

/* Sleeps until a worker has handed me->data over, queueing its key at the top
   each time it wakes unless a worker is reading it (a new request list may
   have dropped it); a recorded failure of the key ends the wait. */
static int wait_for_worker(lc_Stream *s, Waiter *me, lc_Err *err)
{
  const lc_StreamRequest urgent = {.key = me->key, .priority = INFINITY};
  while (!me->data) {
    uint32_t f;
    if (lc_keymap_get(&s->failed_at, me->key, &f)) {
      if (err) *err = s->failures[f];
      return s->failures[f].code;
    }
    if (!reading(s, me->key)) {
      if (lc_heap_push(&s->queue, urgent) != LC_OK)
        return lc_fail(err, LC_E_NOMEM, "%s: block %u level %u: out of memory queueing it",
                       lc_brick_path(s->b), me->key.entry, me->key.level);
      pthread_cond_signal(&s->work);
    }
    pthread_cond_wait(&s->done, &s->lock);
  }
  return LC_OK;
}

int lc_stream_wait(lc_Stream *s, lc_BrickKey key, const void **data, lc_Err *err)
{
  const double start = lc_now();
  *data = NULL;
  if (!key_in_file(s, key))
    return lc_fail(err, LC_E_RANGE, "%s: no block %u level %u", lc_brick_path(s->b), key.entry, key.level);
  Waiter me = {.key = key};
  int rc = LC_OK;
  pthread_mutex_lock(&s->lock);
  me.data = pinned_data(s, key);
  if (me.data) atomic_fetch_add_explicit(&s->pinned_hits, 1, memory_order_relaxed);
  else me.data = lc_cache_acquire(s->cache, key, 0);
  if (!me.data) {
    me.next = s->waiters;
    s->waiters = &me;
    rc = wait_for_worker(s, &me, err);
    Waiter **at = &s->waiters;
    while (*at != &me) at = &(*at)->next;
    *at = me.next;
  }
  *data = me.data;
  s->ms_wait += 1e3 * (lc_now() - start);
  pthread_mutex_unlock(&s->lock);
  return rc;
}

static uint32_t busy_workers(const lc_Stream *s)
{
  uint32_t n = 0;
  for (int i = 0; i < s->nworkers; i++) n += (uint32_t)s->workers[i].busy;
  return n;
}

void lc_stream_drain(lc_Stream *s)
{
  pthread_mutex_lock(&s->lock);
  while (s->queue.count > 0 || busy_workers(s) > 0) pthread_cond_wait(&s->done, &s->lock);
  pthread_mutex_unlock(&s->lock);
}

void lc_stream_stats(lc_Stream *s, lc_StreamStats *out)
{
  pthread_mutex_lock(&s->lock);
  *out = (lc_StreamStats){.bytes_read = s->bytes_read, .decoded = s->decoded, .dropped = s->dropped,
                          .queued = s->queue.count, .in_flight = busy_workers(s), .ms_wait = s->ms_wait,
                          .failed = s->nfailures};
  lc_cache_stats(s->cache, &out->cache);
  out->cache.hits += atomic_load_explicit(&s->pinned_hits, memory_order_relaxed);
  out->pinned_bytes = s->pinned_bytes;
  pthread_mutex_unlock(&s->lock);
}
