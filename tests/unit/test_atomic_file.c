/* All-or-nothing writes (atomic_file.c) and their three users (PNG save, prep,
   export): a path longer than the old fixed name buffers works, and a failed
   write (a real EFBIG from RLIMIT_FSIZE), an abort or a failed rename leaves
   neither the target nor PATH.tmp, with an older target untouched. */
#include <signal.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include "atomic_file.h"
#include "brickfile.h"
#include "check.h"
#include "lodcast.h"
#include "source.h"

enum { LIMIT_BYTES = 1024 };

static char tmpdir[1024];

static int exists(const char *path) { return access(path, F_OK) == 0; }

/* path + suffix, which the test frees; aborts when out of memory. */
static char *with_suffix(const char *path, const char *suffix)
{
  char *name = lc_atomic_name(path, suffix);
  if (!name) abort();
  return name;
}

static int temp_exists(const char *path, const char *suffix)
{
  char *name = with_suffix(path, suffix);
  int e = exists(name);
  free(name);
  return e;
}

static void write_text(const char *path, const char *text)
{
  FILE *f = fopen(path, "wb");
  if (!f || fputs(text, f) < 0 || fclose(f) != 0) abort();
}

/* 1 when the file at path holds exactly text. */
static int holds(const char *path, const char *text)
{
  char buf[256] = {0};
  FILE *f = fopen(path, "rb");
  if (!f) return 0;
  size_t n = fread(buf, 1, sizeof buf - 1, f);
  fclose(f);
  return n == strlen(text) && memcmp(buf, text, n) == 0;
}

/* Files may grow to LIMIT_BYTES only; past it a write fails with EFBIG instead
   of raising SIGXFSZ. */
static void limit_file_size(int on)
{
  static rlim_t saved;
  struct rlimit r;
  if (getrlimit(RLIMIT_FSIZE, &r) != 0) abort();
  if (on) {
    saved = r.rlim_cur;
    r.rlim_cur = LIMIT_BYTES;
  } else {
    r.rlim_cur = saved;
  }
  if (setrlimit(RLIMIT_FSIZE, &r) != 0) abort();
}

/* A directory under tmpdir whose path is over 1100 characters (the size of the
   buffers the writers used to have), made of several long components. */
static char *deep_directory(void)
{
  static char path[2048];
  char part[200];
  memset(part, 'd', sizeof part - 1);
  part[sizeof part - 1] = '\0';
  snprintf(path, sizeof path, "%s", tmpdir);
  for (int depth = 0; strlen(path) <= 1200; depth++) {
    size_t n = strlen(path);
    snprintf(path + n, sizeof path - n, "/%d%s", depth, part);
    if (mkdir(path, 0777) != 0) abort();
  }
  return path;
}

static char *in_dir(const char *dir, const char *name)
{
  size_t n = strlen(dir) + 1 + strlen(name) + 1;
  char *path = malloc(n);
  if (!path) abort();
  snprintf(path, n, "%s/%s", dir, name);
  return path;
}

static void check_commit(const char *dir)
{
  char *path = in_dir(dir, "plain.txt");
  lc_AtomicFile *af = NULL;
  lc_Err err = {0};
  CHECK(strlen(path) > 1100, "the path is long (%zu characters)", strlen(path));
  CHECK(lc_atomic_open(path, &af, &err) == LC_OK && af, "open: %s", err.msg);
  if (!af) goto done;
  char *temp = with_suffix(path, ".tmp");
  CHECK(strcmp(lc_atomic_temp_path(af), temp) == 0, "the temporary is PATH.tmp, not truncated");
  free(temp);
  CHECK(fputs("new", lc_atomic_stream(af)) >= 0, "write");
  CHECK(!exists(path), "nothing at the target before the commit");
  CHECK(lc_atomic_commit(af, &err) == LC_OK, "commit: %s", err.msg);
  CHECK(holds(path, "new"), "the target holds what was written");
  CHECK(!temp_exists(path, ".tmp"), "no temporary after the commit");

  /* Replacing: the old file stays until the commit. */
  CHECK(lc_atomic_open(path, &af, &err) == LC_OK && af, "reopen: %s", err.msg);
  if (!af) goto done;
  fputs("newer", lc_atomic_stream(af));
  fflush(lc_atomic_stream(af));
  CHECK(holds(path, "new"), "the old file is whole while the new one is written");
  CHECK(lc_atomic_commit(af, &err) == LC_OK && holds(path, "newer"), "commit replaces: %s", err.msg);
done:
  free(path);
}

