/* Streaming a real prepped volume (the CT head in tests/data) through the I/O
   workers: the request queue's order on its own; the pinned levels for several
   bounds; every level of every block through lc_stream_wait equal to
   lc_brick_read_level's, with a cache smaller than the volume, 2 and 4 workers
   and waiters on two threads while request lists keep replacing the queue;
   the exact accounting of dropped requests; and a file corrupted in one frame,
   whose waiters get an error naming that block while the others stream. */
#include <pthread.h>
#include <stdint.h>
#include <string.h>

#include "check.h"
#include "heap.h"
#include "lodcast.h"
#include "stream.h"

static char tmpdir[1024];
static char head_path[1100];

/* Every level of every block of the head as lc_brick_read_level decodes it. */
static void **reference;
static uint32_t nblocks, nlevels;

static lc_BrickKey key_at(uint32_t i) { return (lc_BrickKey){i / nlevels, i % nlevels}; }

static const void *reference_of(lc_BrickKey k) { return reference[k.entry * nlevels + k.level]; }

static size_t level_bytes(const lc_Brick *b, lc_BrickKey k)
{
  return (size_t)lc_brick_level_bytes(lc_brick_header(b), (int)k.level);
}

static lc_Brick *prep_head(void)
{
  char in[1200];
  snprintf(in, sizeof in, "%s/ct-head-64x64x93-i16/quarter.nhdr", check_data_dir());
  snprintf(head_path, sizeof head_path, "%s/head.lcv", tmpdir);
  lc_Err err = {0};
  lc_Source *src = lc_source_open(in, NULL, &err);
  CHECK(src != NULL, "open %s: %s", in, err.msg);
  if (!src) return NULL;
  lc_PrepOptions opt = lc_prep_defaults();
  opt.threads = 2;
  opt.progress = 0;
  int rc = lc_prep(src, head_path, &opt, NULL, &err);
  lc_source_close(src);
  CHECK(rc == LC_OK, "prep: %s", err.msg);
  lc_Brick *b = rc == LC_OK ? lc_brick_open(head_path, &err) : NULL;
  CHECK(b != NULL, "open %s: %s", head_path, err.msg);
  return b;
}

static void read_reference(const lc_Brick *b)
{
  nblocks = lc_brick_header(b)->nblocks;
  nlevels = lc_brick_header(b)->levels;
  reference = calloc((size_t)nblocks * nlevels, sizeof *reference);
  int bad = 0;
  for (uint32_t i = 0; i < nblocks * nlevels; i++) {
    reference[i] = malloc(level_bytes(b, key_at(i)));
    bad += lc_brick_read_level(b, NULL, key_at(i).entry, (int)key_at(i).level, reference[i], NULL) != LC_OK;
  }
  CHECK(bad == 0, "%d reference reads failed", bad);
}

/* 0..n-1 shuffled. */
static uint32_t *permutation(uint32_t n)
{
  uint32_t *p = malloc(n * sizeof *p);
  for (uint32_t i = 0; i < n; i++) p[i] = i;
  for (uint32_t i = n; i > 1; i--) {
    uint32_t j = rng() % i, t = p[i - 1];
    p[i - 1] = p[j];
    p[j] = t;
  }
  return p;
}

/* ---- the queue on its own ---- */

