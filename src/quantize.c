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
  if (integer_valued(info) && max - min <= maxcode) {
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

int lc_quant_scan(lc_Source *src, lc_Quant *q, lc_ProgressFn progress, void *progress_ctx,
                  lc_Err *err)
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
  double min = INFINITY, max = -INFINITY;
  int rc = LC_OK;
  for (uint32_t z = 0; z < nz; z += chunk) {
    uint32_t n = nz - z < chunk ? nz - z : chunk;
    rc = lc_source_read(src, buf, n, err);
    if (rc == LC_OK) rc = widen_range(info, buf, slice * n, z, &min, &max, err);
    if (rc != LC_OK) goto done;
    if (progress) progress(progress_ctx, (uint64_t)(z + n) * lc_source_slice_bytes(info), total);
  }
  lc_quant_choose(info, min, max, q);
  rc = lc_source_rewind(src, err);
done:
  free(buf);
  return rc;
}

int lc_quant_is_identity(const lc_Quant *q, const lc_SourceInfo *info)
{
  return info->type == q->stored && info->value_scale == 1.0 && info->value_offset == 0.0 && q->offset == 0.0 &&
         q->scale == 1.0;
}

/* Integer input stored with step 1: stored = v - offset, clamped as the
   general path would, by a loop per input type. */
#define SHIFT_LOOP(T)                               \
  do {                                              \
    const T *v = in;                                \
    for (size_t i = 0; i < n; i++) {                \
      int64_t s = (int64_t)v[i] - offset;           \
      s = s < 0 ? 0 : s > maxcode ? maxcode : s;    \
      if (wide) ((uint16_t *)out)[i] = (uint16_t)s; \
      else ((uint8_t *)out)[i] = (uint8_t)s;        \
    }                                               \
  } while (0)

static void shift_integers(const void *in, lc_VoxelType type, size_t n, int64_t offset, int wide, void *out)
{
  const int64_t maxcode = wide ? 65535 : 255;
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
  const double maxcode = q->stored == LC_U8 ? 255.0 : 65535.0;
  if (lc_quant_is_identity(q, info)) {
    memcpy(out, in, n * lc_voxel_size(q->stored));
    return;
  }
  if (integer_valued(info) && info->value_scale == 1.0 && q->scale == 1.0) { /* integer offsets (0 or the minimum) */
    shift_integers(in, info->type, n, (int64_t)(q->offset - info->value_offset), q->stored == LC_U16, out);
    return;
  }
  const double inv = 1.0 / q->scale;
  for (size_t i = 0; i < n; i++) {
    double v = info->value_scale * lc_voxel_get(in, info->type, i) + info->value_offset;
    double s = nearbyint((v - q->offset) * inv);
    s = s < 0 ? 0 : (s > maxcode ? maxcode : s);
    if (q->stored == LC_U8) ((uint8_t *)out)[i] = (uint8_t)s;
    else ((uint16_t *)out)[i] = (uint16_t)s;
  }
}