/* Short paths here, so that the messages (lc_Err's 512 bytes) are whole. */
static void check_failures(const char *dir)
{
  char *path = in_dir(dir, "fail.bin");
  static uint8_t big[16 * LIMIT_BYTES];
  lc_AtomicFile *af = NULL;
  lc_Err err = {0};

  /* A failed write, on a new target and on an existing one: 2 KiB stay in the
     stream's buffer and fail the commit's flush; 16 KiB fail in fwrite, and the
     stream's error flag fails the commit. */
  for (int t = 0; t < 4; t++) {
    const int existing = t % 2;
    const size_t bytes = t < 2 ? 2 * LIMIT_BYTES : sizeof big;
    if (existing)
      write_text(path, "old");
    else
      remove(path);
    CHECK(lc_atomic_open(path, &af, &err) == LC_OK, "open: %s", err.msg);
    if (!af) break;
    limit_file_size(1);
    fwrite(big, 1, bytes, lc_atomic_stream(af));
    int rc = lc_atomic_commit(af, &err);
    limit_file_size(0);
    CHECK(rc == LC_E_IO && strstr(err.msg, "write failed"), "%zu bytes: EFBIG fails the commit: %d %s", bytes, rc,
          err.msg);
    CHECK(!temp_exists(path, ".tmp"), "no temporary after a failed write");
    if (existing)
      CHECK(holds(path, "old"), "the existing target is untouched after a failed write");
    else
      CHECK(!exists(path), "no target after a failed write");
  }

  /* An abort. */
  CHECK(lc_atomic_open(path, &af, &err) == LC_OK, "open: %s", err.msg);
  fputs("discarded", lc_atomic_stream(af));
  lc_atomic_abort(af);
  lc_atomic_abort(NULL);
  CHECK(holds(path, "old") && !temp_exists(path, ".tmp"), "abort: target untouched, no temporary");

  /* A failed rename: the target is a directory that is not empty. */
  char *blocked = in_dir(dir, "blocked");
  char *inside = in_dir(blocked, "x");
  if (mkdir(blocked, 0777) != 0) abort();
  write_text(inside, "x");
  CHECK(lc_atomic_open(blocked, &af, &err) == LC_OK, "open: %s", err.msg);
  int rc = lc_atomic_commit(af, &err);
  CHECK(rc == LC_E_IO && strstr(err.msg, "cannot rename"), "a failed rename fails the commit: %s", err.msg);
  CHECK(holds(inside, "x") && !temp_exists(blocked, ".tmp"), "rename failure: target untouched, no temporary");

  /* A temporary that cannot be created: nothing is made. */
  char *nowhere = in_dir(dir, "missing/out.bin");
  rc = lc_atomic_open(nowhere, &af, &err);
  CHECK(rc == LC_E_IO && !af && strstr(err.msg, "out.bin.tmp"), "open fails naming PATH.tmp: %s", err.msg);
  free(nowhere);
  free(inside);
  free(blocked);
  free(path);
}

static lc_Image *noise_image(void)
{
  lc_Image *img = lc_image_new(64, 64, NULL);
  if (!img) abort();
  for (size_t i = 0; i < (size_t)64 * 64 * 4; i++) img->rgba[i] = (uint8_t)rng();
  return img;
}