static void check_heap_order(void)
{
  lc_Heap h = {0};
  enum { N = 2000 };
  for (uint32_t i = 0; i < N; i++)
    lc_heap_push(&h, (lc_StreamRequest){.key = {rng() % 500, i % 5}, .priority = (double)(rng() % 50)});
  uint32_t queued = h.count;
  /* raise one in place, lower another (kept), and one NaN (last) */
  lc_heap_push(&h, (lc_StreamRequest){.key = {7, 7}, .priority = 10});
  lc_heap_push(&h, (lc_StreamRequest){.key = {7, 7}, .priority = 1000});
  lc_heap_push(&h, (lc_StreamRequest){.key = {7, 7}, .priority = 3});
  lc_heap_push(&h, (lc_StreamRequest){.key = {8, 7}, .priority = NAN});
  CHECK(h.count == queued + 2 && lc_heap_contains(&h, (lc_BrickKey){7, 7}), "a key is queued once");
  lc_StreamRequest prev, r;
  int bad = 0;
  uint32_t popped = 0;
  CHECK(lc_heap_pop(&h, &prev) && prev.key.entry == 7 && prev.priority == 1000, "the raised key first");
  for (popped = 1; lc_heap_pop(&h, &r); popped++, prev = r)
    bad += r.priority > prev.priority ||
           (r.priority == prev.priority &&
            (r.key.entry < prev.key.entry || (r.key.entry == prev.key.entry && r.key.level <= prev.key.level)));
  CHECK(bad == 0, "%d pops out of order (priority, then lower entry, then lower level)", bad);
  CHECK(popped == queued + 2 && prev.key.entry == 8 && prev.priority < -1e308, "NaN last, %u popped", popped);
  CHECK(!lc_heap_contains(&h, (lc_BrickKey){7, 7}), "popped keys leave the index");
  lc_heap_push(&h, (lc_StreamRequest){.key = {1, 1}, .priority = 1});
  lc_heap_clear(&h);
  CHECK(h.count == 0 && !lc_heap_contains(&h, (lc_BrickKey){1, 1}) && !lc_heap_pop(&h, &r), "clear");
  lc_heap_free(&h);
}

/* ---- pinning ---- */

static uint64_t level_total(const lc_Brick *b, int k)
{
  return (uint64_t)nblocks * lc_brick_level_bytes(lc_brick_header(b), k);
}

static void check_pinned(const lc_Brick *b, uint64_t pin_bytes, int want)
{
  lc_StreamConfig cfg = lc_stream_defaults();
  cfg.pin_bytes = pin_bytes;
  cfg.io_threads = 1;
  lc_Err err = {0};
  lc_Stream *s = lc_stream_new(b, &cfg, &err);
  CHECK(s != NULL, "stream: %s", err.msg);
  if (!s) return;
  CHECK(lc_stream_pinned_level(s) == want, "pin_bytes %llu: pinned level %d, want %d",
        (unsigned long long)pin_bytes, lc_stream_pinned_level(s), want);
  uint64_t bytes = 0, csize = 0;
  for (int k = want; k < (int)nlevels; k++) bytes += level_total(b, k);
  for (uint32_t e = 0; e < nblocks; e++)
    for (int k = want; k < (int)nlevels; k++) csize += lc_brick_block(b, e)->csize[k];
  int missing = 0;
  for (uint32_t e = 0; e < nblocks; e++)
    for (uint32_t k = 0; k < nlevels; k++)
      missing += lc_stream_cached(s, (lc_BrickKey){e, k}) != ((int)k >= want);
  lc_StreamStats st;
  lc_stream_stats(s, &st);
  CHECK(missing == 0, "%d levels pinned or not against level %d", missing, want);
  CHECK(st.pinned_bytes == bytes && st.cache.bytes == 0 && st.cache.entries == 0,
        "pinned %llu bytes, want %llu, beside %u cache entries", (unsigned long long)st.pinned_bytes,
        (unsigned long long)bytes, st.cache.entries);
  CHECK(st.decoded == nblocks * (nlevels - (uint32_t)want) && st.bytes_read == csize,
        "decoded %llu, read %llu of %llu", (unsigned long long)st.decoded, (unsigned long long)st.bytes_read,
        (unsigned long long)csize);
  lc_stream_free(s);
}

