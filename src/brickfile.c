#include "brickfile.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <zlib.h>
#include <zstd.h>

#include "bytestream.h"
#include "space.h"
#include "zorder.h"

struct lc_Brick {
  lc_BrickHeader h;
  lc_BlockMeta *blocks;             /* nblocks, in file (Z-) order */
  uint32_t *hist;                   /* nblocks * bins counts */
  uint32_t *entry_of;               /* row-major grid index -> table entry */
  uint64_t id;
  char *path;
  int fd;                           /* read only with pread, so threads share it */
  atomic_int refs;                  /* the opener's, and one per lc_brick_retain */
};

struct lc_BrickReader {
  ZSTD_DCtx *dctx;
  uint8_t *frame;
  size_t capacity;
};

/* ---- little-endian fields ---- */

static void put_u32(uint8_t *p, uint32_t v)
{
  for (int i = 0; i < 4; i++) p[i] = (uint8_t)(v >> (8 * i));
}
static void put_u64(uint8_t *p, uint64_t v)
{
  for (int i = 0; i < 8; i++) p[i] = (uint8_t)(v >> (8 * i));
}
static void put_f64(uint8_t *p, double d)
{
  uint64_t v;
  memcpy(&v, &d, 8);
  put_u64(p, v);
}
static void put_f32(uint8_t *p, float f)
{
  uint32_t v;
  memcpy(&v, &f, 4);
  put_u32(p, v);
}
static uint32_t get_u32(const uint8_t *p)
{
  return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}
static uint64_t get_u64(const uint8_t *p) { return get_u32(p) | (uint64_t)get_u32(p + 4) << 32; }
static double get_f64(const uint8_t *p)
{
  uint64_t v = get_u64(p);
  double d;
  memcpy(&d, &v, 8);
  return d;
}
static float get_f32(const uint8_t *p)
{
  uint32_t v = get_u32(p);
  float f;
  memcpy(&f, &v, 4);
  return f;
}

enum {
  HEADER_CRC_AT = LC_BRICK_HEADER_BYTES - 4, V1_HEADER_CRC_AT = LC_BRICK_V1_HEADER_BYTES - 4,
  AFFINE_AT = 256, ORIGIN_AT = 328, SPACE_AT = 352, ENTRY_FIXED = 24, ENTRY_PER_LEVEL = 16
};

uint64_t lc_brick_entry_bytes(uint32_t levels, uint32_t bins)
{
  return ENTRY_FIXED + (uint64_t)levels * ENTRY_PER_LEVEL + (uint64_t)bins * 4;
}

void lc_brick_encode_header(const lc_BrickHeader *h, uint32_t table_crc, uint8_t *buf)
{
  memset(buf, 0, LC_BRICK_HEADER_BYTES);
  memcpy(buf, LC_BRICK_MAGIC, 8);
  put_u32(buf + 8, LC_BRICK_VERSION);
  put_u32(buf + 12, LC_BRICK_HEADER_BYTES);
  for (int a = 0; a < 3; a++) {
    put_u32(buf + 16 + 4 * a, h->dims[a]);
    put_u32(buf + 48 + 4 * a, h->grid[a]);
    put_f64(buf + 64 + 8 * a, h->spacing[a]);
  }
  put_u32(buf + 28, (uint32_t)h->input_type);
  put_u32(buf + 32, (uint32_t)h->stored_type);
  put_u32(buf + 36, h->block);
  put_u32(buf + 40, h->levels);
  put_u32(buf + 44, h->bins);
  put_u32(buf + 60, h->nblocks);
  put_f64(buf + 88, h->value_min);
  put_f64(buf + 96, h->value_max);
  put_f64(buf + 104, h->quant_offset);
  put_f64(buf + 112, h->quant_scale);
  put_u32(buf + 120, h->stored_min);
  put_u32(buf + 124, h->stored_max);
  put_u64(buf + 128, h->table_offset);
  put_u64(buf + 136, h->table_bytes);
  put_u64(buf + 144, h->data_offset);
  put_u64(buf + 152, h->data_bytes);
  put_u64(buf + 160, h->input_bytes);
  put_u32(buf + 168, table_crc);
  if (h->range.kind != LC_RANGE_ALL) { /* else all zero, as before --range existed */
    put_u32(buf + 172, (uint32_t)h->range.kind);
    put_f64(buf + 176, h->range.lo);
    put_f64(buf + 184, h->range.hi);
    put_f64(buf + 192, h->clamp_lo);
    put_f64(buf + 200, h->clamp_hi);
    put_f64(buf + 208, h->input_min);
    put_f64(buf + 216, h->input_max);
    put_u64(buf + 224, h->clamped_below);
    put_u64(buf + 232, h->clamped_above);
  }
  for (int r = 0; r < 3; r++) {
    for (int c = 0; c < 3; c++) put_f64(buf + AFFINE_AT + 8 * (3 * r + c), h->affine[r][c]);
    put_f64(buf + ORIGIN_AT + 8 * r, h->origin[r]);
  }
  put_u32(buf + SPACE_AT, (uint32_t)h->space);
  put_u32(buf + HEADER_CRC_AT, (uint32_t)crc32(0, buf, HEADER_CRC_AT));
}

