/* MetaImage (.mha with the data attached, .mhd with a separate raw file) input.
   No C library for it is packaged, so the "Key = Value" header is parsed here;
   the voxels are streamed by lc_source_from_stream. */
#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "bytestream.h"
#include "source.h"
#include "space.h"

enum { MAX_HEADER_LINES = 256, LINE_MAX_LEN = 4096 };

typedef struct MetaHeader {
  int ndims, channels, binary, msb, compressed, have_dims, have_type, have_data_file;
  int have_matrix, have_offset, have_orientation;
  uint64_t dims[3];
  double spacing[3];
  double matrix[9];  /* TransformMatrix: axis x's direction, then y's, then z's (ITK's columns) */
  double offset[3];  /* Offset: the centre of voxel (0, 0, 0) */
  long header_size;
  lc_VoxelType type;
  char data_file[1024];
} MetaHeader;

static int meta_voxel_type(const char *name, lc_VoxelType *out)
{
  static const struct { const char *name; lc_VoxelType type; } types[] = {
    {"MET_UCHAR", LC_U8}, {"MET_CHAR", LC_I8}, {"MET_USHORT", LC_U16}, {"MET_SHORT", LC_I16},
    {"MET_UINT", LC_U32}, {"MET_INT", LC_I32}, {"MET_FLOAT", LC_F32},
  };
  for (size_t i = 0; i < sizeof types / sizeof types[0]; i++)
    if (strcmp(name, types[i].name) == 0) {
      *out = types[i].type;
      return 0;
    }
  return -1;
}

static int is_true(const char *v) { return strcasecmp(v, "true") == 0 || strcmp(v, "1") == 0; }

static char *trim(char *s)
{
  while (isspace((unsigned char)*s)) s++;
  size_t n = strlen(s);
  while (n > 0 && isspace((unsigned char)s[n - 1])) s[--n] = '\0';
  return s;
}

/* Parses up to max numbers; returns how many were read. */
static int parse_up_to(const char *v, double *out, int max)
{
  int n = 0;
  char *end;
  while (n < max) {
    double d = strtod(v, &end);
    if (end == v) break;
    out[n++] = d;
    v = end;
  }
  return n;
}

static int parse_numbers(const char *v, double out[3]) { return parse_up_to(v, out, 3); }