static void check_config(const lc_Brick *b, int default_level)
{
  lc_Err err = {0};
  lc_Stream *s = lc_stream_new(b, NULL, &err);
  CHECK(s != NULL && lc_stream_pinned_level(s) == default_level, "no config: the defaults: %s", err.msg);
  lc_stream_free(s);
  lc_StreamConfig cfg = lc_stream_defaults();
  cfg.io_threads = 257;
  s = lc_stream_new(b, &cfg, &err);
  CHECK(s == NULL && err.code == LC_E_USAGE && strstr(err.msg, "io_threads 257"), "257 workers: %s", err.msg);
  lc_stream_free(s);
}

static void check_pinning(const lc_Brick *b)
{
  const int coarsest = (int)nlevels - 1;
  uint64_t decoded = 0;
  for (int k = 0; k <= coarsest; k++) decoded += level_total(b, k);
  uint64_t bound = decoded / 100 < (16u << 20) ? decoded / 100 : (16u << 20), two = 0;
  int by_default = coarsest;
  uint64_t total = level_total(b, coarsest);
  while (by_default > 0 && total + level_total(b, by_default - 1) <= bound) total += level_total(b, --by_default);
  for (int k = coarsest - 1; k <= coarsest; k++) two += level_total(b, k);
  CHECK(by_default < coarsest, "the head pins more than its coarsest level by default");
  check_pinned(b, 0, by_default);
  check_pinned(b, 1, coarsest);
  check_pinned(b, two - 1, coarsest);
  check_pinned(b, two, coarsest - 1);
  check_pinned(b, decoded, 0);
  check_pinned(b, UINT64_MAX / 2, 0);
  check_config(b, by_default);
}

/* ---- every level through the stream ---- */

/* A request list of every key not pinned, at random priorities, or of a
   random third of them. */
static uint32_t random_requests(const lc_Stream *s, lc_StreamRequest *reqs, int some)
{
  uint32_t n = 0;
  for (uint32_t i = 0; i < nblocks * nlevels; i++)
    if ((int)key_at(i).level < lc_stream_pinned_level(s) && (!some || rng() % 3 == 0))
      reqs[n++] = (lc_StreamRequest){.key = key_at(i), .priority = (double)(rng() % 100)};
  return n;
}

/* Waits for every key in a shuffled order, comparing each with the
   reference; every 40 waits a new request list (when reqs is non-NULL). */
static int wait_all(lc_Stream *s, const lc_Brick *b, uint32_t *order, lc_StreamRequest *reqs)
{
  int bad = 0;
  for (uint32_t j = 0; j < nblocks * nlevels; j++) {
    lc_BrickKey k = key_at(order[j]);
    if (reqs && j % 40 == 0) lc_stream_request(s, reqs, random_requests(s, reqs, 1));
    const void *data;
    lc_Err err = {0};
    int rc = lc_stream_wait(s, k, &data, &err);
    bad += rc != LC_OK || memcmp(data, reference_of(k), level_bytes(b, k)) != 0;
    if (rc == LC_OK) lc_stream_release(s, k);
  }
  return bad;
}

static void check_budget_kept(lc_Stream *s, const char *what)
{
  lc_StreamStats st;
  lc_stream_stats(s, &st);
  CHECK(st.cache.held_bytes == 0 && st.cache.bytes <= st.cache.budget && st.failed == 0,
        "%s: %llu cache bytes, budget %llu, %u failed", what, (unsigned long long)st.cache.bytes,
        (unsigned long long)st.cache.budget, st.failed);
}

