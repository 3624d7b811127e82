#include "pool.h"

#include <pthread.h>
#include <stdlib.h>
#include <unistd.h>

typedef struct Worker {
  lc_Pool *pool;
  int id;
  pthread_t thread;
} Worker;

struct lc_Pool {
  pthread_mutex_t lock;
  pthread_cond_t wake, done;
  lc_PoolJob job;
  void *ctx;
  size_t count, next, finished;
  int stop, threads;
  Worker *workers;
};

int lc_cpu_count(void)
{
  long n = sysconf(_SC_NPROCESSORS_ONLN);
  return n > 0 ? (int)n : 1;
}

static void *worker_main(void *arg)
{
  Worker *w = arg;
  lc_Pool *p = w->pool;
  pthread_mutex_lock(&p->lock);
  for (;;) {
    while (!p->stop && p->next >= p->count) pthread_cond_wait(&p->wake, &p->lock);
    if (p->stop) break;
    size_t index = p->next++;
    pthread_mutex_unlock(&p->lock);
    p->job(p->ctx, w->id, index);
    pthread_mutex_lock(&p->lock);
    if (++p->finished == p->count) pthread_cond_broadcast(&p->done);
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
  p->job = job;
  p->ctx = ctx;
  p->count = count;
  p->next = 0;
  p->finished = 0;
  pthread_cond_broadcast(&p->wake);
  pthread_mutex_unlock(&p->lock);
}

void lc_pool_wait(lc_Pool *p)
{
  pthread_mutex_lock(&p->lock);
  while (p->finished < p->count) pthread_cond_wait(&p->done, &p->lock);
  pthread_mutex_unlock(&p->lock);
}

void lc_pool_free(lc_Pool *p)
{
  if (!p) return;
  lc_pool_wait(p);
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
