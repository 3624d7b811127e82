/* All-or-nothing writes (atomic_file.c) and their three users (PNG save, prep,
   export): a path longer than the old fixed name buffers works, and a failed
   write (a real EFBIG from RLIMIT_FSIZE), an abort or a failed rename leaves
   neither the target nor a PATH.tmp* file, with an older target untouched.
   Temporary names are unique, symlinks planted at the old fixed names are not
   followed, the final file has the umask's permissions, lc_remove_temp_files removes what is open, and an output that is the
   input is refused. */
#include <dirent.h>
#include <signal.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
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
  size_t n = strlen(path), m = strlen(suffix);
  char *name = malloc(n + m + 1);
  if (!name) abort();
  memcpy(name, path, n);
  memcpy(name + n, suffix, m + 1);
  return name;
}

/* How many entries of path's directory are named like path's temporaries
   (its last component followed by ".tmp"). */
static int temp_count(const char *path)
{
  const char *slash = strrchr(path, '/');
  char *dir = strndup(path, (size_t)(slash - path));
  char *prefix = with_suffix(slash + 1, ".tmp");
  DIR *d = opendir(dir);
  if (!d) abort();
  int n = 0;
  for (struct dirent *e; (e = readdir(d));) n += strncmp(e->d_name, prefix, strlen(prefix)) == 0;
  closedir(d);
  free(prefix);
  free(dir);
  return n;
}

static int temp_exists(const char *path) { return temp_count(path) > 0; }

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
  char *temp = with_suffix(path, ".tmp.");
  const char *t = lc_atomic_temp_path(af);
  CHECK(strncmp(t, temp, strlen(temp)) == 0 && strlen(t) == strlen(temp) + 6,
        "the temporary is PATH.tmp.XXXXXX, not truncated: %s", t + strlen(dir));
  free(temp);
  CHECK(exists(t) && temp_count(path) == 1, "the temporary is there while writing");
  CHECK(fputs("new", lc_atomic_stream(af)) >= 0, "write");
  CHECK(!exists(path), "nothing at the target before the commit");
  CHECK(lc_atomic_commit(af, &err) == LC_OK, "commit: %s", err.msg);
  CHECK(holds(path, "new"), "the target holds what was written");
  CHECK(!temp_exists(path), "no temporary after the commit");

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
    CHECK(!temp_exists(path), "no temporary after a failed write");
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
  CHECK(holds(path, "old") && !temp_exists(path), "abort: target untouched, no temporary");

  /* A failed rename: the target is a directory that is not empty. */
  char *blocked = in_dir(dir, "blocked");
  char *inside = in_dir(blocked, "x");
  if (mkdir(blocked, 0777) != 0) abort();
  write_text(inside, "x");
  CHECK(lc_atomic_open(blocked, &af, &err) == LC_OK, "open: %s", err.msg);
  int rc = lc_atomic_commit(af, &err);
  CHECK(rc == LC_E_IO && strstr(err.msg, "cannot rename"), "a failed rename fails the commit: %s", err.msg);
  CHECK(holds(inside, "x") && !temp_exists(blocked), "rename failure: target untouched, no temporary");

  /* A temporary that cannot be created: nothing is made. */
  char *nowhere = in_dir(dir, "missing/out.bin");
  rc = lc_atomic_open(nowhere, &af, &err);
  CHECK(rc == LC_E_IO && !af && strstr(err.msg, "missing/out.bin"), "open fails naming the path: %s", err.msg);
  char *slashed = with_suffix(dir, "/");
  CHECK(lc_atomic_open(slashed, &af, &err) == LC_E_IO && !af, "a path with a trailing slash is refused: %s", err.msg);
  free(slashed);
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
  CHECK(!temp_exists(path), "no temporary after saving");

  /* 16 KiB of noise does not fit under the limit */
  write_text(path, "old");
  limit_file_size(1);
  int rc = lc_image_save_png(img, path, &err);
  limit_file_size(0);
  CHECK(rc == LC_E_IO, "a failed PNG write is LC_E_IO: %s", err.msg);
  CHECK(holds(path, "old") && !temp_exists(path), "failed save: old PNG untouched, no temporary");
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
  CHECK(!temp_exists(lcv), "prep leaves no temporaries");
  lc_Brick *b = lc_brick_open(lcv, &err);
  CHECK(b != NULL, "the brick file opens: %s", err.msg);
  if (b) {
    CHECK(lc_export_nrrd(b, 0, nrrd, &err) == LC_OK, "export at a long path: %s", err.msg);
    CHECK(!temp_exists(nrrd), "export leaves no temporary");
    struct stat st;
    CHECK(stat(nrrd, &st) == 0 && st.st_size > 40 * 40 * 40, "the export holds the voxels");

    write_text(nrrd, "old");
    limit_file_size(1);
    int rc = lc_export_nrrd(b, 0, nrrd, &err);
    limit_file_size(0);
    CHECK(rc == LC_E_IO, "a failed export is LC_E_IO: %s", err.msg);
    CHECK(holds(nrrd, "old") && !temp_exists(nrrd), "failed export: old file untouched, no temporary");
    lc_brick_close(b);
  }

  write_text(lcv, "old");
  CHECK(lc_source_rewind(src, &err) == LC_OK, "rewind: %s", err.msg);
  limit_file_size(1);
  int rc = lc_prep(src, lcv, &opt, NULL, &err);
  limit_file_size(0);
  CHECK(rc == LC_E_IO, "a failed prep is LC_E_IO: %s", err.msg);
  CHECK(holds(lcv, "old") && !temp_exists(lcv),
        "failed prep: old file untouched, no temporaries");
  lc_source_close(src);
