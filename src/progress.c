#include "progress.h"

#include <stdio.h>
#include <unistd.h>

void lc_progress_begin_count(lc_Progress *p, const char *label, const char *unit, double delay, int enabled)
{
  *p = (lc_Progress){.enabled = enabled && isatty(STDERR_FILENO), .label = label, .unit = unit, .delay = delay,
                     .start = lc_now()};
}

void lc_progress_begin(lc_Progress *p, const char *label, int enabled)
{
  lc_progress_begin_count(p, label, NULL, 0, enabled);
}

static void draw(lc_Progress *p, uint64_t done, uint64_t total, double now)
{
  enum { WIDTH = 30 };
  double frac = total ? (double)done / (double)total : 1.0;
  double elapsed = now - p->start;
  double rate = elapsed > 0 ? (double)done / elapsed / (p->unit ? 1.0 : 1e6) : 0.0;
  double eta = frac > 0 ? elapsed * (1.0 - frac) / frac : 0.0;
  char bar[WIDTH + 1];
  int filled = (int)(frac * WIDTH);
  for (int i = 0; i < WIDTH; i++) bar[i] = i < filled ? '#' : '.';
  bar[WIDTH] = '\0';
  fprintf(stderr, "\r%-5s %3d%% [%s] ", p->label, (int)(100 * frac), bar);
  /* a count (frames, rows) also shows where it is: "12/24 frames" */
  if (p->unit) fprintf(stderr, "%llu/%llu %s ", (unsigned long long)done, (unsigned long long)total, p->unit);
  fprintf(stderr, "%7.1f %s/s  ETA %d:%02d ", rate, p->unit ? p->unit : "MB", (int)eta / 60, (int)eta % 60);
  fflush(stderr);
  p->drawn = 1;
}

void lc_progress_update(lc_Progress *p, uint64_t done, uint64_t total)
{
  if (!p->enabled) return;
  double now = lc_now();
  if (now - p->last_draw < 0.1 || now - p->start < p->delay) return;
  p->last_draw = now;
  draw(p, done, total, now);
}

void lc_progress_end(lc_Progress *p, uint64_t total)
{
  if (!p->enabled || (!p->drawn && lc_now() - p->start < p->delay)) return;
  draw(p, total, total, lc_now());
  fputc('\n', stderr);
}

void lc_progress_callback(void *ctx, uint64_t done, uint64_t total)
{
  lc_progress_update(ctx, done, total);
}
