/* A fixed set of worker threads that run batches of jobs, so the caller can do
   other work (read the next slab) while batches run. A batch may be queued
   behind the one running, so the workers go on to it without waiting for the
   caller. */
#ifndef LC_POOL_H
#define LC_POOL_H

#include <stddef.h>

/* Batches in flight at once: the one the workers run and one queued behind it. */
#define LC_POOL_MAX_BATCHES 2

typedef struct lc_Pool lc_Pool;

/* job(ctx, worker, index) runs once for each index in 0..count-1; worker is the
   thread's number in 0..threads-1, for per-thread scratch. */
typedef void (*lc_PoolJob)(void *ctx, int worker, size_t index);

/* Starts `threads` workers (at least 1). NULL when threads cannot be made. */
lc_Pool *lc_pool_new(int threads);

/* Queues a batch and returns at once; its jobs run once the batches before it
   have none left to hand out. At most LC_POOL_MAX_BATCHES batches may be in
   flight (started and not yet waited for). */
void lc_pool_start(lc_Pool *p, lc_PoolJob job, void *ctx, size_t count);

/* Blocks until the oldest batch in flight has finished; it is then no longer
   in flight. Returns at once when none is. */
void lc_pool_wait(lc_Pool *p);

/* Waits for the batches in flight, stops the workers and frees; NULL is fine. */
void lc_pool_free(lc_Pool *p);

/* Number of online CPUs (at least 1). */
int lc_cpu_count(void);

#endif