/* Version 2's affine, origin and space; a version 1 file is axis-aligned with
   its box's corner at 0, in no named space. */
static void decode_orientation(const uint8_t *buf, lc_BrickHeader *h)
{
  if (h->version == 1) {
    lc_space_default(h->spacing, h->affine, h->origin);
    h->space = LC_SPACE_UNKNOWN;
    return;
  }
  for (int r = 0; r < 3; r++) {
    for (int c = 0; c < 3; c++) h->affine[r][c] = get_f64(buf + AFFINE_AT + 8 * (3 * r + c));
    h->origin[r] = get_f64(buf + ORIGIN_AT + 8 * r);
  }
  h->space = (lc_AnatomicalSpace)get_u32(buf + SPACE_AT);
}

/* The affine: valid (lc_space_check), its columns' norms the spacing, a known space. */
static int check_orientation(const char *path, const lc_BrickHeader *h, lc_Err *err)
{
  int rc = lc_space_check(path, "affine in header", h->affine, h->origin, err);
  if (rc != LC_OK) return rc;
  double norms[3];
  lc_space_column_norms(h->affine, norms);
  for (int a = 0; a < 3; a++)
    if (!(fabs(norms[a] - h->spacing[a]) <= 1e-9 * h->spacing[a]))
      return lc_fail(err, LC_E_FORMAT, "%s: affine in header: axis %c's step is %.17g mm, its spacing %.17g", path,
                     "xyz"[a], norms[a], h->spacing[a]);
  if (h->space != LC_SPACE_UNKNOWN && h->space != LC_SPACE_RAS && h->space != LC_SPACE_LPS)
    return lc_fail(err, LC_E_FORMAT, "%s: unknown anatomical space %u in header", path, (unsigned)h->space);
  return LC_OK;
}