done:
  free(lcv);
  free(nrrd);
}

/* Two writers of one path get two temporaries, each commit is whole, the last
   one wins; more writers at once than the signal table holds still work; the
   file gets 0666 less the umask, as a plain fopen would. */
static void check_unique(const char *dir)
{
  char *path = in_dir(dir, "shared.txt");
  lc_AtomicFile *a = NULL, *b = NULL;
  lc_Err err = {0};
  CHECK(lc_atomic_open(path, &a, &err) == LC_OK && lc_atomic_open(path, &b, &err) == LC_OK, "open twice: %s",
        err.msg);
  if (!a || !b) goto done;
  CHECK(strcmp(lc_atomic_temp_path(a), lc_atomic_temp_path(b)) != 0 && temp_count(path) == 2,
        "two writers, two temporaries: %s %s", lc_atomic_temp_path(a), lc_atomic_temp_path(b));
  fputs("first", lc_atomic_stream(a));
  fputs("second", lc_atomic_stream(b));
  CHECK(lc_atomic_commit(a, &err) == LC_OK && holds(path, "first"), "the first commit: %s", err.msg);
  CHECK(lc_atomic_commit(b, &err) == LC_OK && holds(path, "second"), "the second commit: %s", err.msg);
  CHECK(!temp_exists(path), "no temporaries after both commits");

  enum { MANY = 80 };
  lc_AtomicFile *many[MANY] = {0};
  int opened = 0;
  for (int i = 0; i < MANY; i++) opened += lc_atomic_open(path, &many[i], &err) == LC_OK;
  CHECK(opened == MANY && temp_count(path) == MANY, "%d writers at once: %d opened (%s)", MANY, opened, err.msg);
  for (int i = 0; i < MANY; i++) lc_atomic_abort(many[i]);
  CHECK(!temp_exists(path) && holds(path, "second"), "aborted: no temporaries, the target untouched");

  mode_t old_mask = umask(027);
  remove(path);
  CHECK(lc_atomic_open(path, &a, &err) == LC_OK && lc_atomic_commit(a, &err) == LC_OK, "umask 027: %s", err.msg);
  struct stat st;
  CHECK(stat(path, &st) == 0 && (st.st_mode & 0777) == 0640, "umask 027 gives 0640, not %o", st.st_mode & 0777);
  umask(old_mask);
done:
  free(path);
}

/* Symlinks at the names the writers used before (OUT.tmp, OUT.tmp.data) are
   neither followed nor disturbed. */
static void check_planted_symlinks(const char *dir)
{
  char *victim = in_dir(dir, "victim"), *lcv = in_dir(dir, "planted.lcv"), *png = in_dir(dir, "planted.png");
  char *links[3] = {with_suffix(lcv, ".tmp"), with_suffix(lcv, ".tmp.data"), with_suffix(png, ".tmp")};
  write_text(victim, "precious");
  for (int i = 0; i < 3; i++)
    if (symlink(victim, links[i]) != 0) abort();
  lc_PrepOptions opt = lc_prep_defaults();
  opt.threads = 1;
  opt.progress = 0;
  lc_Err err = {0};
  lc_Source *src = lc_source_open("gen:noise:20,20,20", NULL, &err);
  CHECK(src && lc_prep(src, lcv, &opt, NULL, &err) == LC_OK, "prep beside planted links: %s", err.msg);
  lc_source_close(src);
  lc_Brick *b = lc_brick_open(lcv, &err);
  CHECK(b != NULL, "the brick file opens: %s", err.msg);
  lc_brick_close(b);
  lc_Image *img = lc_image_new(4, 4, NULL);
  CHECK(img && lc_image_save_png(img, png, &err) == LC_OK, "PNG beside a planted link: %s", err.msg);
  lc_image_free(img);
  struct stat st;
  CHECK(holds(victim, "precious"), "the links' target is untouched");
  for (int i = 0; i < 3; i++) {
    CHECK(lstat(links[i], &st) == 0 && S_ISLNK(st.st_mode), "%s is still the planted link", links[i] + strlen(dir));
    remove(links[i]);
    free(links[i]);
  }
  CHECK(lstat(lcv, &st) == 0 && S_ISREG(st.st_mode), "the brick file is a plain file");
  free(victim);
  free(lcv);
  free(png);
}