static void check_every_level(const lc_Brick *b, int threads)
{
  lc_StreamConfig cfg = lc_stream_defaults();
  cfg.cache_bytes = 64 << 10; /* the head decodes to about 900 KB */
  cfg.io_threads = threads;
  lc_Err err = {0};
  lc_Stream *s = lc_stream_new(b, &cfg, &err);
  CHECK(s != NULL, "stream: %s", err.msg);
  if (!s) return;
  lc_StreamRequest *reqs = malloc((size_t)nblocks * nlevels * sizeof *reqs);
  uint32_t *order = permutation(nblocks * nlevels);
  lc_stream_request(s, reqs, random_requests(s, reqs, 0));
  int bad = wait_all(s, b, order, NULL);
  CHECK(bad == 0, "%d threads: %d levels differ from lc_brick_read_level's", threads, bad);
  lc_StreamStats st;
  lc_stream_stats(s, &st);
  CHECK(st.cache.hits + st.cache.misses == nblocks * nlevels && st.cache.evictions > 0 && st.ms_wait > 0,
        "%d threads: %llu hits + %llu misses, %llu evictions, %.3f ms waited", threads,
        (unsigned long long)st.cache.hits, (unsigned long long)st.cache.misses,
        (unsigned long long)st.cache.evictions, st.ms_wait);
  free(order);
  order = permutation(nblocks * nlevels);
  bad = wait_all(s, b, order, reqs);
  CHECK(bad == 0, "%d threads, with new request lists: %d levels differ", threads, bad);
  lc_stream_drain(s);
  check_budget_kept(s, "after the waits");
  free(order);
  free(reqs);
  lc_stream_free(s);
}

/* Two threads wait for everything while this one replaces the request list. */
typedef struct WaitJob {
  lc_Stream *s;
  const lc_Brick *b;
  uint32_t *order;
  int bad;
} WaitJob;

static void *wait_job(void *arg)
{
  WaitJob *job = arg;
  job->bad = wait_all(job->s, job->b, job->order, NULL);
  return NULL;
}

static void check_concurrent_waiters(const lc_Brick *b)
{
  lc_StreamConfig cfg = lc_stream_defaults();
  cfg.cache_bytes = 48 << 10;
  cfg.io_threads = 2;
  lc_Err err = {0};
  lc_Stream *s = lc_stream_new(b, &cfg, &err);
  CHECK(s != NULL, "stream: %s", err.msg);
  if (!s) return;
  WaitJob jobs[2];
  pthread_t tid[2];
  for (int t = 0; t < 2; t++) {
    jobs[t] = (WaitJob){.s = s, .b = b, .order = permutation(nblocks * nlevels)};
    CHECK(pthread_create(&tid[t], NULL, wait_job, &jobs[t]) == 0, "start waiter %d", t);
  }
  lc_StreamRequest *reqs = malloc((size_t)nblocks * nlevels * sizeof *reqs);
  for (int round = 0; round < 200; round++) lc_stream_request(s, reqs, random_requests(s, reqs, 1));
  for (int t = 0; t < 2; t++) {
    pthread_join(tid[t], NULL);
    CHECK(jobs[t].bad == 0, "waiter %d: %d levels differ", t, jobs[t].bad);
    free(jobs[t].order);
  }
  lc_stream_drain(s);
  check_budget_kept(s, "two waiters");
  free(reqs);
  lc_stream_free(s);
}

/* ---- dropped requests ---- */

