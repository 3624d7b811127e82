#include "pyramid.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Histogram bins come from a table over every stored value (u8 values index
   its first 256 entries), so a voxel costs a load instead of a 64-bit divide. */
enum { BIN_TABLE_SIZE = 65536, MAX_BLOCK = 64 };
_Static_assert(LC_MAX_BINS <= 256, "bin numbers must fit the u8 bin table");

struct lc_PyramidScratch {
  uint32_t block;
  int levels;
  uint16_t *wide;               /* L0 as u16, zero past the real extent (unused for interior u16 blocks) */
  uint64_t *sums;               /* levels 1.. back to back (L0 needs none) */
  uint64_t *sum[LC_MAX_LEVELS]; /* level k >= 1, in sums: sum of the real L0 voxels each cell covers */
  uint8_t *bin;                 /* bin of every stored value for bin_lo, bin_hi, bin_count */
  uint32_t bin_lo, bin_hi, bin_count; /* bin_count 0: the table is not built yet */
};

lc_PyramidScratch *lc_pyramid_scratch_new(uint32_t block)
{
  lc_PyramidScratch *s = calloc(1, sizeof *s);
  if (!s) return NULL;
  s->block = block;
  s->levels = lc_levels_for_block(block);
  size_t coarse = 0;
  for (int k = 1; k < s->levels; k++) coarse += lc_level_cells(block, k);
  s->wide = malloc(lc_level_cells(block, 0) * sizeof *s->wide);
  s->sums = malloc(coarse * sizeof *s->sums);
  s->bin = malloc(BIN_TABLE_SIZE);
  if (!s->wide || !s->sums || !s->bin) {
    lc_pyramid_scratch_free(s);
    return NULL;
  }
  s->sum[1] = s->sums;
  for (int k = 2; k < s->levels; k++) s->sum[k] = s->sum[k - 1] + lc_level_cells(block, k - 1);
  return s;
}

void lc_pyramid_scratch_free(lc_PyramidScratch *s)
{
  if (!s) return;
  free(s->wide);
  free(s->sums);
  free(s->bin);
  free(s);
}

