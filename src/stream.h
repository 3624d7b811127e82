/* Streaming a brick file into the block cache: I/O and decode workers (pthreads)
   take requests from a max-heap by priority, pread a block's frame and decode it
   into the cache (cache.h), off the render thread. A new request list replaces
   the queue: queued requests it no longer names are dropped, and a request in
   flight that it no longer names is not inserted when it finishes. Requests for
   levels already cached, or whose read failed, are refused. At open the coarse
   levels of every block (the coarsest levels whose total is within a small
   bound) are read and pinned, in one array per level beside the cache, so
   every block always has a level to show. */
#ifndef LC_STREAM_H
#define LC_STREAM_H

#include <stdint.h>

#include "cache.h"
#include "lodcast.h"

typedef struct lc_Stream lc_Stream;

typedef struct lc_StreamConfig {
  uint64_t cache_bytes;     /* budget of the cache (the unpinned levels and their bookkeeping) */
  uint64_t pin_bytes;       /* bound on the pinned coarse levels (0: min(1 % of the file's
                               decoded size, 16 MiB)); the coarsest level is always pinned */
  int io_threads;           /* workers, at most 256 (more is LC_E_USAGE); <= 0: one per CPU */
} lc_StreamConfig;

/* cache_bytes LC_DEFAULT_CACHE_MB, pin_bytes 0 (the default bound), io_threads 0 (one per CPU). */
lc_StreamConfig lc_stream_defaults(void);

typedef struct lc_StreamRequest {
  lc_BrickKey key;
  double priority;          /* larger first */
} lc_StreamRequest;

typedef struct lc_StreamStats {
  lc_CacheStats cache;      /* the cache's, with the pinned levels acquired or waited for in hits */
  uint64_t pinned_bytes;    /* decoded bytes of the pinned levels, beside the cache */
  uint64_t bytes_read;      /* compressed bytes of the frames read and decoded since the stream
                               opened (the pinned levels and dropped reads included) */
  uint64_t decoded;         /* levels decoded into the cache, the pinned ones included */
  uint64_t dropped;         /* queued requests a newer request list no longer named, and reads
                               in flight whose result was thrown away for that reason */
  uint32_t queued, in_flight;
  double ms_wait;           /* time spent in lc_stream_wait (the render thread's, or all waiters') */
  uint32_t failed;          /* levels whose read failed (their errors are kept, see lc_stream_wait) */
} lc_StreamStats;

/* Opens a stream over b (which must outlive it) under cfg (NULL: the
   defaults): pins the coarse levels (read on the calling thread) and starts
   the workers. The pinned levels are the coarsest ones, levels-1 downward,
   while all blocks' levels together stay within pin_bytes; levels-1 always.
   NULL with err set on failure (a bad frame among the pinned levels names its
   block and level); nothing is left running then. */
lc_Stream *lc_stream_new(const lc_Brick *b, const lc_StreamConfig *cfg, lc_Err *err);

/* Stops the workers (a request in flight finishes first) and frees the cache
   and the pinned levels; NULL is fine. No level may be held. */
void lc_stream_free(lc_Stream *s);

/* The finest level pinned for every block: levels >= it are always there. */
int lc_stream_pinned_level(const lc_Stream *s);

/* The decoded data of key if it is pinned or cached, held until
   lc_stream_release (a cached level is not evicted meanwhile; a pinned one
   never is), else NULL. Counts a hit or a miss unless quiet. Any thread. */
const void *lc_stream_acquire(lc_Stream *s, lc_BrickKey key, int quiet);

/* Ends one hold that lc_stream_acquire or lc_stream_wait gave. */
void lc_stream_release(lc_Stream *s, lc_BrickKey key);

/* 1 when key is pinned or cached now (a later eviction may change that). */
int lc_stream_cached(lc_Stream *s, lc_BrickKey key);

/* Replaces the queue with reqs (copied), minus the keys already cached, being
   read (those are kept when finished; the others in flight are not) or failed,
   and keys outside the file; a key named twice keeps its higher priority.
   When out of memory the requests that do not fit are not queued (waiting for
   one queues it again). */
void lc_stream_request(lc_Stream *s, const lc_StreamRequest *reqs, uint32_t n);

/* Holds key's data in *data, waiting until a worker has decoded it (unless a
   worker is reading it already, it is queued first, at priority +infinity).
   Returns LC_OK (release the hold with lc_stream_release), or the worker's error
   for that key (err names the file, block and level; every later wait for it
   gets the same) with *data NULL; LC_E_RANGE for a key outside the file. Any
   thread may wait, several at once. Adds the time waited to ms_wait. */
int lc_stream_wait(lc_Stream *s, lc_BrickKey key, const void **data, lc_Err *err);

/* Blocks until the queue is empty and no worker is reading: every request
   made so far is decoded, dropped or failed. */
void lc_stream_drain(lc_Stream *s);

/* The counters now, the cache's included. */
void lc_stream_stats(lc_Stream *s, lc_StreamStats *out);

#endif
