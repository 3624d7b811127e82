#include "atomic_file.h"

#include <errno.h>
#include <fcntl.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

/* What the signal handler needs to remove a temporary file: the directory's
   descriptor and the name in it (no path to resolve, no allocation). */
typedef struct LiveTemp {
  int dir;
  const char *name;
} LiveTemp;

struct lc_AtomicFile {
  FILE *f;
  LiveTemp live;
  int slot;     /* its place in live_temps, or -1 when the table was full */
  char *temp;         /* the temporary file's path; live.name points into it */
  char *path;         /* the destination */
  const char *target; /* its last component (inside path), renamed onto in the same directory */
};

/* The temporary files that exist now, for lc_remove_temp_files. A process-wide
   table because a signal handler has no other way to reach them; fixed, and of
   lock-free atomics, because a handler may neither allocate nor take a lock. */
#define LIVE_SLOTS 64
_Static_assert(ATOMIC_POINTER_LOCK_FREE == 2 && ATOMIC_INT_LOCK_FREE == 2,
               "the signal handler needs lock-free atomics");
static _Atomic(const LiveTemp *) live_temps[LIVE_SLOTS];
/* Set by lc_remove_temp_files before it reads the table: from then on a writer
   that drops its entry may not free it, the handler may still be reading it. */
static atomic_int removing;

/* The slot taken, or -1 when all are (the file is then not removed on a signal). */
static int live_add(const LiveTemp *t)
{
  for (int i = 0; i < LIVE_SLOTS; i++) {
    const LiveTemp *empty = NULL;
    if (atomic_compare_exchange_strong(&live_temps[i], &empty, t)) return i;
  }
  return -1;
}

/* 1 when the entry may be freed. Sequentially consistent on both sides: either
   this load sees `removing`, or the handler's read of the slot comes after the
   store of NULL and never sees the entry. */
static int live_drop(int slot)
{
  if (slot >= 0) atomic_store(&live_temps[slot], NULL);
  return !atomic_load(&removing);
}

void lc_remove_temp_files(void)
{
  int saved = errno;
  atomic_store(&removing, 1);
  for (int i = 0; i < LIVE_SLOTS; i++) {
    const LiveTemp *t = atomic_exchange(&live_temps[i], NULL);
    if (t) unlinkat(t->dir, t->name, 0);
  }
  errno = saved;
}

/* Six characters that another process or thread would not pick at the same
   moment: pid, time and a counter, mixed (splitmix64). Guessable, which is
   fine: O_EXCL, not secrecy, keeps a planted file from being opened. */