/* The bin table for this range, built from lc_hist_bin when the range changes. */
static const uint8_t *bin_table(lc_PyramidScratch *s, uint32_t lo, uint32_t hi, uint32_t bins)
{
  if (s->bin_count != bins || s->bin_lo != lo || s->bin_hi != hi) {
    for (uint32_t v = 0; v < BIN_TABLE_SIZE; v++) s->bin[v] = (uint8_t)lc_hist_bin(v, lo, hi, bins);
    s->bin_lo = lo;
    s->bin_hi = hi;
    s->bin_count = bins;
  }
  return s->bin;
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

/* The rows of a block whose rows are all real, row_bytes each: memcpy of a
   size the compiler knows is a few vector moves, where a call per row of 16
   or 32 bytes took 5.7 % of the perf samples of a 512^3 u16 prep. */
static int copy_whole_rows(const uint8_t *src, size_t pitch_bytes, size_t slice_bytes, uint32_t B, size_t row_bytes,
                           uint8_t *dst)
{
#define LC_COPY_ROWS(n)                                                                                               \
  for (uint32_t z = 0; z < B; z++)                                                                                    \
    for (uint32_t y = 0; y < B; y++) memcpy(dst + ((size_t)z * B + y) * (n), src + z * slice_bytes + y * pitch_bytes, n)
  switch (row_bytes) {
  case 8: LC_COPY_ROWS(8); return 1;
  case 16: LC_COPY_ROWS(16); return 1;
  case 32: LC_COPY_ROWS(32); return 1;
  case 64: LC_COPY_ROWS(64); return 1;
  case 128: LC_COPY_ROWS(128); return 1;
  default: return 0;
  }
#undef LC_COPY_ROWS
}

/* Level 0: the real voxels, rows and slices past the edge repeating the last real one. */
static void copy_level0(const void *l0, size_t pitch, size_t slice_pitch, const uint32_t ext[3],
                        uint32_t B, int bytes, uint8_t *dst)
{
  const size_t row_bytes = (size_t)B * bytes, real_bytes = (size_t)ext[0] * bytes;
  if (ext[0] == B && ext[1] == B && ext[2] == B &&
      copy_whole_rows(l0, pitch * bytes, slice_pitch * bytes, B, row_bytes, dst))
    return;
  for (uint32_t z = 0; z < B; z++)
    for (uint32_t y = 0; y < B; y++) {
      uint8_t *row = dst + ((size_t)z * B + y) * row_bytes;
      if (y >= ext[1] || z >= ext[2]) { /* its nearest real row is already in place */
        size_t from = (size_t)min_u32(z, ext[2] - 1) * B + min_u32(y, ext[1] - 1);
        memcpy(row, dst + from * row_bytes, row_bytes);
        continue;
      }
      memcpy(row, (const uint8_t *)l0 + ((size_t)z * slice_pitch + (size_t)y * pitch) * bytes, real_bytes);
      for (size_t at = real_bytes; at < row_bytes; at += (size_t)bytes)
        memcpy(row + at, row + real_bytes - bytes, (size_t)bytes);
    }
}

/* The real voxels of level 0 as u16 and zeros elsewhere, so that sums over
   2x2x2 children count real voxels only. */
static void widen_real(const void *level0, int bytes, uint32_t B, const uint32_t ext[3], uint16_t *wide)
{
  memset(wide, 0, lc_level_cells(B, 0) * sizeof *wide);
  for (uint32_t z = 0; z < ext[2]; z++)
    for (uint32_t y = 0; y < ext[1]; y++) {
      size_t row = ((size_t)z * B + y) * B;
      if (bytes == 1)
        for (uint32_t x = 0; x < ext[0]; x++) wide[row + x] = ((const uint8_t *)level0)[row + x];
      else
        memcpy(wide + row, (const uint16_t *)level0 + row, ext[0] * sizeof *wide);
    }
}

/* Histogram of the real voxels. Four interleaved partial histograms, so that
   runs of voxels in one bin do not wait on each other's increments. */
static void block_histogram(const uint16_t *wide, uint32_t B, const uint32_t ext[3], const uint8_t *bin,
                            uint32_t bins, uint32_t *hist)
{
  uint32_t part[4][LC_MAX_BINS];
  memset(part, 0, sizeof part);
  for (uint32_t z = 0; z < ext[2]; z++)
    for (uint32_t y = 0; y < ext[1]; y++) {
      const uint16_t *row = wide + ((size_t)z * B + y) * B;
      for (uint32_t x = 0; x < ext[0]; x++) part[x & 3][bin[row[x]]]++;
    }
  for (uint32_t i = 0; i < bins; i++) hist[i] = part[0][i] + part[1][i] + part[2][i] + part[3][i];
}

/* Min and max of the real voxels into st; returns their sum of squares, from
   which every level's squared error follows (level_values). Each of
   RANGE_LANES lanes keeps its own extremes and sum, a loop compilers
   vectorise at -O2; the extremes are of v - 32768 as int16, since SSE2 has
   signed 16-bit min and max but not unsigned ones. */
enum { RANGE_LANES = 8 }; /* B >= 8: whole rows split into lanes */
static uint64_t block_range(const uint16_t *wide, uint32_t B, const uint32_t ext[3], lc_BlockStats *st)
{
  int16_t lo[RANGE_LANES], hi[RANGE_LANES];
  uint64_t squares[RANGE_LANES] = {0};
  for (int j = 0; j < RANGE_LANES; j++) lo[j] = hi[j] = (int16_t)(wide[0] - 32768);
  for (uint32_t z = 0; z < ext[2]; z++)
    for (uint32_t y = 0; y < ext[1]; y++) {
      const uint16_t *row = wide + ((size_t)z * B + y) * B;
      size_t x = 0;
      for (; x + RANGE_LANES <= ext[0]; x += RANGE_LANES)
        for (int j = 0; j < RANGE_LANES; j++) {
          uint16_t v = row[x + (size_t)j];
          int16_t s = (int16_t)(v - 32768);
          lo[j] = s < lo[j] ? s : lo[j];
          hi[j] = s > hi[j] ? s : hi[j];
          squares[j] += (uint32_t)v * v;
        }
      for (; x < ext[0]; x++) {
        uint16_t v = row[x];
        int16_t s = (int16_t)(v - 32768);
        lo[0] = s < lo[0] ? s : lo[0];
        hi[0] = s > hi[0] ? s : hi[0];
        squares[0] += (uint32_t)v * v;
      }
    }
  int16_t mn = lo[0], mx = hi[0];
  for (int j = 1; j < RANGE_LANES; j++) {
    mn = lo[j] < mn ? lo[j] : mn;
    mx = hi[j] > mx ? hi[j] : mx;
    squares[0] += squares[j];
  }
  st->min = (uint32_t)(mn + 32768);
  st->max = (uint32_t)(mx + 32768);
  return squares[0];
}

/* Level 1 sums: each cell adds its 2x2x2 children of the zero-padded level 0. */
static void sum_level1(const uint16_t *v, uint32_t B, uint64_t *out)
{
  const uint32_t n = B / 2;
  for (uint32_t z = 0; z < n; z++)
    for (uint32_t y = 0; y < n; y++) {
      const uint16_t *r00 = v + ((size_t)2 * z * B + 2 * y) * B, *r01 = r00 + B;
      const uint16_t *r10 = r00 + (size_t)B * B, *r11 = r10 + B;
      uint64_t *o = out + ((size_t)z * n + y) * n;
      for (uint32_t x = 0; x < n; x++)
        o[x] = (uint32_t)r00[2 * x] + r00[2 * x + 1] + r01[2 * x] + r01[2 * x + 1] + r10[2 * x] +
               r10[2 * x + 1] + r11[2 * x] + r11[2 * x + 1];
    }
}

/* Sums of a level of edge n from its child level (edge 2n). */
static void sum_level(const uint64_t *child, uint32_t n, uint64_t *out)
{
  const uint32_t m = 2 * n;
  for (uint32_t z = 0; z < n; z++)
    for (uint32_t y = 0; y < n; y++) {
      const uint64_t *r00 = child + ((size_t)2 * z * m + 2 * y) * m, *r01 = r00 + m;
      const uint64_t *r10 = r00 + (size_t)m * m, *r11 = r10 + m;
      uint64_t *o = out + ((size_t)z * n + y) * n;
      for (uint32_t x = 0; x < n; x++)
        o[x] = r00[2 * x] + r00[2 * x + 1] + r01[2 * x] + r01[2 * x + 1] + r10[2 * x] + r10[2 * x + 1] +
               r11[2 * x] + r11[2 * x + 1];
    }
}

/* Writes level k's cells that cover real voxels: their means, rounded half
   up. Returns what the level adds to the real voxels' sum of squares to give
   its squared error against L0: per cell of n real voxels u with sum S and
   value v, sum (u - v)^2 = sum u^2 - 2 v S + n v^2. The terms fit 64 bits and
   the total is exact (the return value wraps modulo 2^64, the total does not). */
static uint64_t level_values(const uint64_t *sum, uint32_t B, int k, const uint32_t ext[3], int bytes,
                             void *out)
{
  const uint32_t n = B >> k, span = 1u << k;
  const uint64_t full = (uint64_t)1 << (3 * k);
  uint32_t len[3][MAX_BLOCK / 2]; /* real voxels along each axis of each cell row */
  for (int a = 0; a < 3; a++)
    for (uint32_t i = 0; i < n; i++) len[a][i] = i * span >= ext[a] ? 0 : min_u32(span, ext[a] - i * span);
  uint64_t plus = 0, minus = 0;
  for (uint32_t z = 0; z < n; z++)
    for (uint32_t y = 0; y < n; y++)
      for (uint32_t x = 0; x < n; x++) {
        const uint64_t count = (uint64_t)len[0][x] * len[1][y] * len[2][z];
        if (!count) continue;
        const size_t c = ((size_t)z * n + y) * n + x;
        const uint64_t v = count == full ? (sum[c] + full / 2) >> (3 * k) : (2 * sum[c] + count) / (2 * count);
        store(out, bytes, c, (uint32_t)v);
        plus += count * v * v;
        minus += 2 * v * sum[c];
      }
  return plus - minus;
}

/* Cells of a level past the volume's edge repeat the nearest real cell. */
static void fill_past_edge(void *out, int bytes, uint32_t n, const uint32_t real[3])
{
  if (real[0] == n && real[1] == n && real[2] == n) return;
  for (uint32_t z = 0; z < n; z++)
    for (uint32_t y = 0; y < n; y++)
      for (uint32_t x = 0; x < n; x++) {
        if (x < real[0] && y < real[1] && z < real[2]) continue;
        size_t from = ((size_t)min_u32(z, real[2] - 1) * n + min_u32(y, real[1] - 1)) * n + min_u32(x, real[0] - 1);
        store(out, bytes, ((size_t)z * n + y) * n + x, load(out, bytes, from));
      }
}

/* A block of one value: every level is that value, with no error. */
static void constant_levels(uint32_t B, int levels, int bytes, uint32_t v, void *const out[], lc_BlockStats *st)
{
  for (int k = 1; k < levels; k++) {
    size_t cells = lc_level_cells(B, k);
    if (bytes == 1) memset(out[k], (int)v, cells);
    else
      for (size_t i = 0; i < cells; i++) ((uint16_t *)out[k])[i] = (uint16_t)v;
  }
  for (int k = 0; k < LC_MAX_LEVELS; k++) st->rms[k] = 0.0;
}

/* Statistics and histogram of the real voxels (wide); returns their sum of squares. */
static uint64_t block_statistics(lc_PyramidScratch *s, const uint16_t *wide, const uint32_t ext[3],
                                 uint32_t lo, uint32_t hi, uint32_t bins, lc_BlockStats *st, uint32_t *hist)
{
  const uint64_t squares = block_range(wide, s->block, ext, st);
  const uint8_t *bin = bin_table(s, lo, hi, bins);
  if (bin[st->min] == bin[st->max]) { /* bins grow with the value: every voxel is in this one */
    memset(hist, 0, bins * sizeof *hist);
    hist[bin[st->min]] = ext[0] * ext[1] * ext[2];
  } else {
    block_histogram(wide, s->block, ext, bin, bins, hist);
  }
  return squares;
}

/* Levels 1.. from the real voxels (wide), with the mean and RMS errors. */
static void coarse_levels(lc_PyramidScratch *s, const uint16_t *wide, const uint32_t ext[3], int bytes,
                          uint64_t squares, void *const levels[], lc_BlockStats *st)
{
  const uint32_t B = s->block;
  const double count = (double)ext[0] * ext[1] * ext[2];
  sum_level1(wide, B, s->sum[1]);
  for (int k = 2; k < s->levels; k++) sum_level(s->sum[k - 1], B >> k, s->sum[k]);
  st->mean = (double)s->sum[s->levels - 1][0] / count; /* the coarsest level's one cell covers all */
  for (int k = 0; k < LC_MAX_LEVELS; k++) st->rms[k] = 0.0;
  for (int k = 1; k < s->levels; k++) {
    uint64_t sq = squares + level_values(s->sum[k], B, k, ext, bytes, levels[k]);
    st->rms[k] = sqrt((double)sq / count);
    uint32_t real[3];
    for (int a = 0; a < 3; a++) real[a] = (ext[a] + (1u << k) - 1) >> k;
    fill_past_edge(levels[k], bytes, B >> k, real);
  }
}

void lc_pyramid_build(lc_PyramidScratch *s, const void *l0, size_t pitch, size_t slice_pitch,
                      const uint32_t ext[3], int bytes, uint32_t stored_min, uint32_t stored_max,
                      uint32_t bins, void *const levels[], lc_BlockStats *stats, uint32_t *hist)
{
  const uint32_t B = s->block;
  copy_level0(l0, pitch, slice_pitch, ext, B, bytes, levels[0]);
  const uint16_t *wide = s->wide;
  if (bytes == 2 && ext[0] == B && ext[1] == B && ext[2] == B) wide = levels[0]; /* already all real u16 */
  else widen_real(levels[0], bytes, B, ext, s->wide);
  uint64_t squares = block_statistics(s, wide, ext, stored_min, stored_max, bins, stats, hist);
  if (stats->min == stats->max) {
    stats->mean = stats->min;
    constant_levels(B, s->levels, bytes, stats->min, levels, stats);
  } else {
    coarse_levels(s, wide, ext, bytes, squares, levels, stats);
  }
}
