/* Preprocessing: streams a source slab by slab (B z-slices at a time), cuts
   each slab into B^3 blocks, builds every block's pyramid and metadata and
   compresses each level on worker threads, then writes the brick file in
   Z-order under a temporary name and renames it into place. Memory grows with
   Nx*Ny*B, never with Nz. */
#ifndef LC_PREP_H
#define LC_PREP_H

#include <stdint.h>

#include "error.h"
#include "quantize.h"
#include "source.h"

typedef struct lc_PrepOptions {
  uint32_t block;  /* 8, 16, 32 or 64 */
  uint32_t bins;   /* LC_MIN_BINS..LC_MAX_BINS */
  int zstd_level;  /* 1..19 */
  int threads;     /* compression workers; <= 0 means one per CPU */
  int progress;    /* draw progress bars on a terminal */
} lc_PrepOptions;

typedef struct lc_PrepStats {
  double seconds, scan_seconds;
  uint64_t input_bytes, file_bytes;
  uint32_t nblocks;
  lc_Quant quant;
} lc_PrepStats;

/* The defaults: B = 16, 32 bins, zstd level 3, one thread per CPU, progress on. */
lc_PrepOptions lc_prep_defaults(void);

/* Checks options; LC_E_USAGE with a message naming the bad one. */
int lc_prep_check_options(const lc_PrepOptions *opt, lc_Err *err);

/* Preprocesses src into out_path, through OUT.tmp (atomic_file.h) and a scratch
   OUT.tmp.data. On failure no file at out_path is created or changed and the
   temporary files this call created are removed. stats may be NULL. */
int lc_prep(lc_Source *src, const char *out_path, const lc_PrepOptions *opt, lc_PrepStats *stats,
            lc_Err *err);

#endif
