/* The one clock every timing in lodcast reads (stats, progress bars, benchmarks). */
#ifndef LC_CLOCK_H
#define LC_CLOCK_H

/* Monotonic seconds since an arbitrary start: only differences mean anything. */
double lc_now(void);

#endif
