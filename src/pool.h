/* A fixed set of worker threads that run one batch of jobs at a time, so the
   caller can do other work (read the next slab) while a batch runs. */
#ifndef LC_POOL_H
#define LC_POOL_H

#include <stddef.h>

typedef struct lc_Pool lc_Pool;

/* job(ctx, worker, index) runs once for each index in 0..count-1; worker is the
   thread's number in 0..threads-1, for per-thread scratch. */
typedef void (*lc_PoolJob)(void *ctx, int worker, size_t index);

/* Starts `threads` workers (at least 1). NULL when threads cannot be made. */
lc_Pool *lc_pool_new(int threads);

/* Starts a batch and returns at once; the previous batch must have been waited for. */
void lc_pool_start(lc_Pool *p, lc_PoolJob job, void *ctx, size_t count);

/* Blocks until the current batch has finished. */
void lc_pool_wait(lc_Pool *p);

/* Waits for the batch in flight, stops the workers and frees; NULL is fine. */
void lc_pool_free(lc_Pool *p);

/* Number of online CPUs (at least 1). */
int lc_cpu_count(void);

#endif
