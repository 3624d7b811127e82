#include "pyramid.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

struct lc_PyramidScratch {
  uint32_t block;
  int levels;
  size_t level_base[LC_MAX_LEVELS]; /* first cell of level k in the arrays below */
  uint64_t *sum;                    /* sum of the real L0 voxels a cell covers */
  uint32_t *count;                  /* how many real L0 voxels it covers */
  uint32_t *value;                  /* the cell's value */
};

int lc_levels_for_block(uint32_t block)
{
  int levels = 1;
  while ((block >>= 1) > 0) levels++;
  return levels;
}

size_t lc_level_cells(uint32_t block, int level)
{
  size_t n = block >> level;
  return n * n * n;
}

lc_PyramidScratch *lc_pyramid_scratch_new(uint32_t block)
{
  lc_PyramidScratch *s = calloc(1, sizeof *s);
  if (!s) return NULL;
  s->block = block;
  s->levels = lc_levels_for_block(block);
  size_t total = 0;
  for (int k = 0; k < s->levels; k++) {
    s->level_base[k] = total;
    total += lc_level_cells(block, k);
  }
  s->sum = malloc(total * sizeof *s->sum);
  s->count = malloc(total * sizeof *s->count);
  s->value = malloc(total * sizeof *s->value);
  if (!s->sum || !s->count || !s->value) {
    lc_pyramid_scratch_free(s);
    return NULL;
  }
  return s;
}

void lc_pyramid_scratch_free(lc_PyramidScratch *s)
{
  if (!s) return;
  free(s->sum);
  free(s->count);
  free(s->value);
  free(s);
}

uint32_t lc_hist_bin(uint32_t v, uint32_t lo, uint32_t hi, uint32_t bins)
{
  if (v <= lo) return 0;
  if (v >= hi) return bins - 1;
  return (uint32_t)(((uint64_t)(v - lo) * bins) / ((uint64_t)hi - lo + 1));
}

static uint32_t load(const void *p, int bytes, size_t i)
{
  return bytes == 1 ? ((const uint8_t *)p)[i] : ((const uint16_t *)p)[i];
}

static void store(void *p, int bytes, size_t i, uint32_t v)
{
  if (bytes == 1) ((uint8_t *)p)[i] = (uint8_t)v;
  else ((uint16_t *)p)[i] = (uint16_t)v;
}

static uint32_t min_u32(uint32_t a, uint32_t b) { return a < b ? a : b; }

/* Level 0: the real voxels, repeated past the edge; sums and counts of real ones. */
static void build_level0(lc_PyramidScratch *s, const void *l0, size_t pitch, size_t slice_pitch,
                         const uint32_t ext[3], int bytes)
{
  const uint32_t B = s->block;
  size_t c = 0;
  for (uint32_t z = 0; z < B; z++)
    for (uint32_t y = 0; y < B; y++)
      for (uint32_t x = 0; x < B; x++, c++) {
        int real = x < ext[0] && y < ext[1] && z < ext[2];
        uint32_t v = load(l0, bytes, min_u32(z, ext[2] - 1) * slice_pitch +
                                         min_u32(y, ext[1] - 1) * pitch + min_u32(x, ext[0] - 1));
        s->value[c] = v;
        s->sum[c] = real ? v : 0;
        s->count[c] = real;
      }
}

/* Level k from level k-1: means of real voxels, rounded half up; empty cells
   repeat the nearest real cell. */
static void build_level(lc_PyramidScratch *s, int k, const uint32_t ext[3])
{
  const uint32_t n = s->block >> k, m = n * 2;
  const size_t base = s->level_base[k], child = s->level_base[k - 1];
  uint32_t real[3];
  for (int a = 0; a < 3; a++) real[a] = (ext[a] + (1u << k) - 1) >> k;
  for (uint32_t z = 0; z < n; z++)
    for (uint32_t y = 0; y < n; y++)
      for (uint32_t x = 0; x < n; x++) {
        uint64_t sum = 0;
        uint32_t count = 0;
        for (uint32_t d = 0; d < 8; d++) {
          size_t cc = child + ((size_t)(2 * z + (d >> 2)) * m + 2 * y + ((d >> 1) & 1)) * m +
                      2 * x + (d & 1);
          sum += s->sum[cc];
          count += s->count[cc];
        }
        size_t c = base + ((size_t)z * n + y) * n + x;
        s->sum[c] = sum;
        s->count[c] = count;
        s->value[c] = count ? (uint32_t)((2 * sum + count) / (2 * (uint64_t)count)) : 0;
      }
  for (uint32_t z = 0; z < n; z++)
    for (uint32_t y = 0; y < n; y++)
      for (uint32_t x = 0; x < n; x++) {
        size_t c = base + ((size_t)z * n + y) * n + x;
        if (s->count[c]) continue;
        s->value[c] = s->value[base + ((size_t)min_u32(z, real[2] - 1) * n + min_u32(y, real[1] - 1)) * n +
                               min_u32(x, real[0] - 1)];
      }
}

static void block_statistics(const lc_PyramidScratch *s, const uint32_t ext[3], uint32_t lo,
                             uint32_t hi, uint32_t bins, lc_BlockStats *st, uint32_t *hist)
{
  const uint32_t B = s->block;
  uint64_t sum = 0, count = 0;
  uint64_t sq[LC_MAX_LEVELS] = {0};
  uint32_t vmin = UINT32_MAX, vmax = 0;
  memset(hist, 0, bins * sizeof *hist);
  for (uint32_t z = 0; z < ext[2]; z++)
    for (uint32_t y = 0; y < ext[1]; y++)
      for (uint32_t x = 0; x < ext[0]; x++) {
        uint32_t v = s->value[((size_t)z * B + y) * B + x];
        sum += v;
        count++;
        if (v < vmin) vmin = v;
        if (v > vmax) vmax = v;
        hist[lc_hist_bin(v, lo, hi, bins)]++;
        for (int k = 1; k < s->levels; k++) {
          uint32_t n = B >> k;
          uint32_t vk = s->value[s->level_base[k] + ((size_t)(z >> k) * n + (y >> k)) * n + (x >> k)];
          int64_t d = (int64_t)v - vk;
          sq[k] += (uint64_t)(d * d);
        }
      }
  st->min = vmin;
  st->max = vmax;
  st->mean = (double)sum / (double)count;
  for (int k = 0; k < LC_MAX_LEVELS; k++)
    st->rms[k] = k < s->levels ? sqrt((double)sq[k] / (double)count) : 0.0;
}

void lc_pyramid_build(lc_PyramidScratch *s, const void *l0, size_t pitch, size_t slice_pitch,
                      const uint32_t ext[3], int bytes, uint32_t stored_min, uint32_t stored_max,
                      uint32_t bins, void *const levels[], lc_BlockStats *stats, uint32_t *hist)
{
  build_level0(s, l0, pitch, slice_pitch, ext, bytes);
  for (int k = 1; k < s->levels; k++) build_level(s, k, ext);
  block_statistics(s, ext, stored_min, stored_max, bins, stats, hist);
  for (int k = 0; k < s->levels; k++) {
    size_t cells = lc_level_cells(s->block, k);
    const uint32_t *v = s->value + s->level_base[k];
    for (size_t i = 0; i < cells; i++) store(levels[k], bytes, i, v[i]);
  }
}
