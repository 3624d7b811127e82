#include "quantize.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Integer input whose values stay integers: NIfTI's scl_slope and scl_inter
   (value_scale, value_offset) whole numbers, as CT from dcm2niix has (slope 1,
   intercept -1024). */
static int integer_valued(const lc_SourceInfo *info)
{
  return info->type != LC_F32 && isfinite(info->value_scale) && isfinite(info->value_offset) &&
         info->value_scale != 0.0 && info->value_scale == floor(info->value_scale) &&
         info->value_offset == floor(info->value_offset);
}

void lc_quant_choose(const lc_SourceInfo *info, double min, double max, lc_Quant *q)
{
  size_t bytes = lc_voxel_size(info->type);
  q->stored = bytes == 1 ? LC_U8 : LC_U16;
  double maxcode = bytes == 1 ? 255.0 : 65535.0;
  q->min = min;
  q->max = max;
  q->range = (lc_PrepRange){.kind = LC_RANGE_ALL};
  q->clamp_lo = q->input_min = min;
  q->clamp_hi = q->input_max = max;
  q->clamped_below = q->clamped_above = 0;
  /* min and max are whole for integer data unless a --range ends between two integers */
  if (integer_valued(info) && max - min <= maxcode && min == floor(min) && max == floor(max)) {
    /* Unsigned data that fits keeps its own values; other integers shift by min. */
    q->offset = (min >= 0 && max <= maxcode) ? 0.0 : min;
    q->scale = 1.0;
    q->exact = 1;
  } else {
    q->offset = min;
    q->scale = max > min ? (max - min) / maxcode : 1.0;
    q->exact = max == min;
  }
  q->stored_min = (uint32_t)lrint((min - q->offset) / q->scale);
  q->stored_max = (uint32_t)lrint((max - q->offset) / q->scale);
}

/* Smallest and largest of n voxels (n >= 1) of type T, by loops without
   conversions. Each of RANGE_LANES lanes keeps its own extremes, a loop that
   compilers vectorise at -O2, so the scan runs at the speed of reading. */
enum { RANGE_LANES = 32 };
#define RANGE_LOOP(T)                                              \
  do {                                                             \
    const T *v = data;                                             \
    T a[RANGE_LANES], b[RANGE_LANES];                              \
    for (int j = 0; j < RANGE_LANES; j++) a[j] = b[j] = v[0];      \
    size_t i = 0;                                                  \
    for (; i + RANGE_LANES <= n; i += RANGE_LANES)                 \
      for (int j = 0; j < RANGE_LANES; j++) {                      \
        a[j] = v[i + j] < a[j] ? v[i + j] : a[j];                  \
        b[j] = v[i + j] > b[j] ? v[i + j] : b[j];                  \
      }                                                            \
    for (; i < n; i++) {                                           \
      a[0] = v[i] < a[0] ? v[i] : a[0];                            \
      b[0] = v[i] > b[0] ? v[i] : b[0];                            \
    }                                                              \
    for (int j = 1; j < RANGE_LANES; j++) {                        \
      a[0] = a[j] < a[0] ? a[j] : a[0];                            \
      b[0] = b[j] > b[0] ? b[j] : b[0];                            \
    }                                                              \
    *lo = a[0];                                                    \
    *hi = b[0];                                                    \
  } while (0)

/* The range of n voxels as read (before value_scale and value_offset); f32
   voxels must all be finite. */
static void raw_range(const void *data, lc_VoxelType type, size_t n, double *lo, double *hi)
{
  switch (type) {
  case LC_U8: RANGE_LOOP(uint8_t); break;
  case LC_I8: RANGE_LOOP(int8_t); break;
  case LC_U16: RANGE_LOOP(uint16_t); break;
  case LC_I16: RANGE_LOOP(int16_t); break;
  case LC_U32: RANGE_LOOP(uint32_t); break;
  case LC_I32: RANGE_LOOP(int32_t); break;
  case LC_F32: RANGE_LOOP(float); break;
  }
}

