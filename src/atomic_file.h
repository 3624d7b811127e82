/* Writing a file all or nothing: the bytes go to PATH.tmp beside it, which
   replaces PATH (flushed, fsync'ed, renamed) only when the writer commits, so
   PATH is always the old file or the whole new one. On any failure, and on an
   abort, PATH.tmp is removed and a file already at PATH is untouched. Names are
   allocated, so a path of any length the system takes works. */
#ifndef LC_ATOMIC_FILE_H
#define LC_ATOMIC_FILE_H

#include <stdio.h>

#include "lodcast.h"

/* A file being written under PATH.tmp; ended by lc_atomic_commit or
   lc_atomic_abort, which free it. */
typedef struct lc_AtomicFile lc_AtomicFile;

/* path followed by suffix (".tmp", ".tmp.data"), malloc'ed; the caller frees
   it. NULL when out of memory. */
char *lc_atomic_name(const char *path, const char *suffix);

/* Creates PATH.tmp (truncating a stale one) for writing and reading back, and
   sets *out. On failure *out is NULL, nothing is created and err says why:
   LC_E_IO naming PATH.tmp, or LC_E_NOMEM. */
int lc_atomic_open(const char *path, lc_AtomicFile **out, lc_Err *err);

/* The stream on PATH.tmp; af keeps it, until commit or abort close it. Writing
   by pwrite on its fileno() is fine too. */
FILE *lc_atomic_stream(const lc_AtomicFile *af);

/* "PATH.tmp", for messages about the writes; valid until commit or abort. */
const char *lc_atomic_temp_path(const lc_AtomicFile *af);

/* Flushes, fsyncs and closes PATH.tmp, then renames it to PATH; frees af
   whatever happens. A stream whose error flag is set (a write to it failed)
   fails too. On failure (LC_E_IO, err naming the file) PATH.tmp is removed and a
   file at PATH is untouched. */
int lc_atomic_commit(lc_AtomicFile *af, lc_Err *err);

/* Closes and removes PATH.tmp and frees af; PATH is untouched. NULL is fine. */
void lc_atomic_abort(lc_AtomicFile *af);

#endif