static void check_png(const char *dir)
{
  char *path = in_dir(dir, "image.png");
  lc_Image *img = noise_image();
  lc_Err err = {0};
  CHECK(lc_image_save_png(img, path, &err) == LC_OK, "save at a long path: %s", err.msg);
  lc_Image *back = lc_image_load_png(path, &err);
  CHECK(back && memcmp(back->rgba, img->rgba, (size_t)64 * 64 * 4) == 0, "the PNG loads back: %s", err.msg);
  lc_image_free(back);
  CHECK(!temp_exists(path, ".tmp"), "no temporary after saving");

  /* 16 KiB of noise does not fit under the limit */
  write_text(path, "old");
  limit_file_size(1);
  int rc = lc_image_save_png(img, path, &err);
  limit_file_size(0);
  CHECK(rc == LC_E_IO, "a failed PNG write is LC_E_IO: %s", err.msg);
  CHECK(holds(path, "old") && !temp_exists(path, ".tmp"), "failed save: old PNG untouched, no temporary");
  lc_image_free(img);
  free(path);
}

/* prep and export at long paths, then each failing under the size limit. */
static void check_prep_export(const char *dir)
{
  char *lcv = in_dir(dir, "noise.lcv"), *nrrd = in_dir(dir, "noise.nrrd");
  lc_PrepOptions opt = lc_prep_defaults();
  opt.threads = 1;
  opt.progress = 0;
  lc_Err err = {0};
  lc_Source *src = lc_source_open("gen:noise:40,40,40:3", NULL, &err);
  CHECK(src != NULL, "generator: %s", err.msg);
  if (!src) goto done;
  CHECK(lc_prep(src, lcv, &opt, NULL, &err) == LC_OK, "prep at a long path: %s", err.msg);
  CHECK(!temp_exists(lcv, ".tmp"), "prep leaves no temporary");
  lc_Brick *b = lc_brick_open(lcv, &err);
  CHECK(b != NULL, "the brick file opens: %s", err.msg);
  if (b) {
    CHECK(lc_export_nrrd(b, 0, nrrd, &err) == LC_OK, "export at a long path: %s", err.msg);
    CHECK(!temp_exists(nrrd, ".tmp"), "export leaves no temporary");
    struct stat st;
    CHECK(stat(nrrd, &st) == 0 && st.st_size > 40 * 40 * 40, "the export holds the voxels");

    write_text(nrrd, "old");
    limit_file_size(1);
    int rc = lc_export_nrrd(b, 0, nrrd, &err);
    limit_file_size(0);
    CHECK(rc == LC_E_IO, "a failed export is LC_E_IO: %s", err.msg);
    CHECK(holds(nrrd, "old") && !temp_exists(nrrd, ".tmp"), "failed export: old file untouched, no temporary");
    lc_brick_close(b);
  }

  write_text(lcv, "old");
  CHECK(lc_source_rewind(src, &err) == LC_OK, "rewind: %s", err.msg);
  limit_file_size(1);
  int rc = lc_prep(src, lcv, &opt, NULL, &err);
  limit_file_size(0);
  CHECK(rc == LC_E_IO, "a failed prep is LC_E_IO: %s", err.msg);
  CHECK(holds(lcv, "old") && !temp_exists(lcv, ".tmp"), "failed prep: old file untouched, no temporary");
  lc_source_close(src);
done:
  free(lcv);
  free(nrrd);
}

int main(void)
{
  CHECK_RNG_SEED(4242ull);
  signal(SIGXFSZ, SIG_IGN);
  const char *base = getenv("LODCAST_TMP");
  snprintf(tmpdir, sizeof tmpdir, "%s/atomic-XXXXXX", base && *base ? base : "/tmp");
  if (!mkdtemp(tmpdir)) return 1;
  const char *dir = deep_directory();
  check_commit(dir);
  check_failures(tmpdir);
  check_png(dir);
  check_prep_export(dir);
  char cmd[1200];
  snprintf(cmd, sizeof cmd, "rm -rf '%s'", tmpdir);
  if (system(cmd) != 0) return 1;
  return check_summary();
}