static int all_finite(const float *v, size_t n)
{
  int finite = 1;
  for (size_t i = 0; i < n; i++) finite &= v[i] - v[i] == 0.0f; /* false for NaN and +-Inf */
  return finite;
}

/* The exact per-voxel pass: widens the range by the input values of n voxels
   whose first is at slice z, or fails with LC_E_RANGE naming the first voxel
   that is not finite. */
static int range_per_voxel(const lc_SourceInfo *info, const void *buf, size_t n, uint32_t z,
                           double *min, double *max, lc_Err *err)
{
  const size_t nx = info->dims[0], slice = nx * info->dims[1];
  for (size_t i = 0; i < n; i++) {
    double v = info->value_scale * lc_voxel_get(buf, info->type, i) + info->value_offset;
    if (!isfinite(v))
      return lc_fail(err, LC_E_RANGE, "%s: voxel (%zu, %zu, %zu) is %s; lodcast needs finite values",
                     info->name, i % nx, (i / nx) % info->dims[1], z + i / slice,
                     isnan(v) ? "NaN" : "infinite");
    if (v < *min) *min = v;
    if (v > *max) *max = v;
  }
  return LC_OK;
}

/* Widens the range by n voxels whose first is at slice z. The input value is
   monotonic in the voxel (value_scale * v + value_offset, rounded), so the
   extremes of the voxels give the extremes of the values and, when those are
   finite, every value between is finite too; otherwise the per-voxel pass
   names the culprit. */
static int widen_range(const lc_SourceInfo *info, const void *buf, size_t n, uint32_t z, double *min,
                       double *max, lc_Err *err)
{
  if (info->type == LC_F32 && !all_finite(buf, n)) return range_per_voxel(info, buf, n, z, min, max, err);
  double lo = 0.0, hi = 0.0; /* set by raw_range for every known type */
  raw_range(buf, info->type, n, &lo, &hi);
  lo = info->value_scale * lo + info->value_offset;
  hi = info->value_scale * hi + info->value_offset;
  if (!isfinite(lo) || !isfinite(hi)) return range_per_voxel(info, buf, n, z, min, max, err);
  if (lo > hi) { /* a negative value_scale */
    double t = lo;
    lo = hi;
    hi = t;
  }
  if (lo < *min) *min = lo;
  if (hi > *max) *max = hi;
  return LC_OK;
}

/* ---- --range: clamp bounds and percentiles ---- */

/* What is wrong with r, or NULL. */
static const char *range_problem(const lc_PrepRange *r)
{
  if (r->kind == LC_RANGE_ALL) return NULL;
  if (r->kind != LC_RANGE_VALUES && r->kind != LC_RANGE_PERCENTILES) return "unknown kind";
  if (!isfinite(r->lo) || !isfinite(r->hi)) return "both ends must be finite";
  if (r->kind == LC_RANGE_PERCENTILES && (r->lo < 0 || r->hi > 100)) return "percentiles must be in 0..100";
  if (!(r->lo < r->hi)) return "LO must be below HI";
  return NULL;
}

int lc_quant_parse_range(const char *spec, lc_PrepRange *out, lc_Err *err)
{
  static const char syntax[] = "expected LO,HI or pA,pB (percentiles)";
  lc_PrepRange r = {.kind = LC_RANGE_VALUES};
  const char *p = spec, *problem = NULL;
  char *end;
  /* strtod alone would take hex, "inf", "nan" and leading blanks */
  if (spec[strspn(spec, "0123456789.eE+-pP,")] != '\0') problem = syntax;
  for (int i = 0; i < 2 && !problem; i++) {
    int percentile = *p == 'p' || *p == 'P';
    if (i == 0) r.kind = percentile ? LC_RANGE_PERCENTILES : LC_RANGE_VALUES;
    else if (percentile != (r.kind == LC_RANGE_PERCENTILES)) problem = "both ends are values or both percentiles";
    p += percentile;
    double v = strtod(p, &end);
    if (end == p || *end != (i == 0 ? ',' : '\0')) problem = problem ? problem : syntax;
    if (i == 0) r.lo = v;
    else r.hi = v;
    p = end + 1;
  }
  if (!problem) problem = range_problem(&r);
  if (problem) return lc_fail(err, LC_E_USAGE, "--range %s: %s", spec, problem);
  *out = r;
  return LC_OK;
}

