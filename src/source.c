#include "source.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bytestream.h"

size_t lc_source_slice_bytes(const lc_SourceInfo *info)
{
  return (size_t)info->dims[0] * info->dims[1] * lc_voxel_size(info->type);
}

int lc_check_spacing(const char *path, const char *field, const double spacing[3], lc_Err *err)
{
  for (int a = 0; a < 3; a++)
    if (!(spacing[a] >= LC_SPACING_MIN && spacing[a] <= LC_SPACING_MAX))
      return lc_fail(err, LC_E_RANGE, "%s: %s along %c is %g; it must be a finite number of mm per voxel in "
                     "%g..%g", path, field, "xyz"[a], spacing[a], LC_SPACING_MIN, LC_SPACING_MAX);
  return LC_OK;
}

static int ends_with(const char *s, const char *suffix)
{
  size_t n = strlen(s), m = strlen(suffix);
  return n >= m && strcmp(s + n - m, suffix) == 0;
}

static lc_Source *open_by_kind(const char *spec, const lc_RawOptions *raw, lc_Err *err)
{
  if (strncmp(spec, "gen:", 4) == 0) return lc_source_open_generator(spec, err);
  if (raw && raw->has_dims) return lc_source_open_raw(spec, raw, err);
  if (ends_with(spec, ".nrrd") || ends_with(spec, ".nhdr")) return lc_source_open_nrrd(spec, err);
  if (ends_with(spec, ".nii") || ends_with(spec, ".nii.gz")) return lc_source_open_nifti(spec, err);
  if (ends_with(spec, ".mha") || ends_with(spec, ".mhd")) return lc_source_open_metaimage(spec, err);
  lc_fail(err, LC_E_UNSUPPORTED,
          "%s: unknown input format (expected .nrrd, .nhdr, .nii, .nii.gz, .mha, .mhd, "
          "gen:..., or raw with --dims)", spec);
  return NULL;
}

/* The readers check spacing where they know its header field; this check covers
   every source (raw --spacing, gen:upscale's scaled spacing too), so that no input
   gives a brick file that lc_brick_open would refuse. */
lc_Source *lc_source_open(const char *spec, const lc_RawOptions *raw, lc_Err *err)
{
  lc_Source *s = open_by_kind(spec, raw, err);
  if (s && lc_check_spacing(s->info.name, "spacing", s->info.spacing, err) != LC_OK) {
    lc_source_close(s);
    return NULL;
  }
  return s;
}

int lc_source_read(lc_Source *s, void *dst, uint32_t nz, lc_Err *err)
{
  if (nz > s->info.dims[2] - s->next_z)
    return lc_fail(err, LC_E_USAGE, "%s: read of %u slices past the last slice", s->info.name, nz);
  int rc = s->ops->read(s->self, dst, nz, err);
  if (rc == LC_OK) s->next_z += nz;
  return rc;
}

int lc_source_rewind(lc_Source *s, lc_Err *err)
{
  int rc = s->ops->rewind(s->self, err);
  if (rc == LC_OK) s->next_z = 0;
  return rc;
}

const lc_SourceInfo *lc_source_info(const lc_Source *s) { return &s->info; }

void lc_source_close(lc_Source *s)
{
  if (!s) return;
  if (s->ops) s->ops->close(s->self);
  free(s);
}

/* ---- sources backed by a byte stream ---- */

typedef struct StreamSource {
  lc_ByteStream *stream;
  size_t slice_bytes;
  size_t elem;
  int swap;
} StreamSource;

static int stream_read(void *self, void *dst, uint32_t nz, lc_Err *err)
{
  StreamSource *ss = self;
  size_t n = ss->slice_bytes * nz;
  int rc = lc_bytestream_read(ss->stream, dst, n, err);
  if (rc == LC_OK && ss->swap) lc_swap_bytes(dst, ss->elem, n / ss->elem);
  return rc;
}

static int stream_rewind(void *self, lc_Err *err)
{
  StreamSource *ss = self;
  return lc_bytestream_rewind(ss->stream, err);
}

static void stream_close(void *self)
{
  StreamSource *ss = self;
  if (!ss) return;
  lc_bytestream_close(ss->stream);
  free(ss);
}

static const lc_SourceOps stream_ops = {stream_read, stream_rewind, stream_close};

lc_Source *lc_source_from_stream(const lc_SourceInfo *info, const lc_StreamPart *parts, int nparts,
                                 int big_endian, int allow_trailing, lc_Err *err)
{
  uint64_t dims[3] = {info->dims[0], info->dims[1], info->dims[2]};
  if (lc_check_dims(info->name, dims, err) != LC_OK) return NULL;
  lc_Source *s = calloc(1, sizeof *s);
  StreamSource *ss = calloc(1, sizeof *ss);
  if (!s || !ss) {
    free(s);
    free(ss);
    lc_fail(err, LC_E_NOMEM, "%s: out of memory", info->name);
    return NULL;
  }
  ss->stream = lc_bytestream_open(parts, nparts, allow_trailing, err);
  if (!ss->stream) {
    free(s);
    free(ss);
    return NULL;
  }
  ss->elem = lc_voxel_size(info->type);
  ss->slice_bytes = lc_source_slice_bytes(info);
  ss->swap = big_endian != lc_host_big_endian();
  s->info = *info;
  s->ops = &stream_ops;
  s->self = ss;
  return s;
}

/* ---- headerless raw files ---- */

lc_Source *lc_source_open_raw(const char *path, const lc_RawOptions *raw, lc_Err *err)
{
  lc_SourceInfo info = {.type = raw->type, .value_scale = 1.0};
  snprintf(info.name, sizeof info.name, "%s", path);
  snprintf(info.format, sizeof info.format, "raw");
  if (lc_voxel_size(raw->type) == 0) {
    lc_fail(err, LC_E_UNSUPPORTED, "%s: unknown voxel type", path);
    return NULL;
  }
  uint64_t dims[3] = {raw->dims[0], raw->dims[1], raw->dims[2]}, voxels;
  if (lc_check_dims(path, dims, err) != LC_OK) return NULL;
  lc_mul3_checked(dims[0], dims[1], dims[2], LC_MAX_VOXELS, &voxels);
  for (int a = 0; a < 3; a++) {
    info.dims[a] = raw->dims[a];
    info.spacing[a] = raw->spacing[a];
  }
  lc_StreamPart part = {.file_offset = raw->offset,
                        .bytes = voxels * lc_voxel_size(raw->type),
                        .encoding = LC_ENC_RAW};
  snprintf(part.path, sizeof part.path, "%s", path);
  return lc_source_from_stream(&info, &part, 1, raw->big_endian, 0, err);
}