static void check_dropped(const lc_Brick *b)
{
  lc_StreamConfig cfg = lc_stream_defaults();
  cfg.io_threads = 1; /* the cache holds everything: nothing is evicted */
  lc_Err err = {0};
  lc_Stream *s = lc_stream_new(b, &cfg, &err);
  CHECK(s != NULL, "stream: %s", err.msg);
  if (!s) return;
  enum { NA = 60, NB = 15, SHARED = 10 };
  lc_StreamRequest a[NA], bl[NB];
  /* A: level 0 of blocks 0..59, the ones B keeps first (so the worker is
     least likely to have read the others when B comes) */
  for (uint32_t i = 0; i < NA; i++) a[i] = (lc_StreamRequest){.key = {i, 0}, .priority = i < SHARED ? 100 : 1};
  for (uint32_t i = 0; i < NB; i++) bl[i] = (lc_StreamRequest){.key = {i < SHARED ? i : 60 + i, 0}, .priority = 5};
  lc_StreamStats before, st;
  lc_stream_stats(s, &before);
  lc_stream_request(s, a, NA);
  lc_stream_request(s, bl, NB);
  lc_stream_drain(s);
  lc_stream_stats(s, &st);
  uint32_t stale_cached = 0, b_cached = 0;
  for (uint32_t i = SHARED; i < NA; i++) stale_cached += lc_stream_cached(s, a[i].key);
  for (uint32_t i = 0; i < NB; i++) b_cached += lc_stream_cached(s, bl[i].key);
  const uint64_t decoded = st.decoded - before.decoded;
  CHECK(b_cached == NB, "every key of the new list decoded: %u of %d", b_cached, NB);
  CHECK(st.dropped == (NA - SHARED) - stale_cached, "dropped %llu: the %u stale keys not decoded",
        (unsigned long long)st.dropped, (NA - SHARED) - stale_cached);
  CHECK(decoded + st.dropped == NA + NB - SHARED, "decoded %llu + dropped %llu: each of %d keys once",
        (unsigned long long)decoded, (unsigned long long)st.dropped, NA + NB - SHARED);
  CHECK(st.queued == 0 && st.in_flight == 0, "drained");
  /* cached, pinned, duplicated and out-of-range keys */
  lc_stream_request(s, bl, NB);
  lc_stream_stats(s, &st);
  CHECK(st.queued == 0 && st.dropped == (NA - SHARED) - stale_cached, "cached keys are not queued");
  lc_StreamRequest odd[4] = {{.key = {0, nlevels - 1}, .priority = 1},
                             {.key = {90, 0}, .priority = 1},
                             {.key = {90, 0}, .priority = 2},
                             {.key = {nblocks, 0}, .priority = 3}};
  lc_stream_stats(s, &before);
  lc_stream_request(s, odd, 4);
  lc_stream_drain(s);
  lc_stream_stats(s, &st);
  CHECK(st.decoded == before.decoded + 1 && st.dropped == before.dropped && st.failed == 0,
        "pinned and out-of-range keys refused, a key named twice read once: %llu decoded",
        (unsigned long long)(st.decoded - before.decoded));
  const void *data;
  CHECK(lc_stream_wait(s, (lc_BrickKey){nblocks, 0}, &data, &err) == LC_E_RANGE && data == NULL,
        "waiting for a block outside the file: %s", err.msg);
  lc_stream_free(s);
}

/* ---- corruption ---- */

/* Copies the head to name with 3 bytes inverted in the middle of the frame
   of block entry at level, and opens it. */
static lc_Brick *corrupt_copy(const lc_Brick *b, const char *name, uint32_t entry, int level, char *path)
{
  snprintf(path, 1100, "%s/%s", tmpdir, name);
  FILE *in = fopen(head_path, "rb"), *out = fopen(path, "wb");
  if (!in || !out) abort();
  int c;
  while ((c = fgetc(in)) != EOF) fputc(c, out);
  fclose(in);
  const lc_BlockMeta *m = lc_brick_block(b, entry);
  long at = (long)(lc_brick_header(b)->data_offset + m->offset[level] + m->csize[level] / 2);
  fclose(out);
  uint8_t bytes[3];
  FILE *f = fopen(path, "r+b");
  if (!f || fseek(f, at, SEEK_SET) != 0 || fread(bytes, 1, 3, f) != 3) abort();
  for (int i = 0; i < 3; i++) bytes[i] = (uint8_t)~bytes[i];
  if (fseek(f, at, SEEK_SET) != 0 || fwrite(bytes, 1, 3, f) != 3) abort();
  fclose(f);
  lc_Err err = {0};
  lc_Brick *bad = lc_brick_open(path, &err);
  CHECK(bad != NULL, "the corrupt copy opens (frames are checked when read): %s", err.msg);
  return bad;
}