static void decode_header(const uint8_t *buf, lc_BrickHeader *h, uint32_t *table_crc)
{
  for (int a = 0; a < 3; a++) {
    h->dims[a] = get_u32(buf + 16 + 4 * a);
    h->grid[a] = get_u32(buf + 48 + 4 * a);
    h->spacing[a] = get_f64(buf + 64 + 8 * a);
  }
  h->input_type = (lc_VoxelType)get_u32(buf + 28);
  h->stored_type = (lc_VoxelType)get_u32(buf + 32);
  h->block = get_u32(buf + 36);
  h->levels = get_u32(buf + 40);
  h->bins = get_u32(buf + 44);
  h->nblocks = get_u32(buf + 60);
  h->value_min = get_f64(buf + 88);
  h->value_max = get_f64(buf + 96);
  h->quant_offset = get_f64(buf + 104);
  h->quant_scale = get_f64(buf + 112);
  h->stored_min = get_u32(buf + 120);
  h->stored_max = get_u32(buf + 124);
  h->table_offset = get_u64(buf + 128);
  h->table_bytes = get_u64(buf + 136);
  h->data_offset = get_u64(buf + 144);
  h->data_bytes = get_u64(buf + 152);
  h->input_bytes = get_u64(buf + 160);
  *table_crc = get_u32(buf + 168);
  h->range.kind = (lc_RangeKind)get_u32(buf + 172);
  h->range.lo = get_f64(buf + 176);
  h->range.hi = get_f64(buf + 184);
  h->clamp_lo = get_f64(buf + 192);
  h->clamp_hi = get_f64(buf + 200);
  h->input_min = get_f64(buf + 208);
  h->input_max = get_f64(buf + 216);
  h->clamped_below = get_u64(buf + 224);
  h->clamped_above = get_u64(buf + 232);
  if (h->range.kind == LC_RANGE_ALL) { /* a file without --range: the clamp is the whole range */
    h->clamp_lo = h->input_min = h->value_min;
    h->clamp_hi = h->input_max = h->value_max;
  }
}

/* The --range fields (zero in files written without it, and in files from
   before it): a known kind, finite ends in order, a clamp that holds the
   stored range within the input's, and counts within the voxels. */
static int check_range(const char *path, const lc_BrickHeader *h, lc_Err *err)
{
  if (h->range.kind == LC_RANGE_ALL) return LC_OK;
  const uint64_t voxels = (uint64_t)h->dims[0] * h->dims[1] * h->dims[2];
  const int known = h->range.kind == LC_RANGE_VALUES || h->range.kind == LC_RANGE_PERCENTILES;
  if (!known || !isfinite(h->range.lo) || !isfinite(h->range.hi) || !(h->range.lo < h->range.hi) ||
      !(h->clamp_lo <= h->clamp_hi) || !(h->input_min <= h->input_max) || !isfinite(h->input_min) ||
      !isfinite(h->input_max) || h->clamped_below > voxels || h->clamped_above > voxels - h->clamped_below)
    return lc_fail(err, LC_E_FORMAT, "%s: value clamp (--range) in header is invalid", path);
  return LC_OK;
}

void lc_brick_encode_entry(const lc_BrickHeader *h, const lc_BlockMeta *m, const uint32_t *hist,
                           uint8_t *buf)
{
  for (int a = 0; a < 3; a++) put_u32(buf + 4 * a, m->pos[a]);
  put_u32(buf + 12, m->min);
  put_u32(buf + 16, m->max);
  put_f32(buf + 20, m->mean);
  uint8_t *p = buf + ENTRY_FIXED;
  for (uint32_t k = 0; k < h->levels; k++, p += ENTRY_PER_LEVEL) {
    put_u64(p, m->offset[k]);
    put_u32(p + 8, m->csize[k]);
    put_f32(p + 12, m->rms[k]);
  }
  for (uint32_t i = 0; i < h->bins; i++) put_u32(p + 4 * i, hist[i]);
}

void lc_brick_decode_entry(const lc_BrickHeader *h, const uint8_t *buf, lc_BlockMeta *m, uint32_t *hist)
{
  memset(m, 0, sizeof *m);
  for (int a = 0; a < 3; a++) m->pos[a] = get_u32(buf + 4 * a);
  m->min = get_u32(buf + 12);
  m->max = get_u32(buf + 16);
  m->mean = get_f32(buf + 20);
  const uint8_t *p = buf + ENTRY_FIXED;
  for (uint32_t k = 0; k < h->levels; k++, p += ENTRY_PER_LEVEL) {
    m->offset[k] = get_u64(p);
    m->csize[k] = get_u32(p + 8);
    m->rms[k] = get_f32(p + 12);
  }
  for (uint32_t i = 0; i < h->bins; i++) hist[i] = get_u32(p + 4 * i);
}