/* lc_remove_temp_files, as a signal handler calls it, in a child: it leaves
   the writers' state alone for good, which this process must not. */
static void check_remove_temp_files(const char *dir)
{
  char *a = in_dir(dir, "signalled-a"), *b = in_dir(dir, "signalled-b");
  pid_t pid = fork();
  if (pid == 0) {
    lc_AtomicFile *fa = NULL, *fb = NULL;
    lc_Err err = {0};
    if (lc_atomic_open(a, &fa, &err) != LC_OK || lc_atomic_open(b, &fb, &err) != LC_OK) _exit(2);
    if (temp_count(a) != 1 || temp_count(b) != 1) _exit(3);
    lc_remove_temp_files();
    _exit(temp_exists(a) || temp_exists(b) ? 4 : 0);
  }
  int status = -1;
  CHECK(pid > 0 && waitpid(pid, &status, 0) == pid && WIFEXITED(status) && WEXITSTATUS(status) == 0,
        "the child removed its temporaries (status %d)", status);
  CHECK(!temp_exists(a) && !temp_exists(b) && !exists(a) && !exists(b), "nothing left by the child");
  free(a);
  free(b);
}

/* An output that is the input: the same string, a hard link, a symlink. */
static void check_not_input(const char *dir)
{
  char *in = in_dir(dir, "input.raw"), *hard = in_dir(dir, "hard.raw"), *soft = in_dir(dir, "soft.raw"),
       *other = in_dir(dir, "other.raw"), *absent = in_dir(dir, "absent.raw");
  write_text(in, "voxels");
  write_text(other, "voxels");
  if (link(in, hard) != 0 || symlink(in, soft) != 0) abort();
  lc_Err err = {0};
  CHECK(lc_atomic_check_not_input(in, in, &err) == LC_E_USAGE && strstr(err.msg, "replace the input"),
        "the same path: %s", err.msg);
  CHECK(lc_atomic_check_not_input(hard, in, &err) == LC_E_USAGE && strstr(err.msg, "same file"), "a hard link: %s",
        err.msg);
  CHECK(lc_atomic_check_not_input(soft, in, &err) == LC_E_USAGE, "a symlink to the input: %s", err.msg);
  CHECK(lc_atomic_check_not_input(other, in, &err) == LC_OK, "another file with the same bytes is fine");
  CHECK(lc_atomic_check_not_input(absent, in, &err) == LC_OK, "a new file is fine");
  CHECK(lc_atomic_check_not_input(other, "gen:noise:8,8,8", &err) == LC_OK, "a generator is no file");

  /* Through prep and export. */
  lc_Err perr = {0};
  lc_RawOptions raw = {.has_dims = 1, .dims = {6, 1, 1}, .type = LC_U8, .spacing = {1, 1, 1}};
  lc_Source *src = lc_source_open(in, &raw, &perr);
  lc_PrepOptions opt = lc_prep_defaults();
  opt.progress = 0;
  CHECK(src && lc_prep(src, hard, &opt, NULL, &perr) == LC_E_USAGE && holds(in, "voxels") && !temp_exists(hard),
        "prep onto its input is refused, the input whole: %s", perr.msg);
  lc_source_close(src);
  char *lcv = in_dir(dir, "self.lcv");
  src = lc_source_open(in, &raw, &perr);
  CHECK(src && lc_prep(src, lcv, &opt, NULL, &perr) == LC_OK, "prep: %s", perr.msg);
  lc_source_close(src);
  lc_Brick *b = lc_brick_open(lcv, &perr);
  CHECK(b && lc_export_nrrd(b, 0, lcv, &perr) == LC_E_USAGE && !temp_exists(lcv), "export onto its input: %s",
        perr.msg);
  lc_brick_close(b);
  b = lc_brick_open(lcv, &perr);
  CHECK(b != NULL, "the brick file is whole after the refused export: %s", perr.msg);
  lc_brick_close(b);
  free(lcv);
  free(in);
  free(hard);
  free(soft);
  free(other);
  free(absent);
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
  check_unique(dir);
  check_planted_symlinks(dir);
  check_remove_temp_files(dir);
  check_not_input(tmpdir);
  char cmd[1200];
  snprintf(cmd, sizeof cmd, "rm -rf '%s'", tmpdir);
  if (system(cmd) != 0) return 1;
  return check_summary();
}
