/* NRRD input: teem's nrrd parses the header (attached or detached, every field
   the format allows), after lodcast's own scan has kept from it what teem cannot
   survive; the voxels are streamed by lc_source_from_stream. */
#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <teem/nrrd.h>

#include "bytestream.h"
#include "source.h"
#include "space.h"

enum {
  MAX_DATA_FILES = 1 << 20,
  /* teem 1.12 copies a line it cannot parse into a message buffer of about
     1,000 bytes (glibc's fortify check aborts on a longer one): lines teem
     parses are held to this length. */
  MAX_PARSED_LINE = 900,
  /* No attached header is this long; the scan stops there. */
  MAX_HEADER_BYTES = 1 << 20,
  /* Data file numbers within +-1e9 keep teem's int loops over them from overflowing. */
  MAX_FILE_NUMBER = 1000000000,
  /* Width digits of the %d in a data file pattern (%03d): the names stay short. */
  MAX_PATTERN_WIDTH_DIGITS = 3,
};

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

/* ---- the scan before teem ----
   teem passes a data file pattern to sprintf as it stands (a %s in it crashes
   the process) and aborts on a long line it cannot parse. So before nrrdLoad
   sees a file, lodcast checks the magic (so that teem's readers of other
   formats never run), every line teem parses (at most MAX_PARSED_LINE bytes;
   comments, "content:" and "key:=value" lines, which teem only stores, may be
   longer) and the data file pattern. */

/* Reads one line of f (without its "\n", "\r\n" or "\r") into line[size];
   returns its full length (more than size - 1 when cut), or -1 at end of file. */
static long read_line(FILE *f, char *line, size_t size, uint64_t *consumed)
{
  long n = 0;
  int c;
  while ((c = getc(f)) != EOF && c != '\n' && c != '\r') {
    if ((size_t)n + 1 < size) line[n] = (char)c;
    n++;
  }
  line[(size_t)n + 1 < size ? (size_t)n : size - 1] = '\0';
  *consumed += (uint64_t)n + (c != EOF);
  if (c == '\r') {
    int next = getc(f);
    if (next == '\n') (*consumed)++;
    else if (next != EOF) ungetc(next, f);
  }
  return c == EOF && n == 0 ? -1 : n;
}

/* Checks a "data file:" value. One with an unescaped '%' is a pattern,
   "FORMAT MIN MAX STEP [DIM]": FORMAT must hold exactly one %d (up to
   MAX_PATTERN_WIDTH_DIGITS width digits, "%%" for a percent sign) and the
   numbers must be within +-MAX_FILE_NUMBER, naming at most MAX_DATA_FILES files.
   Anything else is a file name, or LIST, which teem reads as it is. */
static int check_data_file(const char *path, unsigned lineno, const char *value, lc_Err *err)
{
  size_t format_len = strcspn(value, " \t");
  int conversions = 0, others = 0;
  for (const char *c = value; *c; c++) {
    if (*c != '%') continue;
    if (c[1] == '%') {
      c++;
      continue;
    }
    size_t width = strspn(c + 1, "0123456789");
    if (c[1 + width] == 'd' && width <= MAX_PATTERN_WIDTH_DIGITS && c + 1 + width < value + format_len) {
      conversions++;
      c += 1 + width;
    } else {
      others++;
    }
  }
  if (conversions == 0 && others == 0) return LC_OK;
  if (conversions != 1 || others != 0)
    return lc_fail(err, LC_E_FORMAT, "%s: line %u: data file pattern '%.*s%s' must hold exactly one "
                   "integer conversion (%%d or %%0Nd) and no other '%%' (write %%%% for a percent sign)",
                   path, lineno, format_len > 80 ? 80 : (int)format_len, value, format_len > 80 ? "..." : "");
  long long num[3];
  const char *at = value + format_len;
  for (int k = 0; k < 3; k++) {
    char *end;
    num[k] = strtoll(at, &end, 10);
    if (end == at) return LC_OK; /* teem reports the missing numbers */
    if (num[k] < -MAX_FILE_NUMBER || num[k] > MAX_FILE_NUMBER)
      return lc_fail(err, LC_E_RANGE, "%s: line %u: data file number %lld is outside -%d..%d", path,
                     lineno, num[k], MAX_FILE_NUMBER, MAX_FILE_NUMBER);
    at = end;
  }
  long long span = num[1] - num[0], step = num[2];
  if (step != 0 && span / step >= MAX_DATA_FILES)
    return lc_fail(err, LC_E_RANGE, "%s: line %u: data files %lld..%lld step %lld are more than %d files",
                   path, lineno, num[0], num[1], step, MAX_DATA_FILES);
  return LC_OK;
}

