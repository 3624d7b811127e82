/* What every fuzz target shares: a temporary folder of its own process (the
   readers take paths, so each input is written to a file there first), and
   the whole read path of a volume source: open, read every slice, prep it
   when small, open the brick file prep wrote and decode every level. Errors
   are expected and ignored; only a crash, an abort, a sanitizer report, a
   hang or unbounded memory is a finding. One header per target binary (each
   is one translation unit), so everything here is static. */
#ifndef LC_FUZZ_COMMON_H
#define LC_FUZZ_COMMON_H

#include <dirent.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "brickfile.h"
#include "lodcast.h"
#include "source.h"

/* Inputs are parsed, not rendered: a volume above these is opened and
   checked but not read whole (its header is what the fuzzer is after). */
#define FUZZ_MAX_READ_BYTES (64u << 20)
#define FUZZ_MAX_PREP_VOXELS (64u * 64u * 64u)

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static char fuzz_dir_path[64];

/* Removes the folder's files and the folder (at exit; a crash leaves it for
   the post-mortem). */
static inline void fuzz_remove_dir(void)
{
  DIR *d = opendir(fuzz_dir_path);
  if (!d) return;
  struct dirent *e;
  char p[512];
  while ((e = readdir(d)) != NULL) {
    if (strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0) continue;
    snprintf(p, sizeof p, "%s/%s", fuzz_dir_path, e->d_name);
    unlink(p);
  }
  closedir(d);
  rmdir(fuzz_dir_path);
}

/* This process's folder, made on first use. */
static inline const char *fuzz_dir(void)
{
  if (fuzz_dir_path[0]) return fuzz_dir_path;
  const char *tmp = getenv("TMPDIR");
  snprintf(fuzz_dir_path, sizeof fuzz_dir_path, "%.40s/lcfuzz-XXXXXX", tmp && *tmp ? tmp : "/tmp");
  if (!mkdtemp(fuzz_dir_path)) {
    perror("fuzz: mkdtemp");
    abort();
  }
  atexit(fuzz_remove_dir);
  return fuzz_dir_path;
}

/* The path of `name` in this process's folder (a static buffer per slot, so a
   target can hold a few at once). */
static inline const char *fuzz_path(int slot, const char *name)
{
  static char paths[4][128];
  snprintf(paths[slot], sizeof paths[slot], "%s/%s", fuzz_dir(), name);
  return paths[slot];
}

/* Writes n bytes to `name` in the folder; returns its path (slot as for fuzz_path). */
static inline const char *fuzz_write(int slot, const char *name, const void *data, size_t n)
{
  const char *p = fuzz_path(slot, name);
  FILE *f = fopen(p, "wb");
  if (!f || (n && fwrite(data, 1, n, f) != n) || fclose(f) != 0) {
    perror(p);
    abort();
  }
  return p;
}

/* Opens a brick file and decodes every level of every block. */
static inline void fuzz_read_brick(const char *path)
{
  lc_Err err = {0};
  lc_Brick *b = lc_brick_open(path, &err);
  if (!b) return;
  const lc_BrickHeader *h = lc_brick_header(b);
  lc_BrickReader *rd = lc_brick_reader_new();
  void *buf = malloc((size_t)lc_brick_level_bytes(h, 0));
  if (rd && buf)
    for (uint32_t e = 0; e < h->nblocks; e++)
      for (uint32_t l = 0; l < h->levels; l++) lc_brick_read_level(b, rd, e, (int)l, buf, &err);
  free(buf);
  lc_brick_reader_free(rd);
  lc_brick_close(b);
}

/* Prep of a small source with one worker and no progress bar, then the
   brick file it wrote read back. */
static inline void fuzz_prep(lc_Source *s)
{
  lc_PrepOptions opt = lc_prep_defaults();
  opt.threads = 1;
  opt.progress = 0;
  opt.block = 8;
  const char *out = fuzz_path(3, "out.lcv");
  lc_Err err = {0};
  if (lc_source_rewind(s, &err) == LC_OK && lc_prep(s, out, &opt, NULL, &err) == LC_OK) {
    fuzz_read_brick(out);
    unlink(out);
  }
}

/* Opens spec (with raw options or NULL), reads every slice when the volume
   is small enough, and preps it when smaller still. */
static inline void fuzz_source(const char *spec, const lc_RawOptions *raw)
{
  lc_Err err = {0};
  lc_Source *s = lc_source_open(spec, raw, &err);
  if (!s) return;
  const lc_SourceInfo *in = lc_source_info(s);
  size_t slice = lc_source_slice_bytes(in);
  uint64_t voxels = (uint64_t)in->dims[0] * in->dims[1] * in->dims[2];
  if (slice > 0 && (uint64_t)slice * in->dims[2] <= FUZZ_MAX_READ_BYTES) {
    void *buf = malloc(slice);
    int ok = buf != NULL;
    for (uint32_t z = 0; ok && z < in->dims[2]; z++) ok = lc_source_read(s, buf, 1, &err) == LC_OK;
    free(buf);
    if (ok && voxels <= FUZZ_MAX_PREP_VOXELS) fuzz_prep(s);
  }
  lc_source_close(s);
}

#endif
