/* Pyramid averaging, edge blocks, histograms and RMS errors against brute force. */
#include <stdint.h>
#include <string.h>

#include "check.h"
#include "grid.h"
#include "pyramid.h"


/* Brute-force level-k value of cell (cx, cy, cz): the rounded mean of the real
   voxels it covers, or of the nearest real cell when it covers none. */
static uint32_t brute_cell(const uint16_t *v, size_t pitch, size_t spitch, const uint32_t ext[3],
                           int k, uint32_t cx, uint32_t cy, uint32_t cz)
{
  uint32_t c[3] = {cx, cy, cz}, real[3];
  for (int a = 0; a < 3; a++) {
    real[a] = (ext[a] + (1u << k) - 1) >> k;
    if (c[a] >= real[a]) c[a] = real[a] - 1;
  }
  uint64_t sum = 0, n = 0;
  uint32_t s = 1u << k;
  for (uint32_t z = c[2] * s; z < (c[2] + 1) * s && z < ext[2]; z++)
    for (uint32_t y = c[1] * s; y < (c[1] + 1) * s && y < ext[1]; y++)
      for (uint32_t x = c[0] * s; x < (c[0] + 1) * s && x < ext[0]; x++) {
        sum += v[z * spitch + y * pitch + x];
        n++;
      }
  return (uint32_t)((2 * sum + n) / (2 * n));
}

static void check_block(uint32_t B, const uint32_t ext[3], uint32_t maxval, uint32_t bins)
{
  const size_t pitch = B + 3, spitch = pitch * (B + 2); /* the block sits in a larger slab */
  uint16_t *src = calloc(spitch * B, sizeof *src);
  for (size_t i = 0; i < spitch * B; i++) src[i] = (uint16_t)(rng() % (maxval + 1));
  lc_PyramidScratch *s = lc_pyramid_scratch_new(B);
  int L = lc_levels_for_block(B);
  void *levels[LC_MAX_LEVELS];
  for (int k = 0; k < L; k++) levels[k] = malloc(lc_level_cells(B, k) * 2);
  lc_BlockStats st;
  uint32_t hist[LC_MAX_BINS];
  lc_pyramid_build(s, src, pitch, spitch, ext, 2, 0, maxval, bins, levels, &st, hist);

  int bad_cells = 0;
  for (int k = 0; k < L; k++) {
    uint32_t n = B >> k;
    const uint16_t *lv = levels[k];
    for (uint32_t z = 0; z < n; z++)
      for (uint32_t y = 0; y < n; y++)
        for (uint32_t x = 0; x < n; x++)
          bad_cells += lv[(z * n + y) * n + x] != brute_cell(src, pitch, spitch, ext, k, x, y, z);
  }
  CHECK(bad_cells == 0, "B=%u ext %ux%ux%u: %d cells differ from brute force", B, ext[0], ext[1], ext[2], bad_cells);

  uint32_t vmin = UINT32_MAX, vmax = 0, bh[LC_MAX_BINS] = {0};
  double sum = 0, sq[LC_MAX_LEVELS] = {0};
  size_t n = 0;
  for (uint32_t z = 0; z < ext[2]; z++)
    for (uint32_t y = 0; y < ext[1]; y++)
      for (uint32_t x = 0; x < ext[0]; x++, n++) {
        uint32_t v = src[z * spitch + y * pitch + x];
        vmin = v < vmin ? v : vmin;
        vmax = v > vmax ? v : vmax;
        sum += v;
        bh[(uint64_t)v * bins / (maxval + 1)]++;
        for (int k = 1; k < L; k++) {
          double d = (double)v - brute_cell(src, pitch, spitch, ext, k, x >> k, y >> k, z >> k);
          sq[k] += d * d;
        }
      }
  CHECK(st.min == vmin && st.max == vmax, "min/max %u/%u vs %u/%u", st.min, st.max, vmin, vmax);
  CHECK_NEAR(st.mean, sum / n, 1e-9, "mean");
  CHECK(memcmp(hist, bh, bins * sizeof *bh) == 0, "histogram of %u bins differs", bins);
  CHECK(st.rms[0] == 0.0, "L0 rms %g", st.rms[0]);
  for (int k = 1; k < L; k++) CHECK_NEAR(st.rms[k], sqrt(sq[k] / n), 1e-9, "rms");
  for (int k = 0; k < L; k++) free(levels[k]);
  lc_pyramid_scratch_free(s);
  free(src);
}