uint64_t lc_brick_level_bytes(const lc_BrickHeader *h, int level)
{
  return (uint64_t)lc_level_cells(h->block, level) * lc_voxel_size(h->stored_type);
}

void lc_brick_block_extent(const lc_BrickHeader *h, const uint32_t pos[3], uint32_t ext[3])
{
  for (int a = 0; a < 3; a++) {
    uint32_t start = pos[a] * h->block;
    ext[a] = h->dims[a] - start < h->block ? h->dims[a] - start : h->block;
  }
}

void lc_brick_level_dims(const lc_BrickHeader *h, int level, uint32_t out[3])
{
  for (int a = 0; a < 3; a++) out[a] = (h->dims[a] + (1u << level) - 1) >> level;
}

static double stored_range(const lc_BrickHeader *h) { return (double)h->stored_max - h->stored_min; }

double lc_brick_normalise_delta(const lc_BrickHeader *h, double delta)
{
  const double range = stored_range(h);
  return range > 0 ? delta / range : 0.0;
}

double lc_brick_normalise(const lc_BrickHeader *h, double stored)
{
  return lc_brick_normalise_delta(h, stored - h->stored_min);
}

void lc_brick_normalise_coeffs(const lc_BrickHeader *h, double *scale, double *bias)
{
  const double range = stored_range(h);
  *scale = range > 0 ? 1.0 / range : 0.0;
  *bias = range > 0 ? -(double)h->stored_min / range : 0.0;
}

/* ---- validation ---- */

static int check_header(const char *path, const lc_BrickHeader *h, uint64_t file_size, lc_Err *err)
{
  if (!lc_block_size_valid(h->block) || h->levels != (uint32_t)lc_levels_for_block(h->block))
    return lc_fail(err, LC_E_FORMAT, "%s: block size %u with %u levels is invalid", path, h->block, h->levels);
  if (h->bins < LC_MIN_BINS || h->bins > LC_MAX_BINS)
    return lc_fail(err, LC_E_FORMAT, "%s: %u histogram bins is outside %d..%d", path, h->bins,
                   LC_MIN_BINS, LC_MAX_BINS);
  if ((h->stored_type != LC_U8 && h->stored_type != LC_U16) || lc_voxel_size(h->input_type) == 0)
    return lc_fail(err, LC_E_FORMAT, "%s: unknown voxel type in header", path);
  uint64_t dims[3] = {h->dims[0], h->dims[1], h->dims[2]};
  int rc = lc_check_dims(path, dims, err);
  if (rc != LC_OK) return rc;
  uint64_t nblocks;
  for (int a = 0; a < 3; a++) {
    if (h->grid[a] != (h->dims[a] + h->block - 1) / h->block)
      return lc_fail(err, LC_E_FORMAT, "%s: block grid %u along %c does not match %u voxels of block %u",
                     path, h->grid[a], "xyz"[a], h->dims[a], h->block);
    if (!(h->spacing[a] > 0) || !isfinite(h->spacing[a]))
      return lc_fail(err, LC_E_FORMAT, "%s: spacing along %c is not positive", path, "xyz"[a]);
  }
  if (lc_mul3_checked(h->grid[0], h->grid[1], h->grid[2], UINT32_MAX, &nblocks) != 0 || nblocks != h->nblocks)
    return lc_fail(err, LC_E_FORMAT, "%s: block count %u does not match the grid", path, h->nblocks);
  uint32_t maxcode = h->stored_type == LC_U8 ? 255 : 65535;
  if (h->stored_min > h->stored_max || h->stored_max > maxcode || !isfinite(h->quant_scale) ||
      !(h->quant_scale > 0) || !isfinite(h->quant_offset) || !(h->value_min <= h->value_max))
    return lc_fail(err, LC_E_FORMAT, "%s: value range or quantisation in header is invalid", path);
  uint64_t entry = lc_brick_entry_bytes(h->levels, h->bins);
  const uint32_t header_bytes = h->version == 1 ? LC_BRICK_V1_HEADER_BYTES : LC_BRICK_HEADER_BYTES;
  if (h->table_offset != header_bytes || h->table_bytes != entry * nblocks ||
      h->data_offset != h->table_offset + h->table_bytes)
    return lc_fail(err, LC_E_FORMAT, "%s: block table size or offsets are inconsistent", path);
  if (h->data_offset > file_size || h->data_bytes != file_size - h->data_offset)
    return lc_fail(err, LC_E_TRUNCATED, "%s: truncated or padded: file is %llu bytes, its header announces %llu", path,
                   (unsigned long long)file_size, (unsigned long long)(h->data_offset + h->data_bytes));
  return LC_OK;
}

