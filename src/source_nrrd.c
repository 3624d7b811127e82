/* NRRD input: teem's nrrd parses the header (attached or detached, every field
   the format allows); the voxels are streamed by lc_source_from_stream. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <teem/nrrd.h>

#include "bytestream.h"
#include "source.h"

enum { MAX_DATA_FILES = 1 << 20 };

static int nrrd_voxel_type(int t, lc_VoxelType *out)
{
  switch (t) {
  case nrrdTypeUChar: *out = LC_U8; return 0;
  case nrrdTypeChar: *out = LC_I8; return 0;
  case nrrdTypeUShort: *out = LC_U16; return 0;
  case nrrdTypeShort: *out = LC_I16; return 0;
  case nrrdTypeUInt: *out = LC_U32; return 0;
  case nrrdTypeInt: *out = LC_I32; return 0;
  case nrrdTypeFloat: *out = LC_F32; return 0;
  default: return -1;
  }
}

/* teem's biff messages are several lines of "[nrrd] function: text"; keep the
   text of the innermost (last) one. */
static void fail_with_biff(const char *path, lc_Err *err)
{
  char *msg = biffGetDone(NRRD);
  char *line = msg ? msg : "unknown error";
  size_t n = strlen(line);
  while (n > 0 && (line[n - 1] == '\n' || line[n - 1] == ' ')) line[--n] = '\0';
  char *last = strrchr(line, '\n');
  if (last) line = last + 1;
  char *text = strstr(line, ": ");
  lc_fail(err, LC_E_FORMAT, "%s: cannot read NRRD: %s", path, text ? text + 2 : line);
  free(msg);
}

/* A data file name in the header is relative to the header's folder; -1 when too long. */
static int data_path(char *out, size_t size, const NrrdIoState *nio, const char *name)
{
  int n = name[0] == '/' || !nio->path || !nio->path[0] ? snprintf(out, size, "%s", name)
                                                         : snprintf(out, size, "%s/%s", nio->path, name);
  return n < 0 || (size_t)n >= size ? -1 : 0;
}

/* Byte offset after skipping `lines` lines of a file; -1 if it has fewer. */
static int64_t offset_after_lines(const char *path, uint64_t start, unsigned lines)
{
  FILE *f = fopen(path, "rb");
  if (!f) return -1;
  int64_t pos = -1;
  if (fseeko(f, (off_t)start, SEEK_SET) == 0) {
    int c = 0;
    for (unsigned k = 0; k < lines && c != EOF;)
      if ((c = fgetc(f)) == '\n') k++;
    if (c != EOF || lines == 0) pos = (int64_t)ftello(f);
  }
  fclose(f);
  return pos;
}

static int collect_parts(const char *path, const NrrdIoState *nio, uint64_t attached_offset,
                         uint64_t total_bytes, lc_StreamPart **out, int *nout, lc_Err *err)
{
  int n = 0;
  if (nio->dataFNFormat) {
    if (nio->dataFNStep == 0) return lc_fail(err, LC_E_FORMAT, "%s: data file step is 0", path);
    long count = ((long)nio->dataFNMax - nio->dataFNMin) / nio->dataFNStep + 1;
    if (count <= 0 || count > MAX_DATA_FILES)
      return lc_fail(err, LC_E_FORMAT, "%s: bad data file range %d..%d step %d", path,
                     nio->dataFNMin, nio->dataFNMax, nio->dataFNStep);
    n = (int)count;
  } else {
    n = nio->dataFNArr && nio->dataFNArr->len > 0 ? (int)nio->dataFNArr->len : 1;
  }
  if (total_bytes % (uint64_t)n != 0)
    return lc_fail(err, LC_E_FORMAT, "%s: %llu data bytes do not split evenly over %d data files",
                   path, (unsigned long long)total_bytes, n);
  lc_StreamPart *parts = calloc((size_t)n, sizeof *parts);
  if (!parts) return lc_fail(err, LC_E_NOMEM, "%s: out of memory", path);
  int gzip = nio->encoding == nrrdEncodingGzip;
  for (int i = 0; i < n; i++) {
    lc_StreamPart *p = &parts[i];
    char name[1024];
    int too_long = 0;
    if (nio->dataFNFormat) {
      int len = snprintf(name, sizeof name, nio->dataFNFormat, nio->dataFNMin + i * nio->dataFNStep);
      too_long = len < 0 || (size_t)len >= sizeof name || data_path(p->path, sizeof p->path, nio, name);
    } else if (nio->dataFNArr && nio->dataFNArr->len > 0) {
      too_long = data_path(p->path, sizeof p->path, nio, nio->dataFN[i]);
    } else {
      snprintf(p->path, sizeof p->path, "%s", path);
      p->file_offset = attached_offset;
    }
    if (too_long) {
      free(parts);
      return lc_fail(err, LC_E_RANGE, "%s: data file name %d is too long", path, i + 1);
    }
    p->bytes = total_bytes / (uint64_t)n;
    p->encoding = gzip ? LC_ENC_DEFLATE : LC_ENC_RAW;
    if (nio->lineSkip > 0) {
      int64_t off = offset_after_lines(p->path, p->file_offset, nio->lineSkip);
      if (off < 0) {
        lc_fail(err, LC_E_TRUNCATED, "%s: cannot skip %u lines", p->path, nio->lineSkip);
        free(parts); /* after the message: p points into parts */
        return LC_E_TRUNCATED;
      }
      p->file_offset = (uint64_t)off;
    }
    if (nio->byteSkip == -1) {
      int64_t size = lc_file_size(p->path);
      if (gzip || size < 0 || (uint64_t)size < p->bytes) {
        lc_fail(err, LC_E_FORMAT, "%s: byte skip -1 needs a raw file of at least %llu bytes", p->path,
                (unsigned long long)p->bytes);
        free(parts); /* after the message: p points into parts */
        return LC_E_FORMAT;
      }
      p->file_offset = (uint64_t)size - p->bytes;
    } else if (nio->byteSkip > 0) {
      if (gzip) p->decoded_skip = (uint64_t)nio->byteSkip;
      else p->file_offset += (uint64_t)nio->byteSkip;
    }
  }
  *out = parts;
  *nout = n;
  return LC_OK;
}