static int parse_field(const char *path, MetaHeader *h, const char *key, char *value, lc_Err *err)
{
  double nums[3];
  if (strcasecmp(key, "NDims") == 0) {
    h->ndims = atoi(value);
  } else if (strcasecmp(key, "DimSize") == 0) {
    int n = parse_numbers(value, nums);
    if (n != 3) return lc_fail(err, LC_E_UNSUPPORTED, "%s: DimSize has %d values; lodcast reads 3D volumes", path, n);
    for (int a = 0; a < 3; a++) {
      if (nums[a] < 1 || nums[a] > (double)LC_MAX_AXIS || nums[a] != (double)(uint64_t)nums[a])
        return lc_fail(err, LC_E_RANGE, "%s: DimSize value '%g' is not a size in 1..%u", path, nums[a], LC_MAX_AXIS);
      h->dims[a] = (uint64_t)nums[a];
    }
    h->have_dims = 1;
  } else if (strcasecmp(key, "ElementSpacing") == 0) {
    if (parse_numbers(value, nums) != 3) return lc_fail(err, LC_E_FORMAT, "%s: ElementSpacing needs 3 values", path);
    int rc = lc_check_spacing(path, "ElementSpacing", nums, err);
    if (rc != LC_OK) return rc;
    memcpy(h->spacing, nums, sizeof nums);
  } else if (strcasecmp(key, "TransformMatrix") == 0 || strcasecmp(key, "Rotation") == 0 ||
             strcasecmp(key, "Orientation") == 0) {
    if (parse_up_to(value, h->matrix, 9) != 9) return lc_fail(err, LC_E_FORMAT, "%s: %s needs 9 values", path, key);
    h->have_matrix = 1;
  } else if (strcasecmp(key, "Offset") == 0 || strcasecmp(key, "Position") == 0 || strcasecmp(key, "Origin") == 0) {
    if (parse_numbers(value, h->offset) != 3) return lc_fail(err, LC_E_FORMAT, "%s: %s needs 3 values", path, key);
    h->have_offset = 1;
  } else if (strcasecmp(key, "AnatomicalOrientation") == 0) {
    h->have_orientation = 1;
  } else if (strcasecmp(key, "ElementType") == 0) {
    if (meta_voxel_type(value, &h->type) != 0)
      return lc_fail(err, LC_E_UNSUPPORTED, "%s: ElementType '%s' is not one of MET_UCHAR MET_CHAR "
                     "MET_USHORT MET_SHORT MET_UINT MET_INT MET_FLOAT", path, value);
    h->have_type = 1;
  } else if (strcasecmp(key, "ElementNumberOfChannels") == 0) {
    h->channels = atoi(value);
  } else if (strcasecmp(key, "BinaryData") == 0) {
    h->binary = is_true(value);
  } else if (strcasecmp(key, "BinaryDataByteOrderMSB") == 0 || strcasecmp(key, "ElementByteOrderMSB") == 0) {
    h->msb = is_true(value);
  } else if (strcasecmp(key, "CompressedData") == 0) {
    h->compressed = is_true(value);
  } else if (strcasecmp(key, "HeaderSize") == 0) {
    h->header_size = atol(value);
  } else if (strcasecmp(key, "ElementDataFile") == 0) {
    snprintf(h->data_file, sizeof h->data_file, "%s", value);
    h->have_data_file = 1;
  }
  return LC_OK;
}

/* Reads the header up to ElementDataFile; *data_start is the byte after that line. */
static int read_header(const char *path, MetaHeader *h, uint64_t *data_start, lc_Err *err)
{
  FILE *f = fopen(path, "rb");
  if (!f) return lc_fail(err, LC_E_IO, "%s: cannot open: no such file or unreadable", path);
  char line[LINE_MAX_LEN];
  int rc = LC_OK;
  for (int n = 0; n < MAX_HEADER_LINES && !h->have_data_file; n++) {
    if (!fgets(line, sizeof line, f)) {
      rc = lc_fail(err, LC_E_FORMAT, "%s: MetaImage header ends without ElementDataFile", path);
      goto done;
    }
    char *eq = strchr(line, '=');
    if (!eq) {
      rc = lc_fail(err, LC_E_FORMAT, "%s: line %d of the MetaImage header is not 'Key = Value'", path, n + 1);
      goto done;
    }
    *eq = '\0';
    rc = parse_field(path, h, trim(line), trim(eq + 1), err);
    if (rc != LC_OK) goto done;
  }
  if (!h->have_data_file) {
    rc = lc_fail(err, LC_E_FORMAT, "%s: no ElementDataFile in the first %d header lines", path, MAX_HEADER_LINES);
    goto done;
  }
  *data_start = (uint64_t)ftello(f);
done:
  fclose(f);
  return rc;
}

/* ITK's world is LPS: a header with a TransformMatrix, an Offset or an
   AnatomicalOrientation is placed there (directions made unit and scaled by
   ElementSpacing, as ITK reads them); one without them is left in lodcast's
   own frame. */