static int check_table(lc_Brick *b, const uint32_t *order, lc_Err *err)
{
  const lc_BrickHeader *h = &b->h;
  for (uint32_t i = 0; i < h->nblocks; i++) {
    const lc_BlockMeta *m = &b->blocks[i];
    uint32_t expect = order[i];
    uint32_t got = m->pos[0] + h->grid[0] * (m->pos[1] + h->grid[1] * m->pos[2]);
    if (m->pos[0] >= h->grid[0] || m->pos[1] >= h->grid[1] || m->pos[2] >= h->grid[2] || got != expect)
      return lc_fail(err, LC_E_FORMAT, "%s: block table entry %u is out of Z-order", b->path, i);
    if (m->min > m->max || m->max > h->stored_max || m->min < h->stored_min)
      return lc_fail(err, LC_E_FORMAT, "%s: block %u has an invalid value range", b->path, i);
    for (uint32_t k = 0; k < h->levels; k++) {
      uint64_t bound = ZSTD_compressBound((size_t)lc_brick_level_bytes(h, (int)k));
      if (m->csize[k] == 0 || m->csize[k] > bound || m->offset[k] > h->data_bytes ||
          m->csize[k] > h->data_bytes - m->offset[k])
        return lc_fail(err, LC_E_FORMAT, "%s: block %u level %u frame lies outside the data", b->path, i, k);
    }
    b->entry_of[expect] = i;
  }
  return LC_OK;
}

/* Process-wide source of lc_Brick ids (a counter, not configuration). */
static atomic_uint_fast64_t next_brick_id = 1;

/* Frees everything of b (a handle that failed to open, or the last reference). */
static void destroy(lc_Brick *b)
{
  if (b->fd >= 0) close(b->fd);
  free(b->blocks);
  free(b->hist);
  free(b->entry_of);
  free(b->path);
  free(b);
}

/* Reads exactly n bytes at offset; 0 on success, -1 on an error or a short file. */
static int pread_all(int fd, void *dst, size_t n, uint64_t offset)
{
  uint8_t *p = dst;
  while (n > 0) {
    ssize_t got = pread(fd, p, n, (off_t)offset);
    if (got < 0 && errno == EINTR) continue;
    if (got <= 0) return -1;
    p += got, n -= (size_t)got, offset += (uint64_t)got;
  }
  return 0;
}

