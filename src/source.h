/* Volume sources: every input (file format or generator) opens to an lc_Source
   that hands out z-slices in order, so no reader ever holds the whole volume. */
#ifndef LC_SOURCE_H
#define LC_SOURCE_H

#include <stddef.h>
#include <stdint.h>

#include "bytestream.h"
#include "lodcast.h"
#include "voxel.h"


typedef struct lc_SourceOps {
  /* Reads the next nz z-slices (x fastest, host byte order) into dst. */
  int (*read)(void *self, void *dst, uint32_t nz, lc_Err *err);
  /* Starts again at slice 0. */
  int (*rewind)(void *self, lc_Err *err);
  void (*close)(void *self);
} lc_SourceOps;

struct lc_Source {
  lc_SourceInfo info;
  const lc_SourceOps *ops;
  void *self;
  uint32_t next_z; /* first slice the next read returns */
};



/* Reads the next nz slices into dst (dims[0]*dims[1]*nz voxels of info.type). */
int lc_source_read(lc_Source *s, void *dst, uint32_t nz, lc_Err *err);

/* Starts again at slice 0. */
int lc_source_rewind(lc_Source *s, lc_Err *err);


/* Bytes of one z-slice. */
size_t lc_source_slice_bytes(const lc_SourceInfo *info);

/* Spacing (mm per voxel) every input must have along each axis. The bounds keep
   the volume's extent (up to LC_MAX_AXIS voxels) and its square finite and
   normal in the kernels' float, and a brick file that prep writes always opens. */
#define LC_SPACING_MIN 1e-9
#define LC_SPACING_MAX 1e9

/* Checks that each spacing[a] is finite and in [LC_SPACING_MIN, LC_SPACING_MAX]:
   LC_OK, or LC_E_RANGE with err naming path, field (the header field the values
   came from, e.g. "ElementSpacing"), the axis and the value. */
int lc_check_spacing(const char *path, const char *field, const double spacing[3], lc_Err *err);

/* ---- constructors used by lc_source_open, one per reader module ---- */

/* A source reading the voxels of info from a byte stream; swaps bytes when the
   data's endianness differs from the host's. Takes the parts (copied). */
lc_Source *lc_source_from_stream(const lc_SourceInfo *info, const lc_StreamPart *parts,
                                 int nparts, int big_endian, int allow_trailing, lc_Err *err);

lc_Source *lc_source_open_nrrd(const char *path, lc_Err *err);
lc_Source *lc_source_open_nifti(const char *path, lc_Err *err);
lc_Source *lc_source_open_metaimage(const char *path, lc_Err *err);
lc_Source *lc_source_open_raw(const char *path, const lc_RawOptions *raw, lc_Err *err);
lc_Source *lc_source_open_generator(const char *spec, lc_Err *err);

#endif