static int read_orientation(const char *path, const MetaHeader *h, lc_SourceInfo *info, lc_Err *err)
{
  if (!h->have_matrix && !h->have_offset && !h->have_orientation) return LC_OK;
  for (int a = 0; a < 3; a++) {
    const double *d = h->have_matrix ? h->matrix + 3 * a : (const double[3]){a == 0, a == 1, a == 2};
    double n = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    if (!(n > 0) || !isfinite(n))
      return lc_fail(err, LC_E_FORMAT, "%s: TransformMatrix: direction of axis %c is zero or not finite", path,
                     "xyz"[a]);
    for (int r = 0; r < 3; r++) info->affine[r][a] = d[r] / n * h->spacing[a];
    info->origin[a] = h->have_offset ? h->offset[a] : 0.0;
  }
  int rc = lc_space_check(path, "TransformMatrix and Offset", info->affine, info->origin, err);
  if (rc != LC_OK) return rc;
  info->space = LC_SPACE_LPS;
  info->oriented = 1;
  return LC_OK;
}

/* The data file name is relative to the header's folder; -1 when too long. */
static int data_file_path(char *out, size_t size, const char *header_path, const char *name)
{
  const char *slash = strrchr(header_path, '/');
  int n = name[0] == '/' || !slash
              ? snprintf(out, size, "%s", name)
              : snprintf(out, size, "%.*s/%s", (int)(slash - header_path), header_path, name);
  return n < 0 || (size_t)n >= size ? -1 : 0;
}

lc_Source *lc_source_open_metaimage(const char *path, lc_Err *err)
{
  MetaHeader h = {.ndims = 0, .channels = 1, .binary = 1, .spacing = {1, 1, 1}};
  uint64_t data_start = 0, voxels;
  if (read_header(path, &h, &data_start, err) != LC_OK) return NULL;
  if (h.ndims != 3 || !h.have_dims) {
    lc_fail(err, LC_E_UNSUPPORTED, "%s: NDims = %d; lodcast reads 3D volumes", path, h.ndims);
    return NULL;
  }
  if (!h.have_type) {
    lc_fail(err, LC_E_FORMAT, "%s: no ElementType in the MetaImage header", path);
    return NULL;
  }
  if (h.channels != 1 || !h.binary) {
    lc_fail(err, LC_E_UNSUPPORTED, "%s: only binary single-channel MetaImage data is read", path);
    return NULL;
  }
  if (lc_check_dims(path, h.dims, err) != LC_OK) return NULL;
  lc_mul3_checked(h.dims[0], h.dims[1], h.dims[2], LC_MAX_VOXELS, &voxels);

  lc_SourceInfo info = {.type = h.type, .value_scale = 1.0};
  snprintf(info.name, sizeof info.name, "%s", path);
  snprintf(info.format, sizeof info.format, "metaimage");
  for (int a = 0; a < 3; a++) {
    info.dims[a] = (uint32_t)h.dims[a];
    info.spacing[a] = h.spacing[a];
  }
  if (read_orientation(path, &h, &info, err) != LC_OK) return NULL;
  lc_StreamPart part = {.bytes = voxels * lc_voxel_size(h.type),
                        .encoding = h.compressed ? LC_ENC_DEFLATE : LC_ENC_RAW};
  if (strcmp(h.data_file, "LOCAL") == 0) {
    snprintf(part.path, sizeof part.path, "%s", path);
    part.file_offset = data_start;
  } else if (strcasecmp(h.data_file, "LIST") == 0 || strchr(h.data_file, '%') || strchr(h.data_file, ' ')) {
    lc_fail(err, LC_E_UNSUPPORTED, "%s: ElementDataFile '%s': lists and file patterns are not "
            "read; convert to a single data file", path, h.data_file);
    return NULL;
  } else {
    if (data_file_path(part.path, sizeof part.path, path, h.data_file) != 0) {
      lc_fail(err, LC_E_RANGE, "%s: ElementDataFile name is too long", path);
      return NULL;
    }
    if (h.header_size > 0) part.file_offset = (uint64_t)h.header_size;
    if (h.header_size == -1 && !h.compressed) {
      int64_t size = lc_file_size(part.path);
      if (size >= 0 && (uint64_t)size >= part.bytes) part.file_offset = (uint64_t)size - part.bytes;
    }
  }
  return lc_source_from_stream(&info, &part, 1, h.msb, 0, err);
}