lc_Brick *lc_brick_open(const char *path, lc_Err *err)
{
  uint8_t head[LC_BRICK_HEADER_BYTES];
  uint8_t *table = NULL;
  uint32_t *order = NULL, table_crc;
  lc_Brick *b = calloc(1, sizeof *b);
  if (b) b->fd = -1;
  if (!b || !(b->path = strdup(path))) {
    lc_fail(err, LC_E_NOMEM, "%s: out of memory", path);
    goto fail;
  }
  int64_t size = lc_file_size(path);
  b->fd = open(path, O_RDONLY | O_CLOEXEC);
  if (size < 0 || b->fd < 0) {
    lc_fail(err, LC_E_IO, "%s: cannot open: %s", path, strerror(errno));
    goto fail;
  }
  if (pread_all(b->fd, head, LC_BRICK_V1_HEADER_BYTES, 0) != 0) {
    lc_fail(err, LC_E_TRUNCATED, "%s: shorter than a brick file header", path);
    goto fail;
  }
  if (memcmp(head, LC_BRICK_MAGIC, 8) != 0) {
    lc_fail(err, LC_E_FORMAT, "%s: not a lodcast brick file (bad magic)", path);
    goto fail;
  }
  const uint32_t version = get_u32(head + 8);
  const uint32_t crc_at = version == 1 ? V1_HEADER_CRC_AT : HEADER_CRC_AT;
  if ((version != 1 && version != LC_BRICK_VERSION) ||
      get_u32(head + 12) != (version == 1 ? LC_BRICK_V1_HEADER_BYTES : LC_BRICK_HEADER_BYTES)) {
    lc_fail(err, LC_E_UNSUPPORTED, "%s: brick file version %u with a %u-byte header (this lodcast reads versions 1 "
            "and %u)", path, version, get_u32(head + 12), LC_BRICK_VERSION);
    goto fail;
  }
  if (version != 1 && pread_all(b->fd, head + LC_BRICK_V1_HEADER_BYTES, sizeof head - LC_BRICK_V1_HEADER_BYTES,
                                LC_BRICK_V1_HEADER_BYTES) != 0) {
    lc_fail(err, LC_E_TRUNCATED, "%s: shorter than a brick file header", path);
    goto fail;
  }
  if (get_u32(head + crc_at) != (uint32_t)crc32(0, head, crc_at)) {
    lc_fail(err, LC_E_CORRUPT, "%s: header checksum mismatch", path);
    goto fail;
  }
  decode_header(head, &b->h, &table_crc);
  b->h.version = version;
  decode_orientation(head, &b->h);
  if (check_header(path, &b->h, (uint64_t)size, err) != LC_OK || check_range(path, &b->h, err) != LC_OK ||
      check_orientation(path, &b->h, err) != LC_OK)
    goto fail;

  const lc_BrickHeader *h = &b->h;
  uint64_t entry = lc_brick_entry_bytes(h->levels, h->bins);
  table = malloc((size_t)h->table_bytes);
  b->blocks = malloc(sizeof *b->blocks * h->nblocks);
  b->hist = malloc(sizeof *b->hist * (size_t)h->nblocks * h->bins);
  b->entry_of = malloc(sizeof *b->entry_of * h->nblocks);
  order = malloc(sizeof *order * h->nblocks);
  if (!table || !b->blocks || !b->hist || !b->entry_of || !order || lc_zorder(h->grid, order) != 0) {
    lc_fail(err, LC_E_NOMEM, "%s: out of memory for a table of %u blocks", path, h->nblocks);
    goto fail;
  }
  if (pread_all(b->fd, table, (size_t)h->table_bytes, h->table_offset) != 0) {
    lc_fail(err, LC_E_TRUNCATED, "%s: block table is truncated", path);
    goto fail;
  }
  if ((uint32_t)crc32(0, table, (uInt)h->table_bytes) != table_crc) {
    lc_fail(err, LC_E_CORRUPT, "%s: block table checksum mismatch", path);
    goto fail;
  }
  for (uint32_t i = 0; i < h->nblocks; i++)
    lc_brick_decode_entry(h, table + entry * i, &b->blocks[i], b->hist + (size_t)i * h->bins);
  if (check_table(b, order, err) != LC_OK) goto fail;
  free(table);
  free(order);
  b->id = atomic_fetch_add(&next_brick_id, 1);
  atomic_init(&b->refs, 1);
  return b;
fail:
  free(table);
  free(order);
  if (b) destroy(b);
  return NULL;
}

void lc_brick_retain(lc_Brick *b) { atomic_fetch_add(&b->refs, 1); }


void lc_brick_close(lc_Brick *b)
{
  if (b && atomic_fetch_sub(&b->refs, 1) == 1) destroy(b);
}

