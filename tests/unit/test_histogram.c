/* The whole-volume histogram against a direct count over the decoded L0 of
   real files, its merged bins and percentiles against the exact ones, the
   units read off headers, the presets made for a volume, and the TF plot. */
#include <stdint.h>
#include <string.h>
#include <unistd.h>

#include "check.h"
#include "grid.h"
#include "lodcast.h"

static char tmpdir[1024];

/* Preps tests/data/REL into the scratch folder as OUT.lcv, with `bins` bins; NULL on failure. */
static lc_Brick *prep(const char *rel, const char *out, uint32_t bins)
{
  char in[2048], path[2048];
  snprintf(in, sizeof in, "%s/%s", check_data_dir(), rel);
  snprintf(path, sizeof path, "%s/%s.lcv", tmpdir, out);
  lc_Err err = {0};
  lc_Source *src = lc_source_open(in, NULL, &err);
  lc_PrepOptions opt = lc_prep_defaults();
  opt.bins = bins;
  opt.progress = 0;
  int rc = src ? lc_prep(src, path, &opt, NULL, &err) : LC_E_IO;
  lc_source_close(src);
  CHECK(rc == LC_OK, "prep %s: %s", rel, err.msg);
  return rc == LC_OK ? lc_brick_open(path, &err) : NULL;
}

/* Every real L0 voxel of b, in input units, and its count per file bin. */
static double *decode_l0(lc_Brick *b, uint64_t *count_per_bin, uint64_t *n)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  double *values = malloc(sizeof *values * (size_t)h->dims[0] * h->dims[1] * h->dims[2]);
  void *cells = malloc(lc_brick_level_bytes(h, 0));
  *n = 0;
  memset(count_per_bin, 0, sizeof *count_per_bin * h->bins);
  lc_Err err = {0};
  int rc = LC_OK;
  for (uint32_t e = 0; e < h->nblocks && rc == LC_OK; e++) {
    rc = lc_brick_read_level(b, NULL, e, 0, cells, &err);
    uint32_t ext[3];
    lc_brick_block_extent(h, lc_brick_block(b, e)->pos, ext);
    for (uint32_t z = 0; z < ext[2]; z++)
      for (uint32_t y = 0; y < ext[1]; y++)
        for (uint32_t x = 0; x < ext[0]; x++) {
          size_t i = ((size_t)z * h->block + y) * h->block + x;
          uint32_t s = h->stored_type == LC_U8 ? ((uint8_t *)cells)[i] : ((uint16_t *)cells)[i];
          count_per_bin[lc_hist_bin(s, h->stored_min, h->stored_max, h->bins)]++;
          values[(*n)++] = h->quant_offset + h->quant_scale * s;
        }
  }
  CHECK(rc == LC_OK, "decoding L0: %s", err.msg);
  free(cells);
  return values;
}

