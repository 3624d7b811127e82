/* A minimal test harness: CHECK records one assertion, and check_summary()
   prints "N passed, N failed" and returns the exit status. Each test binary
   is one suite; tests/run.sh adds the suites up. */
#ifndef LC_CHECK_H
#define LC_CHECK_H

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

static int check_passed, check_failed;

#define CHECK(cond, ...)                                                  \
  do {                                                                    \
    if (cond) {                                                           \
      check_passed++;                                                     \
    } else {                                                              \
      check_failed++;                                                     \
      fprintf(stderr, "FAIL %s:%d: %s: ", __FILE__, __LINE__, #cond);     \
      fprintf(stderr, __VA_ARGS__);                                       \
      fputc('\n', stderr);                                                \
    }                                                                     \
  } while (0)

/* |a - b| <= tol */
#define CHECK_NEAR(a, b, tol, what)                                             \
  CHECK(fabs((double)(a) - (double)(b)) <= (tol), "%s: %.9g vs %.9g (tol %g)", \
        what, (double)(a), (double)(b), (double)(tol))

static inline int check_summary(void)
{
  printf("%d passed, %d failed\n", check_passed, check_failed);
  return check_failed ? 1 : 0;
}

/* Deterministic test data: a 64-bit linear congruential step, the high bits out.
   Each test file seeds its own state with CHECK_RNG_SEED(n). */
static uint64_t check_rng_state;
#define CHECK_RNG_SEED(n) (check_rng_state = (n))
static inline uint32_t rng(void)
{
  check_rng_state = check_rng_state * 6364136223846793005ull + 1442695040888963407ull;
  return (uint32_t)(check_rng_state >> 33);
}

/* Where the test volumes are: $LODCAST_TEST_DATA or tests/data. */
static inline const char *check_data_dir(void)
{
  const char *d = getenv("LODCAST_TEST_DATA");
  return d && *d ? d : "tests/data";
}

#endif