const lc_BrickHeader *lc_brick_header(const lc_Brick *b) { return &b->h; }
const char *lc_brick_path(const lc_Brick *b) { return b->path; }
uint64_t lc_brick_id(const lc_Brick *b) { return b->id; }
const lc_BlockMeta *lc_brick_block(const lc_Brick *b, uint32_t entry) { return &b->blocks[entry]; }
const uint32_t *lc_brick_histogram(const lc_Brick *b, uint32_t entry) { return b->hist + (size_t)entry * b->h.bins; }
uint32_t lc_brick_entry_of(const lc_Brick *b, uint32_t index) { return b->entry_of[index]; }

lc_BrickReader *lc_brick_reader_new(void)
{
  lc_BrickReader *rd = calloc(1, sizeof *rd);
  if (rd && !(rd->dctx = ZSTD_createDCtx())) {
    free(rd);
    return NULL;
  }
  return rd;
}

void lc_brick_reader_free(lc_BrickReader *rd)
{
  if (!rd) return;
  ZSTD_freeDCtx(rd->dctx);
  free(rd->frame);
  free(rd);
}

/* Every frame prep writes carries a content checksum: the frame header
   descriptor (the byte after the magic number) has bit 2 set. */
static int frame_has_checksum(const uint8_t *frame, size_t size)
{
  return size > 5 && get_u32(frame) == ZSTD_MAGICNUMBER && (frame[4] & 4) != 0;
}

static int reader_reserve(lc_BrickReader *rd, size_t n)
{
  if (n <= rd->capacity) return 0;
  uint8_t *grown = realloc(rd->frame, n);
  if (!grown) return -1;
  rd->frame = grown;
  rd->capacity = n;
  return 0;
}

static int decode_level(const lc_Brick *b, lc_BrickReader *rd, uint32_t entry, int level, void *dst,
                        lc_Err *err)
{
  const lc_BlockMeta *m = &b->blocks[entry];
  size_t csize = m->csize[level], want = (size_t)lc_brick_level_bytes(&b->h, level);
  if (reader_reserve(rd, csize) != 0) return lc_fail(err, LC_E_NOMEM, "%s: out of memory", b->path);
  if (pread_all(b->fd, rd->frame, csize, b->h.data_offset + m->offset[level]) != 0)
    return lc_fail(err, LC_E_TRUNCATED, "%s: block %u level %d frame cannot be read", b->path, entry, level);
  if (!frame_has_checksum(rd->frame, csize) || ZSTD_getFrameContentSize(rd->frame, csize) != want)
    return lc_fail(err, LC_E_CORRUPT, "%s: block %u level %d: bad zstd frame header", b->path, entry, level);
  size_t got = ZSTD_decompressDCtx(rd->dctx, dst, want, rd->frame, csize);
  if (ZSTD_isError(got) || got != want)
    return lc_fail(err, LC_E_CORRUPT, "%s: block %u level %d: %s", b->path, entry, level,
                   ZSTD_isError(got) ? ZSTD_getErrorName(got) : "wrong decoded size");
  if (b->h.stored_type == LC_U16 && lc_host_big_endian()) lc_swap_bytes(dst, 2, want / 2);
  return LC_OK;
}

int lc_brick_read_level(const lc_Brick *b, lc_BrickReader *rd, uint32_t entry, int level, void *dst,
                        lc_Err *err)
{
  if (entry >= b->h.nblocks || level < 0 || (uint32_t)level >= b->h.levels)
    return lc_fail(err, LC_E_RANGE, "%s: no block %u level %d", b->path, entry, level);
  if (rd) return decode_level(b, rd, entry, level, dst, err);
  lc_BrickReader *own = lc_brick_reader_new();
  if (!own) return lc_fail(err, LC_E_NOMEM, "%s: out of memory", b->path);
  int rc = decode_level(b, own, entry, level, dst, err);
  lc_brick_reader_free(own);
  return rc;
}
