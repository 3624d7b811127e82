/* Reconstructs a whole volume from a brick file at one uniform level and writes
   it as an attached-header NRRD, streaming one row of blocks at a time. */
#ifndef LC_EXPORT_H
#define LC_EXPORT_H

#include "brickfile.h"
#include "error.h"

/* Writes level `level` of b to out_path (NRRD, raw, little-endian, the stored
   type; spacing scaled by 2^level; the quantisation as key/value pairs). The
   file is written under out_path.tmp and renamed (atomic_file.h); on failure
   neither out_path.tmp nor a new out_path is left, and an older out_path is
   untouched. */
int lc_export_nrrd(lc_Brick *b, int level, const char *out_path, lc_Err *err);

#endif