int lc_quant_check_range(const lc_PrepRange *r, lc_Err *err)
{
  const char *problem = range_problem(r), *p = r->kind == LC_RANGE_PERCENTILES ? "p" : "";
  if (problem) return lc_fail(err, LC_E_USAGE, "--range %s%.9g,%s%.9g: %s", p, r->lo, p, r->hi, problem);
  return LC_OK;
}

/* Voxels of n whose input value is below lo or above hi (a --range of values),
   added to *below and *above. */
#define COUNT_LOOP(T)                                                 \
  do {                                                                \
    const T *v = data;                                                \
    for (size_t i = 0; i < n; i++) {                                  \
      double x = info->value_scale * (double)v[i] + info->value_offset; \
      b += x < lo;                                                    \
      a += x > hi;                                                    \
    }                                                                 \
  } while (0)

static void count_outside(const lc_SourceInfo *info, const void *data, size_t n, double lo, double hi,
                          uint64_t *below, uint64_t *above)
{
  uint64_t b = 0, a = 0;
  switch (info->type) {
  case LC_U8: COUNT_LOOP(uint8_t); break;
  case LC_I8: COUNT_LOOP(int8_t); break;
  case LC_U16: COUNT_LOOP(uint16_t); break;
  case LC_I16: COUNT_LOOP(int16_t); break;
  case LC_U32: COUNT_LOOP(uint32_t); break;
  case LC_I32: COUNT_LOOP(int32_t); break;
  case LC_F32: COUNT_LOOP(float); break;
  }
  *below += b;
  *above += a;
}

/* Percentiles come from the voxels' sort keys: 32-bit unsigned numbers in the
   order of the raw voxels (signed integers with the sign bit flipped, floats by
   their bits with negatives inverted, -0 as +0), so two histograms of 2^16
   bins, the top half of the key in the scan pass and the bottom half within
   the bins that hold the wanted ranks in one more pass, find the exact voxel
   at any rank in bounded memory whatever the values' spread (1e-30..1e30). */
enum { KEY_BINS = 1 << 16, KEY_RUN = 4096 };

static uint32_t float_key(float f)
{
  uint32_t b;
  memcpy(&b, &f, 4);
  if (b == 0x80000000u) b = 0;
  return b & 0x80000000u ? ~b : b | 0x80000000u;
}

#define KEY_LOOP(T, KEY)                                \
  do {                                                  \
    const T *v = data;                                  \
    for (size_t i = 0; i < n; i++) keys[i] = KEY(v[i]); \
  } while (0)
#define UKEY(x) ((uint32_t)(x))
#define SKEY(x) ((uint32_t)(int32_t)(x) ^ 0x80000000u)

/* The keys of n <= KEY_RUN voxels. */
static void sort_keys(const void *data, lc_VoxelType type, size_t n, uint32_t *keys)
{
  switch (type) {
  case LC_U8: KEY_LOOP(uint8_t, UKEY); break;
  case LC_I8: KEY_LOOP(int8_t, SKEY); break;
  case LC_U16: KEY_LOOP(uint16_t, UKEY); break;
  case LC_I16: KEY_LOOP(int16_t, SKEY); break;
  case LC_U32: KEY_LOOP(uint32_t, UKEY); break;
  case LC_I32: KEY_LOOP(int32_t, SKEY); break;
  case LC_F32: KEY_LOOP(float, float_key); break;
  }
}

/* The input value of the voxel with sort key k. */
static double key_value(const lc_SourceInfo *info, uint32_t k)
{
  double raw;
  switch (info->type) {
  case LC_I8: case LC_I16: case LC_I32: raw = (double)(int32_t)(k ^ 0x80000000u); break;
  case LC_F32: {
    uint32_t b = k & 0x80000000u ? k & 0x7fffffffu : ~k;
    float f;
    memcpy(&f, &b, 4);
    raw = f;
    break;
  }
  default: raw = k; break;
  }
  return info->value_scale * raw + info->value_offset;
}

