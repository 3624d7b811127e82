#include "pool.h"

#include <pthread.h>
#include <stdlib.h>
#include <unistd.h>

typedef struct Worker {
  lc_Pool *pool;
  int id;
  pthread_t thread;
} Worker;

typedef struct Batch {
  lc_PoolJob job;
  void *ctx;
  size_t count, next, finished;
} Batch;

struct lc_Pool {
  pthread_mutex_t lock;
  pthread_cond_t wake, done;
  Batch batches[LC_POOL_MAX_BATCHES]; /* batch i at batches[i % LC_POOL_MAX_BATCHES] */
  size_t oldest, started;             /* batches oldest..started-1 are in flight */
  int stop, threads;
  Worker *workers;
};

int lc_cpu_count(void)
{
  long n = sysconf(_SC_NPROCESSORS_ONLN);
  return n > 0 ? (int)n : 1;
}

/* The oldest batch in flight with jobs left to hand out, or NULL. */
static Batch *batch_with_jobs(lc_Pool *p)
{
  for (size_t i = p->oldest; i < p->started; i++) {
    Batch *b = &p->batches[i % LC_POOL_MAX_BATCHES];
    if (b->next < b->count) return b;
  }
  return NULL;
}

static void *worker_main(void *arg)
{
  Worker *w = arg;
  lc_Pool *p = w->pool;
  pthread_mutex_lock(&p->lock);
  for (;;) {
    Batch *b;
    while (!p->stop && !(b = batch_with_jobs(p))) pthread_cond_wait(&p->wake, &p->lock);
    if (p->stop) break;
    size_t index = b->next++;
    pthread_mutex_unlock(&p->lock);
    b->job(b->ctx, w->id, index);
    pthread_mutex_lock(&p->lock);
    if (++b->finished == b->count) pthread_cond_broadcast(&p->done);
  }
  pthread_mutex_unlock(&p->lock);
  return NULL;
}

lc_Pool *lc_pool_new(int threads)
{
  if (threads < 1) threads = 1;
  lc_Pool *p = calloc(1, sizeof *p);
  if (!p) return NULL;
  p->workers = calloc((size_t)threads, sizeof *p->workers);
  if (!p->workers) {
    free(p);
    return NULL;
  }
  pthread_mutex_init(&p->lock, NULL);
  pthread_cond_init(&p->wake, NULL);
  pthread_cond_init(&p->done, NULL);
  for (int i = 0; i < threads; i++) {
    p->workers[i] = (Worker){.pool = p, .id = i};
    if (pthread_create(&p->workers[i].thread, NULL, worker_main, &p->workers[i]) != 0) break;
    p->threads++;
  }
  if (p->threads == 0) {
    lc_pool_free(p);
    return NULL;
  }
  return p;
}

void lc_pool_start(lc_Pool *p, lc_PoolJob job, void *ctx, size_t count)
{
  pthread_mutex_lock(&p->lock);
  p->batches[p->started % LC_POOL_MAX_BATCHES] = (Batch){.job = job, .ctx = ctx, .count = count};
  p->started++;
  pthread_cond_broadcast(&p->wake);
  pthread_mutex_unlock(&p->lock);
}

void lc_pool_wait(lc_Pool *p)
{
  pthread_mutex_lock(&p->lock);
  if (p->oldest < p->started) {
    const Batch *b = &p->batches[p->oldest % LC_POOL_MAX_BATCHES];
    while (b->finished < b->count) pthread_cond_wait(&p->done, &p->lock);
    p->oldest++;
  }
  pthread_mutex_unlock(&p->lock);
}

void lc_pool_free(lc_Pool *p)
{
  if (!p) return;
  while (p->oldest < p->started) lc_pool_wait(p); /* only the caller's thread changes them */
  pthread_mutex_lock(&p->lock);
  p->stop = 1;
  pthread_cond_broadcast(&p->wake);
  pthread_mutex_unlock(&p->lock);
  for (int i = 0; i < p->threads; i++) pthread_join(p->workers[i].thread, NULL);
  pthread_cond_destroy(&p->wake);
  pthread_cond_destroy(&p->done);
  pthread_mutex_destroy(&p->lock);
  free(p->workers);
  free(p);
}