static double axis_spacing(const Nrrd *nrrd, unsigned ax)
{
  double spacing, vec[NRRD_SPACE_DIM_MAX];
  int kind = nrrdSpacingCalculate(nrrd, ax, &spacing, vec);
  if ((kind == nrrdSpacingStatusScalarNoSpace || kind == nrrdSpacingStatusScalarWithSpace ||
       kind == nrrdSpacingStatusDirection) && spacing > 0)
    return spacing;
  return 1.0;
}

lc_Source *lc_source_open_nrrd(const char *path, lc_Err *err)
{
  lc_Source *src = NULL;
  lc_StreamPart *parts = NULL;
  int nparts = 0;
  Nrrd *nrrd = nrrdNew();
  NrrdIoState *nio = nrrdIoStateNew();
  if (!nrrd || !nio) {
    lc_fail(err, LC_E_NOMEM, "%s: out of memory", path);
    goto done;
  }
  if (lc_file_size(path) < 0) {
    lc_fail(err, LC_E_IO, "%s: cannot open: no such file", path);
    goto done;
  }
  nio->skipData = AIR_TRUE;
  nio->keepNrrdDataFileOpen = AIR_TRUE;
  if (nrrdLoad(nrrd, path, nio) != 0) {
    fail_with_biff(path, err);
    goto done;
  }
  lc_SourceInfo info = {.value_scale = 1.0};
  snprintf(info.name, sizeof info.name, "%s", path);
  snprintf(info.format, sizeof info.format, "nrrd");
  if (nrrd->dim != 3) {
    lc_fail(err, LC_E_UNSUPPORTED, "%s: NRRD has dimension %u; lodcast reads scalar 3D volumes",
            path, nrrd->dim);
    goto done;
  }
  if (nrrd_voxel_type(nrrd->type, &info.type) != 0) {
    lc_fail(err, LC_E_UNSUPPORTED, "%s: NRRD type '%s' is not one of u8 i8 u16 i16 u32 i32 f32",
            path, airEnumStr(nrrdType, nrrd->type));
    goto done;
  }
  if (nio->encoding != nrrdEncodingRaw && nio->encoding != nrrdEncodingGzip) {
    lc_fail(err, LC_E_UNSUPPORTED, "%s: NRRD encoding '%s' (lodcast reads raw and gzip)", path,
            nio->encoding->name);
    goto done;
  }
  uint64_t dims[3], voxels;
  for (unsigned a = 0; a < 3; a++) {
    dims[a] = nrrd->axis[a].size;
    info.spacing[a] = axis_spacing(nrrd, a);
  }
  if (lc_check_dims(path, dims, err) != LC_OK) goto done;
  lc_mul3_checked(dims[0], dims[1], dims[2], LC_MAX_VOXELS, &voxels);
  for (unsigned a = 0; a < 3; a++) info.dims[a] = (uint32_t)dims[a];

  uint64_t attached_offset = 0;
  if (nio->dataFile) {
    off_t pos = ftello(nio->dataFile);
    attached_offset = pos > 0 ? (uint64_t)pos : 0;
  }
  if (collect_parts(path, nio, attached_offset, voxels * lc_voxel_size(info.type), &parts,
                    &nparts, err) != LC_OK)
    goto done;
  src = lc_source_from_stream(&info, parts, nparts, nio->endian == airEndianBig, 0, err);
done:
  free(parts);
  if (nio && nio->dataFile) {
    fclose(nio->dataFile);
    nio->dataFile = NULL;
  }
  nrrdIoStateNix(nio);
  nrrdNuke(nrrd);
  return src;
}