/* One percentile end: the rank it stands for in key order, then its bin in
   the coarse histogram, then (after the fine pass) its key. */
typedef struct RankFind {
  uint64_t rank;           /* 0-based, in key order */
  uint32_t bin;            /* top 16 bits of the key */
  uint64_t before;         /* voxels in the bins below */
  uint64_t *fine;          /* KEY_BINS counts of the bottom 16 bits within bin */
  uint32_t key;
} RankFind;

typedef struct Scan {
  const lc_SourceInfo *info;
  lc_PrepRange range;
  double min, max;
  uint64_t below, above;   /* LC_RANGE_VALUES */
  uint64_t *coarse;        /* LC_RANGE_PERCENTILES: KEY_BINS counts of the keys' top 16 bits */
  RankFind find[2];
  int fine_pass;
  uint32_t keys[KEY_RUN];
} Scan;

/* Adds n voxels to the coarse histogram, or in the fine pass, to the fine
   histograms of the bins found. */
static void add_keys(Scan *sc, const void *data, size_t n)
{
  const size_t size = lc_voxel_size(sc->info->type);
  for (size_t at = 0; at < n; at += KEY_RUN) {
    const size_t m = n - at < KEY_RUN ? n - at : KEY_RUN;
    sort_keys((const uint8_t *)data + at * size, sc->info->type, m, sc->keys);
    if (!sc->fine_pass) {
      for (size_t i = 0; i < m; i++) sc->coarse[sc->keys[i] >> 16]++;
      continue;
    }
    const uint32_t b0 = sc->find[0].bin, b1 = sc->find[1].bin;
    for (size_t i = 0; i < m; i++) {
      const uint32_t k = sc->keys[i], bin = k >> 16;
      if (bin == b0) sc->find[0].fine[k & 0xffff]++;
      else if (bin == b1) sc->find[1].fine[k & 0xffff]++;
    }
  }
}

/* The coarse bin of f->rank. */
static void find_bin(const uint64_t *coarse, RankFind *f)
{
  uint64_t before = 0;
  uint32_t b = 0;
  while (b < KEY_BINS - 1 && before + coarse[b] <= f->rank) before += coarse[b++];
  f->bin = b;
  f->before = before;
}

/* The key of f->rank once its fine histogram is filled. */
static void find_key(RankFind *f)
{
  uint64_t before = f->before;
  uint32_t i = 0;
  while (i < KEY_BINS - 1 && before + f->fine[i] <= f->rank) before += f->fine[i++];
  f->key = f->bin << 16 | i;
}

/* Voxels whose key is below (less) or above (!less) that of f. */
static uint64_t count_beyond(const RankFind *f, uint64_t total, int less)
{
  uint64_t n = f->before;
  const uint32_t low = f->key & 0xffff;
  for (uint32_t i = 0; i < low; i++) n += f->fine[i];
  return less ? n : total - n - f->fine[low];
}

/* One pass over the source: the range and the counts or histograms of sc's
   kind of --range, then a rewind. */