static void test_constant_block(void)
{
  const uint32_t B = 16, ext[3] = {16, 16, 16};
  uint8_t src[16 * 16 * 16];
  memset(src, 77, sizeof src);
  lc_PyramidScratch *s = lc_pyramid_scratch_new(B);
  void *levels[LC_MAX_LEVELS];
  for (int k = 0; k < 5; k++) levels[k] = malloc(lc_level_cells(B, k));
  lc_BlockStats st;
  uint32_t hist[32];
  lc_pyramid_build(s, src, 16, 256, ext, 1, 0, 255, 32, levels, &st, hist);
  int all = 1;
  for (int k = 0; k < 5; k++) {
    all &= st.rms[k] == 0.0;
    for (size_t i = 0; i < lc_level_cells(B, k); i++) all &= ((uint8_t *)levels[k])[i] == 77;
  }
  CHECK(all, "a constant block must stay constant with zero error at every level");
  CHECK(hist[77 * 32 / 256] == 4096, "all voxels in one bin");
  CHECK(((uint8_t *)levels[4])[0] == 77, "L4 is one voxel");
  for (int k = 0; k < 5; k++) free(levels[k]);
  lc_pyramid_scratch_free(s);
}

static void test_rounding(void)
{
  /* 2x2x2 cell with values summing to 8*10 + 4: mean 10.5 rounds up to 11. */
  const uint32_t ext[3] = {8, 8, 8};
  uint8_t src[512];
  for (int i = 0; i < 512; i++) src[i] = 10;
  src[0] = 14;
  lc_PyramidScratch *s = lc_pyramid_scratch_new(8);
  void *levels[4];
  for (int k = 0; k < 4; k++) levels[k] = malloc(lc_level_cells(8, k));
  lc_BlockStats st;
  uint32_t hist[8];
  lc_pyramid_build(s, src, 8, 64, ext, 1, 0, 255, 8, levels, &st, hist);
  CHECK(((uint8_t *)levels[1])[0] == 11, "mean 10.5 -> %u", ((uint8_t *)levels[1])[0]);
  CHECK(((uint8_t *)levels[3])[0] == 10, "mean 10.0078 -> %u", ((uint8_t *)levels[3])[0]);
  for (int k = 0; k < 4; k++) free(levels[k]);
  lc_pyramid_scratch_free(s);
}

int main(void)
{
  CHECK_RNG_SEED(12345ull);
  CHECK(lc_levels_for_block(8) == 4 && lc_levels_for_block(16) == 5 && lc_levels_for_block(64) == 7,
        "levels = log2(B) + 1");
  CHECK(lc_block_size_valid(8) && lc_block_size_valid(64) && !lc_block_size_valid(4) && !lc_block_size_valid(24) &&
            !lc_block_size_valid(128),
        "block edges 8, 16, 32, 64 only");
  test_constant_block();
  test_rounding();
  const uint32_t Bs[] = {8, 16, 32};
  for (int b = 0; b < 3; b++) {
    uint32_t B = Bs[b];
    uint32_t full[3] = {B, B, B};
    check_block(B, full, 65535, 32);
    for (int t = 0; t < 6; t++) {
      uint32_t ext[3] = {1 + rng() % B, 1 + rng() % B, 1 + rng() % B};
      check_block(B, ext, t % 2 ? 255 : 4000, t % 3 ? 32 : 256);
    }
  }
  CHECK(lc_hist_bin(0, 0, 255, 32) == 0 && lc_hist_bin(255, 0, 255, 32) == 31 && lc_hist_bin(8, 0, 255, 32) == 1,
        "bin edges");
  CHECK(lc_hist_bin(5, 10, 20, 8) == 0 && lc_hist_bin(25, 10, 20, 8) == 7, "values outside clamp");
  return check_summary();
}
