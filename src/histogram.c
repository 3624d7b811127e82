/* The whole volume's histogram, summed from the per-block histograms of the
   brick file's table (no voxel is read), its percentiles, and the units a
   volume's values are in as far as its header shows (lodcast.h). */
#include "lodcast.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* The first stored value of the file's bin i of n over [lo, hi]: the least v
   with (v - lo) * n / (hi - lo + 1) >= i (lc_hist_bin, docs/FORMAT.md), i.e.
   lo + ceil(i * width / n); i = n gives hi + 1. */
static uint64_t bin_start(uint32_t i, uint32_t n, uint32_t lo, uint32_t hi)
{
  uint64_t width = (uint64_t)hi - lo + 1;
  return lo + ((uint64_t)i * width + n - 1) / n;
}

int lc_brick_volume_histogram(const lc_Brick *b, uint32_t bins, lc_Histogram *out, lc_Err *err)
{
  memset(out, 0, sizeof *out);
  const lc_BrickHeader *h = lc_brick_header(b);
  const uint32_t n = h->bins;
  if (bins == 0) bins = n;
  if (bins > n)
    return lc_fail(err, LC_E_USAGE, "%s: a histogram of %u bins, but the file keeps %u per block (lodcast prep --bins "
                   "sets more, up to %d)", lc_brick_path(b), bins, n, LC_MAX_BINS);
  uint64_t *file = calloc(n, sizeof *file);
  out->counts = calloc(bins, sizeof *out->counts);
  out->edges = malloc(sizeof *out->edges * ((size_t)bins + 1));
  if (!file || !out->counts || !out->edges) {
    free(file);
    lc_histogram_free(out);
    return lc_fail(err, LC_E_NOMEM, "out of memory");
  }
  for (uint32_t e = 0; e < h->nblocks; e++) {
    const uint32_t *hist = lc_brick_histogram(b, e);
    for (uint32_t i = 0; i < n; i++) file[i] += hist[i];
  }
  /* Output bin j merges whole file bins floor(j n / bins) .. floor((j + 1) n / bins) - 1,
     so every count stays exact; its edges are those file bins' edges. */
  out->bins = bins;
  for (uint32_t j = 0; j <= bins; j++) {
    uint32_t first = (uint32_t)((uint64_t)j * n / bins);
    out->edges[j] = h->quant_offset + h->quant_scale * (double)bin_start(first, n, h->stored_min, h->stored_max);
    if (j == bins) break;
    uint32_t end = (uint32_t)((uint64_t)(j + 1) * n / bins);
    for (uint32_t i = first; i < end; i++) out->counts[j] += file[i];
    out->total += out->counts[j];
  }
  free(file);
  return LC_OK;
}

void lc_histogram_free(lc_Histogram *hist)
{
  free(hist->counts);
  free(hist->edges);
  memset(hist, 0, sizeof *hist);
}

double lc_histogram_percentile(const lc_Histogram *hist, double p)
{
  if (hist->total == 0 || !(p > 0)) return hist->edges[0];
  if (p > 100) p = 100;
  const double want = p / 100.0 * (double)hist->total;
  double below = 0;
  for (uint32_t i = 0; i < hist->bins; i++) {
    const double c = (double)hist->counts[i];
    if (c > 0 && below + c >= want) {
      const double t = (want - below) / c;
      return hist->edges[i] + t * (hist->edges[i + 1] - hist->edges[i]);
    }
    below += c;
  }
  return hist->edges[hist->bins];
}

/* HU: air is -1000, and scanners fill what lies outside the reconstructed
   circle with -1024, -2000 or -3024 (-3072 leaves room for a rounded
   intercept); the densest bone and metal stay below int16's top. 8-bit types
   cannot hold -900, float data is left to say so itself. */
lc_Units lc_volume_units(const lc_BrickHeader *h)
{
  const int integer = h->input_type != LC_F32;
  if (integer && h->input_min >= -3072 && h->input_min <= -900 && h->input_max >= 0 && h->input_max <= 32767)
    return LC_UNITS_HU;
  return LC_UNITS_NONE;
}

const char *lc_units_name(lc_Units u) { return u == LC_UNITS_HU ? "HU" : "none"; }

int lc_units_parse(const char *name, lc_Units *out)
{
  if (strcmp(name, "HU") == 0) *out = LC_UNITS_HU;
  else if (strcmp(name, "none") == 0) *out = LC_UNITS_NONE;
  else return -1;
  return 0;
}