static int scan_pass(lc_Source *src, Scan *sc, lc_ProgressFn progress, void *progress_ctx, lc_Err *err)
{
  const lc_SourceInfo *info = &src->info;
  const uint32_t nz = info->dims[2];
  const size_t slice = (size_t)info->dims[0] * info->dims[1];
  /* About 256 KiB at a time, so the range loop reads what was just read from
     cache and the buffer is quick to map. */
  const size_t fit = ((size_t)256 << 10) / lc_source_slice_bytes(info);
  const uint32_t chunk = fit < 1 ? 1 : fit > nz ? nz : (uint32_t)fit;
  const uint64_t total = (uint64_t)lc_source_slice_bytes(info) * nz;
  void *buf = malloc(lc_source_slice_bytes(info) * chunk);
  if (!buf) return lc_fail(err, LC_E_NOMEM, "%s: out of memory for %u slices", info->name, chunk);
  int rc = LC_OK;
  for (uint32_t z = 0; z < nz; z += chunk) {
    uint32_t n = nz - z < chunk ? nz - z : chunk;
    rc = lc_source_read(src, buf, n, err);
    if (rc == LC_OK && !sc->fine_pass) rc = widen_range(info, buf, slice * n, z, &sc->min, &sc->max, err);
    if (rc != LC_OK) goto done;
    if (sc->range.kind == LC_RANGE_VALUES)
      count_outside(info, buf, slice * n, sc->range.lo, sc->range.hi, &sc->below, &sc->above);
    else if (sc->range.kind == LC_RANGE_PERCENTILES)
      add_keys(sc, buf, slice * n);
    /* the percentile pass continues the scan's bar: both are one job */
    if (progress)
      progress(progress_ctx, (uint64_t)sc->fine_pass * total + (uint64_t)(z + n) * lc_source_slice_bytes(info),
               total * (sc->range.kind == LC_RANGE_PERCENTILES ? 2 : 1));
  }
  rc = lc_source_rewind(src, err);
done:
  free(buf);
  return rc;
}

/* The percentile pass: the ranks of range.lo and range.hi (floor(p / 100 *
   (n - 1)) of the values, in key order reversed for a negative value_scale),
   their keys after a pass for the fine histograms, the clamp and its counts. */
static int resolve_percentiles(lc_Source *src, Scan *sc, double *lo, double *hi, lc_ProgressFn progress,
                               void *progress_ctx, lc_Err *err)
{
  const lc_SourceInfo *info = &src->info;
  const uint64_t total = (uint64_t)info->dims[0] * info->dims[1] * info->dims[2];
  const int reverse = info->value_scale < 0;
  const double pct[2] = {sc->range.lo, sc->range.hi};
  for (int e = 0; e < 2; e++) {
    uint64_t r = (uint64_t)floor(pct[e] / 100.0 * (double)(total - 1));
    if (r > total - 1) r = total - 1;
    sc->find[e].rank = reverse ? total - 1 - r : r;
    find_bin(sc->coarse, &sc->find[e]);
    sc->find[e].fine = sc->coarse + (size_t)(e + 1) * KEY_BINS;
    memset(sc->find[e].fine, 0, sizeof *sc->find[e].fine * KEY_BINS);
  }
  sc->fine_pass = 1;
  int rc = scan_pass(src, sc, progress, progress_ctx, err);
  if (rc != LC_OK) return rc;
  if (sc->find[1].bin == sc->find[0].bin) /* add_keys filled only the first */
    memcpy(sc->find[1].fine, sc->find[0].fine, sizeof *sc->find[0].fine * KEY_BINS);
  for (int e = 0; e < 2; e++) find_key(&sc->find[e]);
  *lo = key_value(info, sc->find[0].key);
  *hi = key_value(info, sc->find[1].key);
  if (info->value_scale != 0) { /* else every value is value_offset: none is clamped */
    sc->below = count_beyond(&sc->find[0], total, !reverse);
    sc->above = count_beyond(&sc->find[1], total, reverse);
  }
  return LC_OK;
}

static double clamp_to(double v, double lo, double hi) { return v < lo ? lo : v > hi ? hi : v; }

