#include "atomic_file.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

struct lc_AtomicFile {
  FILE *f;
  char *path, *temp;
};

char *lc_atomic_name(const char *path, const char *suffix)
{
  size_t n = strlen(path), m = strlen(suffix);
  char *name = malloc(n + m + 1);
  if (!name) return NULL;
  memcpy(name, path, n);
  memcpy(name + n, suffix, m + 1);
  return name;
}

static void release(lc_AtomicFile *af)
{
  free(af->path);
  free(af->temp);
  free(af);
}

int lc_atomic_open(const char *path, lc_AtomicFile **out, lc_Err *err)
{
  *out = NULL;
  lc_AtomicFile *af = calloc(1, sizeof *af);
  if (!af) return lc_fail(err, LC_E_NOMEM, "%s: out of memory", path);
  int rc = LC_OK;
  af->path = lc_atomic_name(path, "");
  af->temp = lc_atomic_name(path, ".tmp");
  if (!af->path || !af->temp) {
    rc = lc_fail(err, LC_E_NOMEM, "%s: out of memory", path);
    goto fail;
  }
  if (!(af->f = fopen(af->temp, "w+b"))) {
    rc = lc_fail(err, LC_E_IO, "%s: cannot create: %s", af->temp, strerror(errno));
    goto fail; /* nothing of ours to remove */
  }
  *out = af;
  return LC_OK;
fail:
  release(af);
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
  if (rc == LC_OK && rename(af->temp, af->path) != 0)
    rc = lc_fail(err, LC_E_IO, "%s: cannot rename into place: %s", af->path, strerror(errno));
  if (rc != LC_OK) remove(af->temp);
  release(af);
  return rc;
}

void lc_atomic_abort(lc_AtomicFile *af)
{
  if (!af) return;
  fclose(af->f);
  remove(af->temp);
  release(af);
}
