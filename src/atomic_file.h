/* Writing a file all or nothing: the bytes go to a temporary file beside PATH,
   named PATH.tmp.XXXXXX (six random characters) and created with O_EXCL, so
   two writers of the same PATH never share one and a planted file or symlink
   is never opened. It replaces PATH (flushed, fsync'ed, renamed in the same
   directory, so atomically) only when the writer commits, so PATH is always the
   old file or a whole new one. On any failure, and on an abort, the temporary
   file is removed and a file already at PATH is untouched. The temporary files
   still open are listed where lc_remove_temp_files (lodcast.h) finds them from
   a signal handler. Names are allocated, and files are reached through their
   directory's descriptor, so any PATH the system takes works. */
#ifndef LC_ATOMIC_FILE_H
#define LC_ATOMIC_FILE_H

#include <stdio.h>

#include "lodcast.h"

/* A file being written under its temporary name; ended by lc_atomic_commit or
   lc_atomic_abort, which free it. */
typedef struct lc_AtomicFile lc_AtomicFile;

/* Creates a new temporary file beside path for writing and reading back, with
   the permissions a new file at path would get (0666 less the umask), and sets
   *out. On failure *out is NULL, nothing is created and err says why: LC_E_IO
   naming the temporary file (or path's directory), or LC_E_NOMEM. */
int lc_atomic_open(const char *path, lc_AtomicFile **out, lc_Err *err);

/* The stream on the temporary file; af keeps it, until commit or abort close
   it. Writing by pwrite on its fileno() is fine too. */
FILE *lc_atomic_stream(const lc_AtomicFile *af);

/* The temporary file's path, for messages about the writes; valid until commit
   or abort. */
const char *lc_atomic_temp_path(const lc_AtomicFile *af);

/* Flushes, fsyncs and closes the temporary file, then renames it to path;
   frees af whatever happens. A stream whose error flag is set (a write to it
   failed) fails too. On failure (LC_E_IO, err naming the file) the temporary
   file is removed and a file at path is untouched. */
int lc_atomic_commit(lc_AtomicFile *af, lc_Err *err);

/* Closes and removes the temporary file and frees af; path is untouched. NULL
   is fine. */
void lc_atomic_abort(lc_AtomicFile *af);

/* LC_OK when out_path may be written while in_path is read: they are neither
   the same string nor, when both exist, the same file (device and inode: a
   hard or symbolic link to the input counts). Else LC_E_USAGE, err naming
   out_path. */
int lc_atomic_check_not_input(const char *out_path, const char *in_path, lc_Err *err);

#endif