int lc_quant_scan(lc_Source *src, const lc_PrepRange *range, lc_Quant *q, lc_ProgressFn progress,
                  void *progress_ctx, lc_Err *err)
{
  const lc_SourceInfo *info = &src->info;
  Scan *sc = calloc(1, sizeof *sc);
  int rc = LC_OK;
  if (!sc) return lc_fail(err, LC_E_NOMEM, "%s: out of memory", info->name);
  sc->info = info;
  sc->range = range ? *range : (lc_PrepRange){.kind = LC_RANGE_ALL};
  sc->min = INFINITY;
  sc->max = -INFINITY;
  /* The coarse histogram, then the fine ones of the two ends: 1.5 MiB. */
  if (sc->range.kind == LC_RANGE_PERCENTILES && !(sc->coarse = calloc((size_t)3 * KEY_BINS, sizeof *sc->coarse))) {
    rc = lc_fail(err, LC_E_NOMEM, "%s: out of memory for the percentile histograms", info->name);
    goto done;
  }
  if ((rc = scan_pass(src, sc, progress, progress_ctx, err)) != LC_OK) goto done;
  double lo = sc->min, hi = sc->max;
  if (sc->range.kind == LC_RANGE_VALUES) {
    lo = sc->range.lo;
    hi = sc->range.hi;
  } else if (sc->range.kind == LC_RANGE_PERCENTILES &&
             (rc = resolve_percentiles(src, sc, &lo, &hi, progress, progress_ctx, err)) != LC_OK) {
    goto done;
  }
  double min = clamp_to(sc->min, lo, hi), max = clamp_to(sc->max, lo, hi);
  if (integer_valued(info) && sc->range.kind != LC_RANGE_ALL && ceil(min) <= floor(max)) {
    /* integers clamped to a range with fractional ends stay integers: its
       whole numbers */
    min = ceil(min);
    max = floor(max);
  }
  lc_quant_choose(info, min, max, q);
  q->range = sc->range;
  q->clamp_lo = lo;
  q->clamp_hi = hi;
  q->input_min = sc->min;
  q->input_max = sc->max;
  q->clamped_below = sc->below;
  q->clamped_above = sc->above;
done:
  if (sc) free(sc->coarse);
  free(sc);
  return rc;
}

int lc_quant_is_identity(const lc_Quant *q, const lc_SourceInfo *info)
{
  return info->type == q->stored && info->value_scale == 1.0 && info->value_offset == 0.0 && q->offset == 0.0 &&
         q->scale == 1.0 && q->clamped_below == 0 && q->clamped_above == 0;
}

/* Integer input stored with step 1: stored = v - offset, clamped to the
   stored range as the general path is, by a loop per input type. */
#define SHIFT_LOOP(T)                               \
  do {                                              \
    const T *v = in;                                \
    for (size_t i = 0; i < n; i++) {                \
      int64_t s = (int64_t)v[i] - offset;           \
      s = s < lo ? lo : s > hi ? hi : s;            \
      if (wide) ((uint16_t *)out)[i] = (uint16_t)s; \
      else ((uint8_t *)out)[i] = (uint8_t)s;        \
    }                                               \
  } while (0)

static void shift_integers(const void *in, lc_VoxelType type, size_t n, int64_t offset, int64_t lo, int64_t hi,
                           int wide, void *out)
{
  switch (type) {
  case LC_U8: SHIFT_LOOP(uint8_t); break;
  case LC_I8: SHIFT_LOOP(int8_t); break;
  case LC_U16: SHIFT_LOOP(uint16_t); break;
  case LC_I16: SHIFT_LOOP(int16_t); break;
  case LC_U32: SHIFT_LOOP(uint32_t); break;
  case LC_I32: SHIFT_LOOP(int32_t); break;
  case LC_F32: break; /* not integer-valued: lc_quant_apply maps it in doubles */
  }
}

void lc_quant_apply(const lc_Quant *q, const lc_SourceInfo *info, const void *in, size_t n,
                    void *out)
{
  const double lo = q->stored_min, hi = q->stored_max; /* a --range clamps to these */
  if (lc_quant_is_identity(q, info)) {
    memcpy(out, in, n * lc_voxel_size(q->stored));
    return;
  }
  if (integer_valued(info) && info->value_scale == 1.0 && q->scale == 1.0) { /* integer offsets (0 or the minimum) */
    shift_integers(in, info->type, n, (int64_t)(q->offset - info->value_offset), q->stored_min, q->stored_max,
                   q->stored == LC_U16, out);
    return;
  }
  const double inv = 1.0 / q->scale;
  for (size_t i = 0; i < n; i++) {
    double v = info->value_scale * lc_voxel_get(in, info->type, i) + info->value_offset;
    double s = nearbyint((v - q->offset) * inv);
    s = s < lo ? lo : (s > hi ? hi : s);
    if (q->stored == LC_U8) ((uint8_t *)out)[i] = (uint8_t)s;
    else ((uint16_t *)out)[i] = (uint16_t)s;
  }
}