static void check_corrupt(const lc_Brick *b)
{
  uint32_t victim = 0;
  for (uint32_t e = 0; e < nblocks; e++)
    if (lc_brick_block(b, e)->csize[0] > lc_brick_block(b, victim)->csize[0]) victim = e;
  char path[1100], named[64];
  lc_Brick *bad = corrupt_copy(b, "corrupt.lcv", victim, 0, path);
  if (!bad) return;
  lc_StreamConfig cfg = lc_stream_defaults();
  cfg.cache_bytes = 128 << 10;
  cfg.io_threads = 2;
  lc_Err err = {0};
  lc_Stream *s = lc_stream_new(bad, &cfg, &err);
  CHECK(s != NULL, "stream over the corrupt copy: %s", err.msg);
  if (s) {
    lc_StreamRequest *reqs = malloc((size_t)nblocks * nlevels * sizeof *reqs);
    lc_stream_request(s, reqs, random_requests(s, reqs, 0));
    const void *data = &data;
    int rc = lc_stream_wait(s, (lc_BrickKey){victim, 0}, &data, &err);
    snprintf(named, sizeof named, "block %u level 0", victim);
    CHECK(rc == LC_E_CORRUPT && err.code == rc && data == NULL, "corrupt frame: %d %s", rc, err.msg);
    CHECK(strstr(err.msg, named) && strstr(err.msg, path), "the message names file and block: %s", err.msg);
    lc_Err again = {0};
    CHECK(lc_stream_wait(s, (lc_BrickKey){victim, 0}, &data, &again) == LC_E_CORRUPT &&
              strcmp(again.msg, err.msg) == 0,
          "a second wait gets the same error: %s", again.msg);
    int wrong = 0;
    for (uint32_t i = 0; i < nblocks * nlevels; i++) {
      lc_BrickKey k = key_at(i);
      if (k.entry == victim && k.level == 0) continue;
      rc = lc_stream_wait(s, k, &data, &err);
      wrong += rc != LC_OK || memcmp(data, reference_of(k), level_bytes(b, k)) != 0;
      if (rc == LC_OK) lc_stream_release(s, k);
    }
    CHECK(wrong == 0, "%d other levels did not stream", wrong);
    lc_stream_request(s, reqs, random_requests(s, reqs, 0));
    lc_StreamStats st;
    lc_stream_stats(s, &st);
    CHECK(st.failed == 1, "one failure kept, %u", st.failed);
    free(reqs);
    lc_stream_free(s);
  }
  lc_brick_close(bad);
  /* a bad pinned frame fails the open, naming its block */
  bad = corrupt_copy(b, "corrupt-pinned.lcv", victim, (int)nlevels - 1, path);
  if (!bad) return;
  s = lc_stream_new(bad, &cfg, &err);
  snprintf(named, sizeof named, "block %u level %u", victim, nlevels - 1);
  CHECK(s == NULL && err.code == LC_E_CORRUPT && strstr(err.msg, named), "pinned corrupt frame: %s", err.msg);
  lc_stream_free(s);
  lc_brick_close(bad);
}

int main(void)
{
  CHECK_RNG_SEED(777ull);
  const char *base = getenv("LODCAST_TMP");
  snprintf(tmpdir, sizeof tmpdir, "%s/stream-XXXXXX", base && *base ? base : "/tmp");
  if (!mkdtemp(tmpdir)) return 1;
  check_heap_order();
  lc_Brick *b = prep_head();
  if (b) {
    read_reference(b);
    check_pinning(b);
    check_every_level(b, 2);
    check_every_level(b, 4);
    check_concurrent_waiters(b);
    check_dropped(b);
    check_corrupt(b);
    for (uint32_t i = 0; i < nblocks * nlevels; i++) free(reference[i]);
    free(reference);
    lc_brick_close(b);
  }
  char cmd[1200];
  snprintf(cmd, sizeof cmd, "rm -rf '%s'", tmpdir);
  if (system(cmd) != 0) return 1;
  return check_summary();
}
