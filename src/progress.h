/* A progress bar on stderr (percent, rate, ETA) for long passes; silent when
   stderr is not a terminal or when disabled. */
#ifndef LC_PROGRESS_H
#define LC_PROGRESS_H

#include <stdint.h>

#include "clock.h"

typedef struct lc_Progress {
  int enabled, drawn;
  const char *label;
  const char *unit;        /* what is counted; NULL: bytes, shown as MB/s */
  double delay;            /* seconds before the bar first shows */
  double start, last_draw; /* lc_now() seconds */
} lc_Progress;

/* Starts a bar labelled `label` over bytes; shown only when enabled and stderr is a tty. */
void lc_progress_begin(lc_Progress *p, const char *label, int enabled);

/* The same over a count of `unit` (rows, frames), shown once `delay` seconds
   have passed: short passes stay silent. */
void lc_progress_begin_count(lc_Progress *p, const char *label, const char *unit, double delay, int enabled);

/* Redraws (at most ten times a second) for `done` of `total` bytes. */
void lc_progress_update(lc_Progress *p, uint64_t done, uint64_t total);

/* Draws the final state and ends the line. */
void lc_progress_end(lc_Progress *p, uint64_t total);

/* lc_ProgressFn adapter: ctx is an lc_Progress. */
void lc_progress_callback(void *ctx, uint64_t done, uint64_t total);

#endif