static int by_value(const void *a, const void *b)
{
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

/* The volume's histogram is the sum of its voxels' bins, merged bins are sums
   of whole file bins, edges bound every voxel's value, and percentiles are the
   exact ones to within one file bin. */
static void test_histogram_matches_voxels(const char *rel, const char *name, uint32_t bins)
{
  lc_Brick *b = prep(rel, name, bins);
  if (!b) return;
  const lc_BrickHeader *h = lc_brick_header(b);
  uint64_t direct[LC_MAX_BINS], n;
  double *values = decode_l0(b, direct, &n);
  lc_Histogram hist;
  lc_Err err = {0};
  CHECK(lc_brick_volume_histogram(b, 0, &hist, &err) == LC_OK, "%s: %s", name, err.msg);
  const uint64_t voxels = (uint64_t)h->dims[0] * h->dims[1] * h->dims[2];
  CHECK(hist.bins == h->bins && hist.total == voxels && n == voxels, "%s: %u bins, %llu of %llu voxels", name,
        hist.bins, (unsigned long long)hist.total, (unsigned long long)voxels);
  int same = 1;
  for (uint32_t i = 0; i < hist.bins; i++) same &= hist.counts[i] == direct[i];
  CHECK(same, "%s: the summed block histograms differ from a count of the decoded L0", name);
  /* every voxel's value lies in its bin's [edge, next edge) */
  int inside = 1;
  for (uint64_t i = 0; i < n; i++) {
    uint32_t s = (uint32_t)lround((values[i] - h->quant_offset) / h->quant_scale);
    uint32_t k = lc_hist_bin(s, h->stored_min, h->stored_max, h->bins);
    inside &= values[i] >= hist.edges[k] - 1e-9 * fabs(values[i]) && values[i] < hist.edges[k + 1];
  }
  CHECK(inside, "%s: a voxel lies outside its bin's edges", name);
  CHECK(hist.edges[0] == h->value_min, "%s: first edge %g, minimum %g", name, hist.edges[0], h->value_min);
  /* percentiles: exact rank floor(p/100 (n-1)) of the sorted values, within one bin */
  qsort(values, n, sizeof *values, by_value);
  const double width = hist.edges[1] - hist.edges[0], ps[] = {1, 5, 25, 50, 75, 95, 99, 99.9};
  double prev = -INFINITY;
  for (size_t i = 0; i < sizeof ps / sizeof ps[0]; i++) {
    double got = lc_histogram_percentile(&hist, ps[i]), exact = values[(size_t)(ps[i] / 100 * (double)(n - 1))];
    CHECK(fabs(got - exact) <= width + h->quant_scale, "%s: p%g %g, exact %g (bin width %g)", name, ps[i], got,
          exact, width);
    CHECK(got >= prev, "%s: p%g %g below the percentile before it %g", name, ps[i], got, prev);
    prev = got;
  }
  CHECK(lc_histogram_percentile(&hist, 0) == hist.edges[0] && lc_histogram_percentile(&hist, 100) <= hist.edges[hist.bins],
        "%s: p0 / p100 outside the edges", name);
  /* merging: 5 bins of N (unequal widths), each the sum of its whole file bins */
  lc_Histogram five;
  CHECK(lc_brick_volume_histogram(b, 5, &five, &err) == LC_OK, "%s: 5 bins: %s", name, err.msg);
  int merged = five.bins == 5 && five.total == voxels;
  for (uint32_t j = 0; j < 5 && merged; j++) {
    uint32_t first = j * h->bins / 5, end = (j + 1) * h->bins / 5;
    uint64_t sum = 0;
    for (uint32_t i = first; i < end; i++) sum += hist.counts[i];
    merged &= five.counts[j] == sum && five.edges[j] == hist.edges[first] && five.edges[j + 1] == hist.edges[end];
  }
  CHECK(merged, "%s: 5 merged bins are not sums of whole file bins", name);
  lc_histogram_free(&five);
  /* more bins than the file keeps: refused, naming the file */
  lc_Histogram more;
  CHECK(lc_brick_volume_histogram(b, h->bins + 1, &more, &err) == LC_E_USAGE && strstr(err.msg, lc_brick_path(b)) &&
            more.counts == NULL,
        "%s: %u bins: %s", name, h->bins + 1, err.msg);
  lc_histogram_free(&hist);
  lc_histogram_free(&hist); /* safe twice */
  free(values);
  lc_brick_close(b);
}

/* HU is read off the header: the abdomen (int32, -1207..3382) is in HU, the
   head (int16 with air at 0), u8 and float data are not. */
static void test_units(void)
{
  lc_BrickHeader h = {.input_type = LC_I32, .input_min = -1207, .input_max = 3382};
  CHECK(lc_volume_units(&h) == LC_UNITS_HU, "an int32 CT from -1207");
  h.input_min = -3024;
  CHECK(lc_volume_units(&h) == LC_UNITS_HU, "padding at -3024");
  h.input_min = 0;
  CHECK(lc_volume_units(&h) == LC_UNITS_NONE, "air at 0");
  h.input_min = -1024, h.input_type = LC_F32;
  CHECK(lc_volume_units(&h) == LC_UNITS_NONE, "float data");
  h.input_type = LC_U16; /* NIfTI intercept -1024 on u16 voxels */
  CHECK(lc_volume_units(&h) == LC_UNITS_HU, "u16 with an intercept");
  h.input_min = -5000;
  CHECK(lc_volume_units(&h) == LC_UNITS_NONE, "a minimum far below air");
  lc_Units u = LC_UNITS_NONE;
  CHECK(lc_units_parse("HU", &u) == 0 && u == LC_UNITS_HU && lc_units_parse("hu", &u) == -1, "parse");
  CHECK(strcmp(lc_units_name(LC_UNITS_HU), "HU") == 0 && strcmp(lc_units_name(LC_UNITS_NONE), "none") == 0, "names");
}

/* Presets made for a volume: HU ones on the HU abdomen, fractions on the head,
   HU-only ones refused there naming the file, auto-* inside the volume's range. */
static void test_presets(lc_Brick *hu, lc_Brick *head)
{
  lc_TF tf;
  lc_Err err = {0};
  CHECK(lc_tf_preset_for(&tf, "ct-bone", hu, &err) == LC_OK && tf.raw_units && tf.units == LC_TF_INPUT &&
            tf.value[1] == 150,
        "ct-bone on a CT in HU: %s", err.msg);
  CHECK(lc_tf_preset_for(&tf, "ct-bone", head, &err) == LC_OK && !tf.raw_units && tf.value[1] == 0.5,
        "ct-bone on the head: fractions");
  CHECK(lc_tf_preset(&tf, "ct-lung", &err) == LC_OK && tf.raw_units && tf.value[2] == -600, "ct-lung without a volume");
  CHECK(lc_tf_preset_for(&tf, "ct-lung", head, &err) == LC_E_USAGE && strstr(err.msg, lc_brick_path(head)) &&
            strstr(err.msg, "HU"),
        "ct-lung on the head: %s", err.msg);
  CHECK(lc_tf_preset(&tf, "auto-bone", &err) == LC_E_USAGE && strstr(err.msg, "volume"), "auto-bone without one");
  lc_Histogram hist;
  CHECK(lc_brick_volume_histogram(head, 0, &hist, &err) == LC_OK, "%s", err.msg);
  const double lo = lc_histogram_percentile(&hist, 1), hi = lc_histogram_percentile(&hist, 99.9);
  lc_histogram_free(&hist);
  CHECK(lc_tf_preset_for(&tf, "auto-bone", head, &err) == LC_OK && tf.raw_units, "auto-bone: %s", err.msg);
  CHECK_NEAR(tf.value[0], lo, 1e-9, "auto-bone's first point at p1");
  CHECK_NEAR(tf.value[tf.npoints - 1], hi, 1e-9, "auto-bone's last point at p99.9");
  CHECK(lc_tf_preset_for(&tf, "ct-liver", hu, &err) == LC_E_USAGE && strstr(err.msg, "ct-skin-bone"), "unknown");
  /* data units: input units on the HU CT, fractions on the head */
  const double pts[2][5] = {{299, 0, 0, 0, 0}, {300, 1, 1, 1, 1}};
  CHECK(lc_tf_init(&tf, pts, 2, LC_TF_DATA_UNITS, &err) == LC_OK && !tf.raw_units, "data units unsettled");
  lc_tf_for_volume(&tf, hu);
  CHECK(tf.raw_units == 1, "data units on the HU CT");
  lc_tf_for_volume(&tf, head);
  CHECK(tf.raw_units == 0, "data units on the head");
  CHECK(lc_tf_init(&tf, pts, 2, (lc_TfUnits)7, &err) == LC_E_USAGE, "bad units");
}

/* The plot: the asked size, opaque, the TF's colour in its colour bar; bad sizes refused. */
static void test_plot(lc_Brick *hu)
{
  lc_TF tf;
  lc_Err err = {0};
  lc_tf_preset_for(&tf, "ct-bone", hu, &err);
  lc_TfPlotOptions opt = lc_tf_plot_defaults();
  opt.width = 300, opt.height = 200;
  lc_Image *img = lc_tf_plot(hu, &tf, &opt, &err);
  CHECK(img && img->width == 300 && img->height == 200, "plot: %s", err.msg);
  if (img) {
    int white = 0, grey = 0, clear = 0;
    for (size_t i = 0; i < (size_t)img->width * img->height; i++) {
      const uint8_t *p = img->rgba + 4 * i;
      white += p[0] == 255 && p[1] == 255 && p[2] == 255;
      grey += p[0] == 196 && p[1] == 196 && p[2] == 196;
      clear += p[3] != 255;
    }
    CHECK(white > 0 && grey > 1000 && clear == 0, "background %d, histogram bars %d, not opaque %d pixels", white,
          grey, clear);
  }
  lc_image_free(img);
  opt.width = 100;
  CHECK(!lc_tf_plot(hu, &tf, &opt, &err) && err.code == LC_E_RANGE, "too narrow: %s", err.msg);
  opt.width = 300, opt.has_range = 1, opt.lo = 5, opt.hi = 5;
  CHECK(!lc_tf_plot(hu, &tf, &opt, &err) && err.code == LC_E_USAGE, "empty range: %s", err.msg);
}

int main(void)
{
  const char *base = getenv("LODCAST_TMP");
  snprintf(tmpdir, sizeof tmpdir, "%s/test_histogram.XXXXXX", base && *base ? base : "/tmp");
  if (!mkdtemp(tmpdir)) return 1;
  test_histogram_matches_voxels("ct-head-64x64x93-i16/quarter.nhdr", "head", 32);
  test_histogram_matches_voxels("ct-abdomen-122x101x112-i32/example_ct.nii.gz", "abdomen", 64);
  test_histogram_matches_voxels("hydrogen-64-f32/hydrogen.nhdr", "hydrogen", 20);
  test_units();
  lc_Brick *hu = prep("ct-abdomen-122x101x112-i32/example_ct.nii.gz", "abdomen32", 32);
  lc_Brick *head = prep("ct-head-64x64x93-i16/quarter.nhdr", "head32", 32);
  if (hu && head) {
    CHECK(lc_volume_units(lc_brick_header(hu)) == LC_UNITS_HU, "the abdomen file is in HU");
    CHECK(lc_volume_units(lc_brick_header(head)) == LC_UNITS_NONE, "the head file is not");
    test_presets(hu, head);
    test_plot(hu);
  }
  lc_brick_close(hu);
  lc_brick_close(head);
  return check_summary();
}
