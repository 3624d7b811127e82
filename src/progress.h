/* A progress bar on stderr (percent, MB/s, ETA) for long passes; silent when
   stderr is not a terminal or when disabled. */
#ifndef LC_PROGRESS_H
#define LC_PROGRESS_H

#include <stdint.h>

#include "clock.h"

typedef struct lc_Progress {
  int enabled;
  const char *label;
  double start, last_draw; /* lc_now() seconds */
} lc_Progress;

/* Starts a bar labelled `label`; shown only when enabled and stderr is a tty. */
void lc_progress_begin(lc_Progress *p, const char *label, int enabled);

/* Redraws (at most ten times a second) for `done` of `total` bytes. */
void lc_progress_update(lc_Progress *p, uint64_t done, uint64_t total);

/* Draws the final state and ends the line. */
void lc_progress_end(lc_Progress *p, uint64_t total);

/* lc_ProgressFn adapter: ctx is an lc_Progress. */
void lc_progress_callback(void *ctx, uint64_t done, uint64_t total);

#endif
