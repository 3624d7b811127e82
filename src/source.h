/* Volume sources: every input (file format or generator) opens to an lc_Source
   that hands out z-slices in order, so no reader ever holds the whole volume. */
#ifndef LC_SOURCE_H
#define LC_SOURCE_H

#include <stddef.h>
#include <stdint.h>

#include "bytestream.h"
#include "error.h"
#include "voxel.h"

typedef struct lc_SourceInfo {
  uint32_t dims[3];
  double spacing[3];   /* mm per voxel along x, y, z */
  lc_VoxelType type;   /* type of the voxels read() returns */
  double value_scale;  /* input value = value_scale * voxel + value_offset (NIfTI scl_*) */
  double value_offset;
  char name[1024];     /* the path or generator spec, for messages */
  char format[16];     /* "nrrd", "nifti", "metaimage", "raw", "generator" */
} lc_SourceInfo;

typedef struct lc_SourceOps {
  /* Reads the next nz z-slices (x fastest, host byte order) into dst. */
  int (*read)(void *self, void *dst, uint32_t nz, lc_Err *err);
  /* Starts again at slice 0. */
  int (*rewind)(void *self, lc_Err *err);
  void (*close)(void *self);
} lc_SourceOps;

typedef struct lc_Source {
  lc_SourceInfo info;
  const lc_SourceOps *ops;
  void *self;
  uint32_t next_z; /* first slice the next read returns */
} lc_Source;

/* Options for headerless raw input; used when has_dims is set. */
typedef struct lc_RawOptions {
  int has_dims;
  uint32_t dims[3];
  lc_VoxelType type;
  int big_endian;
  double spacing[3];
  uint64_t offset;
} lc_RawOptions;

/* Opens spec: "gen:..." for a generator; a raw file when raw && raw->has_dims;
   otherwise by extension (.nrrd/.nhdr, .nii/.nii.gz, .mha/.mhd). Sizes are checked
   against overflow, LC_MAX_VOXELS and the files' real sizes before anything is
   allocated. Returns NULL with err naming the file and the problem on failure;
   the caller frees with lc_source_close. */
lc_Source *lc_source_open(const char *spec, const lc_RawOptions *raw, lc_Err *err);

/* Reads the next nz slices into dst (dims[0]*dims[1]*nz voxels of info.type). */
int lc_source_read(lc_Source *s, void *dst, uint32_t nz, lc_Err *err);

/* Starts again at slice 0. */
int lc_source_rewind(lc_Source *s, lc_Err *err);

/* Closes the source; NULL is fine. */
void lc_source_close(lc_Source *s);

/* Bytes of one z-slice. */
size_t lc_source_slice_bytes(const lc_SourceInfo *info);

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