/* The field of a header line as teem sees it: a comment, a field named before
   the first ": " (*value after it), or else a key:=value (nrrdField_unknown when
   none of these). Only the first size - 1 bytes of a longer line are in line; the
   answer for it errs towards a parsed field, whose length is checked. */
static int header_field(const char *line, const char **value)
{
  *value = NULL;
  if (line[0] == '#') return nrrdField_comment;
  const char *colon = strstr(line, ": ");
  if (colon) {
    char name[MAX_PARSED_LINE + 2];
    snprintf(name, sizeof name, "%.*s", (int)(colon - line), line);
    int field = airEnumVal(nrrdField, name);
    if (field != nrrdField_unknown) {
      *value = colon + 2;
      return field;
    }
  }
  return strstr(line, ":=") ? nrrdField_keyvalue : nrrdField_unknown;
}

/* The scan described above: LC_OK, or the first problem in err. */
static int check_header(const char *path, lc_Err *err)
{
  FILE *f = fopen(path, "rb");
  if (!f) return lc_fail(err, LC_E_IO, "%s: cannot open: no such file or unreadable", path);
  char line[MAX_PARSED_LINE + 2];
  uint64_t consumed = 0;
  int rc = LC_OK, in_list = 0;
  long n = read_line(f, line, sizeof line, &consumed);
  /* The whole magic, as teem knows it: on another version line teem fails
     and leaks what it had allocated (found by tests/fuzz/fuzz_nrrd.c). */
  if (n != 8 || strncmp(line, "NRRD000", 7) != 0 || line[7] < '1' || line[7] > '5') {
    rc = lc_fail(err, LC_E_FORMAT, "%s: not a NRRD file (it does not start with NRRD0001..NRRD0005)", path);
    goto done;
  }
  for (unsigned lineno = 2; (n = read_line(f, line, sizeof line, &consumed)) >= 0; lineno++) {
    /* An empty line ends the header, or the file names of a LIST: teem goes on
       parsing fields after those. */
    if (n == 0 && !in_list) break;
    if (n == 0) {
      in_list = 0;
      continue;
    }
    /* teem's messages print its lines with %s past such a byte (a heap
       overflow found by tests/fuzz/fuzz_nrrd.c). */
    if (strlen(line) != ((size_t)n < sizeof line - 1 ? (size_t)n : sizeof line - 1)) {
      rc = lc_fail(err, LC_E_FORMAT, "%s: line %u of the NRRD header holds a NUL byte", path, lineno);
      goto done;
    }
    const char *value;
    int field = in_list ? nrrdField_unknown : header_field(line, &value);
    /* teem only stores these: they may be long. */
    int free_text = field == nrrdField_comment || field == nrrdField_content || field == nrrdField_keyvalue;
    if (n > MAX_PARSED_LINE && !free_text) {
      rc = lc_fail(err, LC_E_FORMAT, "%s: line %u of the NRRD header is %ld bytes long; lodcast reads "
                   "header lines of up to %d bytes (comments, content and key:=value lines may be longer)",
                   path, lineno, n, MAX_PARSED_LINE);
      goto done;
    }
    if (consumed > MAX_HEADER_BYTES) {
      rc = lc_fail(err, LC_E_FORMAT, "%s: the NRRD header does not end (with an empty line) in its first %d "
                   "bytes", path, MAX_HEADER_BYTES);
      goto done;
    }
    if (field == nrrdField_data_file) {
      while (isspace((unsigned char)*value)) value++;
      in_list = strncmp(value, "LIST", 4) == 0;
      rc = check_data_file(path, lineno, value, err);
      if (rc != LC_OK) goto done;
    }
  }
done:
  fclose(f);
  return rc;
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

/* The stream parts of the data: one per data file, or the attached data. On
   failure *out is untouched and nothing is left to free. */
static int collect_parts(const char *path, const NrrdIoState *nio, uint64_t attached_offset,
                         uint64_t total_bytes, lc_StreamPart **out, int *nout, lc_Err *err)
{
  int n = 0, rc = LC_OK;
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
      /* check_header let through only patterns with one %d, numbers within +-1e9. */
      int number = (int)((long long)nio->dataFNMin + (long long)i * nio->dataFNStep);
      int len = snprintf(name, sizeof name, nio->dataFNFormat, number);
      too_long = len < 0 || (size_t)len >= sizeof name || data_path(p->path, sizeof p->path, nio, name);
    } else if (nio->dataFNArr && nio->dataFNArr->len > 0) {
      too_long = data_path(p->path, sizeof p->path, nio, nio->dataFN[i]);
    } else {
      snprintf(p->path, sizeof p->path, "%s", path);
      p->file_offset = attached_offset;
    }
    if (too_long) {
      rc = lc_fail(err, LC_E_RANGE, "%s: data file name %d is too long", path, i + 1);
      goto fail;
    }
    p->bytes = total_bytes / (uint64_t)n;
    p->encoding = gzip ? LC_ENC_DEFLATE : LC_ENC_RAW;
    if (nio->lineSkip > 0) {
      int64_t off = offset_after_lines(p->path, p->file_offset, nio->lineSkip);
      if (off < 0) {
        rc = lc_fail(err, LC_E_TRUNCATED, "%s: cannot skip %u lines", p->path, nio->lineSkip);
        goto fail;
      }
      p->file_offset = (uint64_t)off;
    }
    if (nio->byteSkip == -1) {
      int64_t size = lc_file_size(p->path);
      if (gzip || size < 0 || (uint64_t)size < p->bytes) {
        rc = lc_fail(err, LC_E_FORMAT, "%s: byte skip -1 needs a raw file of at least %llu bytes",
                     p->path, (unsigned long long)p->bytes);
        goto fail;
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
fail: /* every message above is written before parts (which p points into) is freed */
  free(parts);
  return rc;
}

/* The spacing of axis ax: its "spacings" value or the norm of its "space
   directions" vector, checked; 1 when the header gives none. */
static int axis_spacing(const char *path, const Nrrd *nrrd, unsigned ax, double *out, lc_Err *err)
{
  double spacing, vec[NRRD_SPACE_DIM_MAX];
  int kind = nrrdSpacingCalculate(nrrd, ax, &spacing, vec);
  *out = 1.0;
  if (kind != nrrdSpacingStatusScalarNoSpace && kind != nrrdSpacingStatusScalarWithSpace &&
      kind != nrrdSpacingStatusDirection)
    return LC_OK;
  double all[3] = {1.0, 1.0, 1.0};
  all[ax] = spacing;
  int rc = lc_check_spacing(path, kind == nrrdSpacingStatusDirection ? "the norm of the space direction"
                                                                     : "the spacings value", all, err);
  if (rc == LC_OK) *out = spacing;
  return rc;
}

/* "space directions" and "space origin", when every axis has a direction in a
   3D space (a missing origin is 0, as in 3D Slicer). Left-anterior-superior
   (Analyze) becomes RAS by negating x; spaces that are not anatomical keep
   their axes, as unknown. */
static int read_orientation(const char *path, const Nrrd *nrrd, lc_SourceInfo *info, lc_Err *err)
{
  if (nrrd->spaceDim != 3) return LC_OK;
  for (unsigned a = 0; a < 3; a++)
    for (unsigned r = 0; r < 3; r++)
      if (isnan(nrrd->axis[a].spaceDirection[r])) return LC_OK;
  int flip_x = 0;
  switch (nrrd->space) {
  case nrrdSpaceRightAnteriorSuperior: info->space = LC_SPACE_RAS; break;
  case nrrdSpaceLeftPosteriorSuperior: info->space = LC_SPACE_LPS; break;
  case nrrdSpaceLeftAnteriorSuperior: info->space = LC_SPACE_RAS, flip_x = 1; break;
  default: info->space = LC_SPACE_UNKNOWN; break;
  }
  for (unsigned r = 0; r < 3; r++) {
    const double sign = r == 0 && flip_x ? -1.0 : 1.0;
    for (unsigned a = 0; a < 3; a++) info->affine[r][a] = sign * nrrd->axis[a].spaceDirection[r];
    info->origin[r] = isnan(nrrd->spaceOrigin[r]) ? 0.0 : sign * nrrd->spaceOrigin[r];
  }
  int rc = lc_space_check(path, "space directions and space origin", info->affine, info->origin, err);
  if (rc != LC_OK) return rc;
  lc_space_column_norms(info->affine, info->spacing);
  info->oriented = 1;
  return LC_OK;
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
  if (check_header(path, err) != LC_OK) goto done;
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
    if (axis_spacing(path, nrrd, a, &info.spacing[a], err) != LC_OK) goto done;
  }
  if (lc_check_dims(path, dims, err) != LC_OK || read_orientation(path, nrrd, &info, err) != LC_OK) goto done;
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