static void unique_letters(char out[6])
{
  static atomic_uint_fast64_t counter;
  static const char letters[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789";
  struct timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  uint64_t x = ((uint64_t)getpid() << 32) ^ ((uint64_t)ts.tv_sec << 30) ^ (uint64_t)ts.tv_nsec;
  x += (atomic_fetch_add(&counter, 1) + 1) * 0x9E3779B97F4A7C15u;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9u;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBu;
  x ^= x >> 31;
  for (int i = 0; i < 6; i++, x /= 62) out[i] = letters[x % 62];
}

/* Opens path's directory (*dir) and sets *base to path's last component.
   LC_E_IO when there is no file name or the directory does not open. */
static int open_directory(const char *path, int *dir, const char **base, lc_Err *err)
{
  const char *slash = strrchr(path, '/');
  *base = slash ? slash + 1 : path;
  if (!**base || strcmp(*base, ".") == 0 || strcmp(*base, "..") == 0)
    return lc_fail(err, LC_E_IO, "%s: not a file name", path);
  if (!slash) *dir = open(".", O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  else if (slash == path) *dir = open("/", O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  else {
    char *name = strndup(path, (size_t)(slash - path));
    if (!name) return lc_fail(err, LC_E_NOMEM, "%s: out of memory", path);
    *dir = open(name, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    free(name);
  }
  if (*dir < 0) return lc_fail(err, LC_E_IO, "%s: cannot open its directory: %s", path, strerror(errno));
  return LC_OK;
}

/* Creates PATH.tmp.XXXXXX in dir (path's directory, base its last
   component) with O_EXCL, trying other letters while the name is taken. Sets
   *fd, *temp (malloc'ed path) and *name (its last component, inside *temp); on
   failure *temp is NULL and nothing is created. */
static int create_unique(int dir, const char *path, const char *base, int *fd, char **temp, const char **name,
                         lc_Err *err)
{
  static const char infix[] = ".tmp.XXXXXX";
  const size_t n = strlen(path), letters = n + sizeof infix - 7;
  if (!(*temp = malloc(n + sizeof infix))) return lc_fail(err, LC_E_NOMEM, "%s: out of memory", path);
  memcpy(*temp, path, n);
  memcpy(*temp + n, infix, sizeof infix);
  *name = *temp + (base - path);
  for (int tries = 0; tries < 100; tries++) {
    unique_letters(*temp + letters);
    /* 0666: the umask applies as to any new file, so the file renamed into
       place has the permissions fopen gave it before (mkstemp's 0600 would
       need the umask, which a threaded program cannot read safely). */
    if ((*fd = openat(dir, *name, O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, 0666)) >= 0) return LC_OK;
    if (errno != EEXIST) break;
  }
  int rc = lc_fail(err, LC_E_IO, "%s: cannot create: %s", *temp, strerror(errno));
  free(*temp);
  *temp = NULL;
  return rc;
}

static void release(lc_AtomicFile *af)
{
  if (!live_drop(af->slot)) return; /* a signal is ending the process */
  close(af->live.dir);
  free(af->temp);
  free(af->path);
  free(af);
}

int lc_atomic_open(const char *path, lc_AtomicFile **out, lc_Err *err)
{
  *out = NULL;
  const char *base;
  int dir = -1, fd = -1;
  int rc = open_directory(path, &dir, &base, err);
  if (rc != LC_OK) return rc;
  lc_AtomicFile *af = calloc(1, sizeof *af);
  if (!af || !(af->path = strdup(path))) {
    rc = lc_fail(err, LC_E_NOMEM, "%s: out of memory", path);
    goto fail;
  }
  af->target = af->path + (base - path);
  if ((rc = create_unique(dir, path, base, &fd, &af->temp, &af->live.name, err)) != LC_OK) goto fail;
  if (!(af->f = fdopen(fd, "w+b"))) {
    rc = lc_fail(err, LC_E_NOMEM, "%s: out of memory", path);
    goto fail;
  }
  af->live.dir = dir;
  af->slot = live_add(&af->live);
  *out = af;
  return LC_OK;
fail:
  if (fd >= 0) {
    close(fd);
    unlinkat(dir, af->live.name, 0);
  }
  close(dir);
  if (af) {
    free(af->temp);
    free(af->path);
  }
  free(af);
  return rc;
}

FILE *lc_atomic_stream(const lc_AtomicFile *af) { return af->f; }

const char *lc_atomic_temp_path(const lc_AtomicFile *af) { return af->temp; }

int lc_atomic_commit(lc_AtomicFile *af, lc_Err *err)
{
  int rc = LC_OK;
  /* The error flag: an earlier write failed, though this flush may succeed.
     fsync before the rename: after a crash PATH must not name a file whose
     data never reached the disk. */
  if (ferror(af->f))
    rc = lc_fail(err, LC_E_IO, "%s: write failed", af->temp);
  else if (fflush(af->f) != 0 || fsync(fileno(af->f)) != 0)
    rc = lc_fail(err, LC_E_IO, "%s: write failed: %s", af->temp, strerror(errno));
  if (fclose(af->f) != 0 && rc == LC_OK)
    rc = lc_fail(err, LC_E_IO, "%s: write failed: %s", af->temp, strerror(errno));
  const int dir = af->live.dir;
  if (rc == LC_OK && renameat(dir, af->live.name, dir, af->target) != 0)
    rc = lc_fail(err, LC_E_IO, "%s: cannot rename into place: %s", af->path, strerror(errno));
  /* The new name's directory entry, on the disk too; best effort, as some
     file systems refuse fsync on a directory. */
  if (rc == LC_OK) fsync(dir);
  else unlinkat(dir, af->live.name, 0);
  release(af);
  return rc;
}

void lc_atomic_abort(lc_AtomicFile *af)
{
  if (!af) return;
  fclose(af->f);
  unlinkat(af->live.dir, af->live.name, 0);
  release(af);
}

int lc_atomic_check_not_input(const char *out_path, const char *in_path, lc_Err *err)
{
  struct stat out, in;
  if (strcmp(out_path, in_path) == 0)
    return lc_fail(err, LC_E_USAGE, "%s: the output would replace the input; write it to another file", out_path);
  if (stat(out_path, &out) == 0 && stat(in_path, &in) == 0 && out.st_dev == in.st_dev && out.st_ino == in.st_ino)
    return lc_fail(err, LC_E_USAGE, "%s: the output would replace the input %s (the same file); write it to another file",
                   out_path, in_path);
  return LC_OK;
}
