#include "quantize.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static int integer_valued(const lc_SourceInfo *info)
{
  return info->type != LC_F32 && info->value_scale == 1.0 && info->value_offset == 0.0;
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

int lc_quant_scan(lc_Source *src, lc_Quant *q, lc_ProgressFn progress, void *progress_ctx,
                  lc_Err *err)
{
  const lc_SourceInfo *info = &src->info;
  const uint32_t nx = info->dims[0], ny = info->dims[1], nz = info->dims[2];
  const size_t slice = (size_t)nx * ny;
  const uint32_t chunk = 16;
  const uint64_t total = (uint64_t)lc_source_slice_bytes(info) * nz;
  void *buf = malloc(lc_source_slice_bytes(info) * chunk);
  if (!buf) return lc_fail(err, LC_E_NOMEM, "%s: out of memory for %u slices", info->name, chunk);
  double min = INFINITY, max = -INFINITY;
  int rc = LC_OK;
  for (uint32_t z = 0; z < nz; z += chunk) {
    uint32_t n = nz - z < chunk ? nz - z : chunk;
    rc = lc_source_read(src, buf, n, err);
    if (rc != LC_OK) goto done;
    for (size_t i = 0; i < slice * n; i++) {
      double v = info->value_scale * lc_voxel_get(buf, info->type, i) + info->value_offset;
      if (!isfinite(v)) {
        size_t x = i % nx, y = (i / nx) % ny, zz = z + i / slice;
        rc = lc_fail(err, LC_E_RANGE, "%s: voxel (%zu, %zu, %zu) is %s; lodcast needs finite values",
                     info->name, x, y, zz, isnan(v) ? "NaN" : "infinite");
        goto done;
      }
      if (v < min) min = v;
      if (v > max) max = v;
    }
    if (progress) progress(progress_ctx, (uint64_t)(z + n) * lc_source_slice_bytes(info), total);
  }
  lc_quant_choose(info, min, max, q);
  rc = lc_source_rewind(src, err);
done:
  free(buf);
  return rc;
}

/* Unsigned input of the stored type's width, not shifted or scaled: a copy. */
static int stored_as_is(const lc_Quant *q, const lc_SourceInfo *info)
{
  lc_VoxelType same = q->stored;
  return info->type == same && integer_valued(info) && q->offset == 0.0 && q->scale == 1.0;
}

void lc_quant_apply(const lc_Quant *q, const lc_SourceInfo *info, const void *in, size_t n,
                    void *out)
{
  const double maxcode = q->stored == LC_U8 ? 255.0 : 65535.0;
  if (stored_as_is(q, info)) {
    memcpy(out, in, n * lc_voxel_size(q->stored));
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
