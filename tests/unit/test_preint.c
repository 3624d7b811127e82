/* Pre-integrated TF tables (Engel, Kraus, Ertl 2001): a segment's integral
   against brute-force compositing of thousands of sub-steps (spikes, ramps,
   vertical steps, raw units, both directions), the baked table against it and
   its diagonal against the plain table; the kernel's pre-integrated build
   against the reference's own integration (real CT, NB and II, lit and
   unlit, the shortcuts against the general path); the case it is for, a thin
   opaque TF spike over a smooth field at steps 2 and 4, which plain sampling
   misses and pre-integration catches (against a plain reference at step
   0.05); and a smooth TF, where it changes next to nothing at a small step. */
#include <stdint.h>
#include <string.h>
#include <unistd.h>

#include "check.h"
#include "render_fixture.h"
#include "lodcast.h"
#include "render.h"
#include "space.h"
#include "tf.h"



/* A 64^3 u8 ball: 200 at the centre, falling 4 per voxel outwards (a smooth
   field whose level sets are spheres). */
static uint8_t ball(int x, int y, int z)
{
  const double r = sqrt((x - 31.5) * (x - 31.5) + (y - 31.5) * (y - 31.5) + (z - 31.5) * (z - 31.5));
  return (uint8_t)lround(fmax(0.0, 200.0 - 4.0 * r));
}

/* Air up to x = 9, then 255: the blocks' lowest cells in x, [0, 8), are air
   that the kernel skips (their reach, voxel 8 included, is all 0). */
static uint8_t slab(int x, int y, int z)
{
  (void)y, (void)z;
  return x >= 9 ? 255 : 0;
}

/* A 64^3 u8 volume of value(x, y, z), unit spacing, blocks of 16. */
static lc_Brick *prep_made(const char *name, uint8_t (*value)(int, int, int))
{
  char path[1200];
  snprintf(path, sizeof path, "%s/%s.nrrd", tmpdir, name);
  FILE *f = fopen(path, "wb");
  CHECK(f != NULL, "%s: cannot write", path);
  if (!f) return NULL;
  fprintf(f, "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 64 64 64\nspacings: 1 1 1\nencoding: raw\n\n");
  for (int z = 0; z < 64; z++)
    for (int y = 0; y < 64; y++)
      for (int x = 0; x < 64; x++) fputc(value(x, y, z), f);
  fclose(f);
  return prep_file(path, name, 16);
}

/* Looking at the centre of b's box along dir (the volume's own frame, which
   is world for the ball; the chest's MetaImage flips y and z, test_render.c). */
static lc_Camera view(const lc_BrickHeader *h, const double dir[3])
{
  lc_Camera c = {.fov = 30, .up = {0, 0, 1}};
  double r = 0, cell[3], eye[3];
  for (int a = 0; a < 3; a++) {
    cell[a] = 0.5 * h->dims[a];
    r += pow(cell[a] * h->spacing[a], 2);
  }
  r = sqrt(r);
  lc_Space s;
  lc_space_from_header(h, &s);
  lc_space_to_world(&s, cell, c.target);
  for (int a = 0; a < 3; a++) eye[a] = cell[a] - dir[a] * 2.5 * r / h->spacing[a];
  lc_space_to_world(&s, eye, c.eye);
  return c;
}

/* The segment by brute force: n sub-steps, each a plain sample at its middle. */
static void composite_fine(const lc_TF *tf, double vmin, double vmax, double sf, double sb, double length, int n,
                           double out[4])
{
  double clear = 1, color[3] = {0, 0, 0};
  for (int i = 0; i < n; i++) {
    double rgba[4];
    lc_tf_eval(tf, sf + (i + 0.5) / n * (sb - sf), vmin, vmax, rgba);
    const double a = 1 - pow(1 - rgba[3], length / n);
    for (int c = 0; c < 3; c++) color[c] += clear * a * rgba[c];
    clear *= 1 - a;
  }
  for (int c = 0; c < 3; c++) out[c] = color[c];
  out[3] = 1 - clear;
}

static void make_tf(lc_TF *tf, const double (*points)[5], int n, lc_TfUnits units)
{
  lc_Err err = {0};
  CHECK(lc_tf_init(tf, points, n, units, &err) == LC_OK, "TF: %s", err.msg);
}

/* lc_tf_preintegrate within 2e-4 of 200,000 sub-steps of plain compositing,
   for segments across a thin opaque spike (forwards and backwards, shorter
   and longer than a voxel), along a ramp, through a vertical step, and on a
   raw-unit TF; a constant segment is the plain sample exactly; and the spike
   segment is not what a plain sample at either end gives (which misses it). */
static void test_segments(void)
{
  lc_TF spike, ramp, stepped, raw;
  const double d = 1.0 / 255;
  make_tf(&spike, (const double[][5]){{0, 0, 0, 0, 0}, {0.5 - d, 1, 0.8, 0.6, 0}, {0.5, 1, 0.8, 0.6, 1},
                                      {0.5 + d, 0.2, 0.4, 1, 0}}, 4, LC_TF_NORMALISED);
  make_tf(&ramp, (const double[][5]){{0, 0, 0, 1, 0}, {1, 1, 0.5, 0, 0.8}}, 2, LC_TF_NORMALISED);
  make_tf(&stepped, (const double[][5]){{0, 0.1, 0.2, 0.3, 0.05}, {0.4, 0.1, 0.2, 0.3, 0.05}, {0.4, 1, 1, 0, 0.6},
                                        {1, 0, 1, 1, 0.3}}, 4, LC_TF_NORMALISED);
  make_tf(&raw, (const double[][5]){{100, 0, 0, 0, 0}, {140, 0.9, 0.3, 0.1, 0.7}, {150, 0.9, 0.9, 0.9, 0}}, 3,
          LC_TF_INPUT);
  raw.raw_units = 1;
  struct { const char *what; const lc_TF *tf; double vmin, vmax, sf, sb, length; } cases[] = {
    {"spike, across, 2 voxels", &spike, 0, 1, 0.3, 0.7, 2},
    {"spike, back across, 2 voxels", &spike, 0, 1, 0.7, 0.3, 2},
    {"spike, across, 0.3 voxels", &spike, 0, 1, 0.45, 0.55, 0.3},
    {"spike, into its peak, 4 voxels", &spike, 0, 1, 0.2, 0.5, 4},
    {"ramp, 3 voxels", &ramp, 0, 1, 0.1, 0.9, 3},
    {"ramp, backwards, 1 voxel", &ramp, 0, 1, 0.8, 0.6, 1},
    {"vertical step, 2 voxels", &stepped, 0, 1, 0.2, 0.9, 2},
    {"vertical step, backwards", &stepped, 0, 1, 0.9, 0.2, 2},
    {"raw units over 0..1000", &raw, 0, 1000, 0.05, 0.2, 2.5},
  };
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    double got[4], want[4], err = 0;
    lc_tf_preintegrate(cases[i].tf, cases[i].vmin, cases[i].vmax, cases[i].sf, cases[i].sb, cases[i].length, got);
    composite_fine(cases[i].tf, cases[i].vmin, cases[i].vmax, cases[i].sf, cases[i].sb, cases[i].length, 200000, want);
    for (int c = 0; c < 4; c++) err = fmax(err, fabs(got[c] - want[c]));
    CHECK(err < 2e-4, "%s: pre-integrated (%.5f %.5f %.5f %.5f) vs fine (%.5f %.5f %.5f %.5f), max error %.2g",
          cases[i].what, got[0], got[1], got[2], got[3], want[0], want[1], want[2], want[3], err);
  }
  double across[4], plain[4];
  lc_tf_preintegrate(&spike, 0, 1, 0.3, 0.7, 2, across);
  CHECK(across[3] > 0.03, "a segment across the spike has opacity %.4f", across[3]);
  lc_tf_eval(&spike, 0.7, 0, 1, plain);
  CHECK(plain[3] == 0, "a plain sample at its back end sees the spike (%.4f)", plain[3]);
  double constant[4], tf_rgba[4];
  lc_tf_preintegrate(&ramp, 0, 1, 0.25, 0.25, 1.7, constant);
  lc_tf_eval(&ramp, 0.25, 0, 1, tf_rgba);
  const double a = 1 - pow(1 - tf_rgba[3], 1.7);
  CHECK(constant[3] == a && constant[0] == tf_rgba[0] * a && constant[2] == tf_rgba[2] * a,
        "a constant segment: opacity %.17g, want %.17g", constant[3], a);
}

/* A baked table's entry [b n + f] is lc_tf_preintegrate(f, b) in float, and
   its diagonal the plain table's entries times their opacity. */
static void test_table(void)
{
  lc_TF tf;
  make_tf(&tf, (const double[][5]){{0, 0, 0, 0, 0}, {0.3, 1, 0.5, 0.2, 0.1}, {0.35, 1, 1, 1, 0.9}, {1, 0.2, 0.2, 1, 0.4}},
          4, LC_TF_NORMALISED);
  enum { N = 17 };
  float table[4 * N * N], line[4 * N];
  lc_tf_bake_preintegrated(&tf, 0, 1, 1.5, N, table);
  lc_tf_bake(&tf, 0, 1, 1.5, N, line);
  double worst = 0, diagonal = 0;
  for (uint32_t b = 0; b < N; b++)
    for (uint32_t f = 0; f < N; f++) {
      double want[4];
      lc_tf_preintegrate(&tf, 0, 1, f / (N - 1.0), b / (N - 1.0), 1.5, want);
      for (int c = 0; c < 4; c++) worst = fmax(worst, fabs(table[4 * (b * N + f) + c] - want[c]));
    }
  for (uint32_t i = 0; i < N; i++)
    for (int c = 0; c < 4; c++) {
      const double plain = c < 3 ? (double)line[4 * i + c] * line[4 * i + 3] : line[4 * i + 3];
      diagonal = fmax(diagonal, fabs(table[4 * (i * N + i) + c] - plain));
    }
  CHECK(worst < 1e-6, "table entries differ from lc_tf_preintegrate by %.3g", worst);
  CHECK(diagonal < 1e-6, "the table's diagonal differs from the plain table by %.3g", diagonal);
}

static int render_diff(lc_Brick *b, const lc_RenderOptions *kopt, lc_Reference *ref, const lc_RenderOptions *ropt,
                       lc_DiffStats *d)
{
  lc_Err err = {0};
  lc_Image *k = NULL, *c = NULL;
  int rc = lc_render(renderer, b, kopt, &k, NULL, &err);
  CHECK(rc == LC_OK, "render: %s", err.msg);
  if (rc == LC_OK) rc = lc_reference_render(ref, ropt, &c, NULL, &err);
  CHECK(rc == LC_OK, "reference: %s", err.msg);
  if (rc == LC_OK) rc = lc_image_diff(k, c, d, NULL, &err);
  lc_image_free(k);
  lc_image_free(c);
  return rc;
}

/* opt rendered with the shortcuts and by the general path, and their difference. */
static int shortcuts_diff(lc_Brick *b, const lc_RenderOptions *opt, lc_DiffStats *d)
{
  lc_Image *fast = NULL, *general = NULL;
  lc_Err err = {0};
  int rc = render_fast_and_general(b, opt, &fast, &general, NULL, NULL, d, &err);
  CHECK(rc == LC_OK, "shortcuts: %s", err.msg);
  lc_image_free(fast);
  lc_image_free(general);
  return rc;
}

/* The case pre-integration is for: the ball's level set 128, a spike of
   opacity 1 two stored values wide, is a shell half a voxel thick. At steps
   2 and 4 plain sampling mostly steps over it (mean dE76 over 5 against a
   plain reference at step 0.05, fine enough to see it); pre-integrated, the
   kernel is within 1.5 of that reference and within 0.3 of its own (the
   reference integrating each segment itself), and its shortcuts move no
   pixel by more than 0.5 against skipping nothing. */
static void test_thin_shell(lc_Brick *b, lc_Reference *ref)
{
  lc_TF shell;
  make_tf(&shell, (const double[][5]){{0, 0, 0, 0, 0}, {127 / 255.0, 1, 0.7, 0.3, 0}, {128 / 255.0, 1, 0.7, 0.3, 1},
                                      {129 / 255.0, 1, 0.7, 0.3, 0}}, 4, LC_TF_NORMALISED);
  const double dir[3] = {-0.6, 0.64, -0.48};
  lc_RenderOptions fine = lc_render_defaults();
  fine.width = fine.height = 96;
  fine.tf = &shell;
  fine.camera = view(lc_brick_header(b), dir);
  fine.step = 0.05;
  lc_Err err = {0};
  lc_Image *truth = NULL;
  if (lc_reference_render(ref, &fine, &truth, NULL, &err) != LC_OK) {
    CHECK(0, "reference: %s", err.msg);
    return;
  }
  const double steps[2] = {2, 4};
  for (int s = 0; s < 2; s++) {
    lc_RenderOptions opt = fine;
    opt.step = steps[s];
    lc_DiffStats missed, caught, own;
    lc_Image *plain = NULL, *pre = NULL;
    int rc = lc_render(renderer, b, &opt, &plain, NULL, &err);
    opt.preintegrate = 1;
    if (rc == LC_OK) rc = lc_render(renderer, b, &opt, &pre, NULL, &err);
    if (rc == LC_OK) rc = lc_image_diff(plain, truth, &missed, NULL, &err);
    if (rc == LC_OK) rc = lc_image_diff(pre, truth, &caught, NULL, &err);
    if (rc == LC_OK) rc = render_diff(b, &opt, ref, &opt, &own);
    CHECK(rc == LC_OK, "thin shell at step %g: %s", steps[s], err.msg);
    if (rc == LC_OK) {
      printf("  thin shell, step %g, against step 0.05: plain mean dE76 %.3f (p99 %.2f), pre-integrated %.3f "
             "(p99 %.2f); pre-integrated kernel vs reference mean %.3f max %.2f\n", steps[s], missed.de76_mean,
             missed.de76_p99, caught.de76_mean, caught.de76_p99, own.de76_mean, own.de76_max);
      CHECK(missed.de76_mean > 5, "step %g: plain sampling catches the shell (mean dE76 %.3f)", steps[s],
            missed.de76_mean);
      CHECK(caught.de76_mean < 1.5, "step %g: pre-integrated mean dE76 %.3f against step 0.05", steps[s],
            caught.de76_mean);
      CHECK(own.de76_mean < 0.3, "step %g: pre-integrated kernel vs reference mean dE76 %.3f", steps[s],
            own.de76_mean);
    }
    lc_DiffStats skipped;
    if (rc == LC_OK && shortcuts_diff(b, &opt, &skipped) == LC_OK) {
      printf("  thin shell, step %g: shortcuts vs general path max dE76 %.3f\n", steps[s], skipped.de76_max);
      CHECK(skipped.de76_max <= 0.5, "step %g: the shortcuts move a pixel by %.3f dE76", steps[s], skipped.de76_max);
    }
    lc_image_free(plain);
    lc_image_free(pre);
  }
  lc_image_free(truth);
}

/* Real CT at L0, pre-integrated: the kernel (its 256^2 tables, bilinear)
   against the reference (each segment integrated at its values) with a
   smooth TF under II (as closely as plain frames must, test_render.c: mean <
   0.5, max < 3), lit too, and with a spike one stored value wide, where the
   table's cell is the spike's width (mean < 0.5); NB, which differs from the
   reference at block faces already, within that difference (plain NB's,
   times 1.5, and 0.2). With the smooth TF at step 0.25, pre-integration
   changes the plain image by a mean below 0.3 (it assumes the value linear
   between samples, which the plain midpoint does not, so at coarser steps
   over a curved field it is a little further from a fine reference: see
   docs/TRADEOFF.md). */
static void test_chest(lc_Brick *b, const lc_TF *smooth)
{
  lc_Err err = {0};
  lc_Reference *ref = lc_reference_new(b, &err);
  CHECK(ref != NULL, "reference: %s", err.msg);
  if (!ref) return;
  lc_TF spike;
  const double d = 1.0 / 255;
  make_tf(&spike, (const double[][5]){{0, 0, 0, 0, 0}, {0.4 - d, 1, 0.8, 0.6, 0}, {0.4, 1, 0.8, 0.6, 1},
                                      {0.4 + d, 1, 0.8, 0.6, 0}}, 4, LC_TF_NORMALISED);
  const double dir[3] = {0.3, 0.9, -0.2};
  struct { const char *what; const lc_TF *tf; lc_Sampling sampling; int lit; double step, mean, max; } cases[] = {
    {"smooth TF, II, step 1", smooth, LC_II, 0, 1, 0.5, 3},
    {"smooth TF, II, step 1, lit", smooth, LC_II, 1, 1, 0.5, 3},
    {"spike TF, II, step 2", &spike, LC_II, 0, 2, 0.5, 100},
  };
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    lc_RenderOptions opt = lc_render_defaults();
    opt.width = opt.height = 96;
    opt.tf = cases[i].tf;
    opt.camera = view(lc_brick_header(b), dir);
    opt.sampling = cases[i].sampling;
    opt.step = cases[i].step;
    opt.preintegrate = 1;
    if (cases[i].lit) opt.shading = lc_shading_defaults();
    lc_DiffStats dd;
    if (render_diff(b, &opt, ref, &opt, &dd) != LC_OK) continue;
    printf("  CT chest, %s: pre-integrated kernel vs reference mean dE76 %.3f p99 %.2f max %.2f\n", cases[i].what,
           dd.de76_mean, dd.de76_p99, dd.de76_max);
    CHECK(dd.de76_mean < cases[i].mean && dd.de76_max < cases[i].max, "%s: mean dE76 %.3f max %.2f", cases[i].what,
          dd.de76_mean, dd.de76_max);
  }
  lc_RenderOptions opt = lc_render_defaults();
  opt.width = opt.height = 96;
  opt.tf = smooth;
  opt.camera = view(lc_brick_header(b), dir);
  opt.sampling = LC_NB;
  opt.step = 2;
  lc_DiffStats nb_plain, nb_pre;
  if (render_diff(b, &opt, ref, &opt, &nb_plain) == LC_OK) {
    opt.preintegrate = 1;
    if (render_diff(b, &opt, ref, &opt, &nb_pre) == LC_OK) {
      printf("  CT chest, smooth TF, NB, step 2: kernel vs reference mean dE76 pre-integrated %.3f, plain %.3f\n",
             nb_pre.de76_mean, nb_plain.de76_mean);
      CHECK(nb_pre.de76_mean < 1.5 * nb_plain.de76_mean + 0.2, "NB: pre-integrated mean dE76 %.3f, plain %.3f",
            nb_pre.de76_mean, nb_plain.de76_mean);
    }
  }
  opt = lc_render_defaults();
  opt.width = opt.height = 96;
  opt.tf = smooth;
  opt.camera = view(lc_brick_header(b), dir);
  opt.step = 0.25;
  lc_Image *plain = NULL, *pre = NULL;
  lc_DiffStats change;
  int rc = lc_render(renderer, b, &opt, &plain, NULL, &err);
  opt.preintegrate = 1;
  if (rc == LC_OK) rc = lc_render(renderer, b, &opt, &pre, NULL, &err);
  if (rc == LC_OK) rc = lc_image_diff(plain, pre, &change, NULL, &err);
  CHECK(rc == LC_OK, "smooth TF: %s", err.msg);
  if (rc == LC_OK) {
    printf("  CT chest, smooth TF, step 0.25: pre-integrated vs plain mean dE76 %.3f max %.2f\n", change.de76_mean,
           change.de76_max);
    CHECK(change.de76_mean < 0.3, "smooth TF at step 0.25: pre-integration moves the image by mean %.3f",
          change.de76_mean);
  }
  lc_image_free(plain);
  lc_image_free(pre);
  lc_reference_free(ref);
}

/* Pre-integrated frames over a checkerboard of L0 and L2 blocks: skipped space
   (whose last sample the kernel fetches as the next segment's front) and II's
   shortcuts against the general path, which skips nothing, no pixel by more
   than 0.5 dE76, with a spike in the TF at step 2. */
static void test_shortcuts(lc_Brick *b)
{
  lc_TF tf;
  make_tf(&tf, (const double[][5]){{0, 0, 0, 0, 0}, {0.3, 1, 0.8, 0.6, 0}, {0.31, 1, 0.8, 0.6, 1},
                                   {0.32, 1, 0.8, 0.6, 0}, {0.6, 1, 1, 1, 0}, {1, 1, 1, 1, 0.5}}, 6, LC_TF_NORMALISED);
  const lc_BrickHeader *h = lc_brick_header(b);
  uint8_t *board = checkerboard(h, 2);
  const double dir[3] = {-0.6, 0.64, -0.48};
  for (int s = 0; s < 2; s++) {
    lc_RenderOptions opt = lc_render_defaults();
    opt.width = opt.height = 96;
    opt.tf = &tf;
    opt.camera = view(h, dir);
    opt.levels = board;
    opt.step = 2;
    opt.sampling = s ? LC_II : LC_NB;
    opt.preintegrate = 1;
    lc_DiffStats d;
    if (shortcuts_diff(b, &opt, &d) == LC_OK) {
      printf("  pre-integrated checkerboard L0/L2, %s: shortcuts vs general path max dE76 %.3f\n", s ? "II" : "NB",
             d.de76_max);
      CHECK(d.de76_max <= 0.5, "%s: the shortcuts move a pixel by %.3f dE76", s ? "II" : "NB", d.de76_max);
    }
  }
  free(board);
}

/* The segment from the last skipped sample into the slab's face: the sample
   after the skip lies past the face's middle (value 0.5 and more) at step 2,
   so only a segment that starts in the air before it crosses the spike at
   0.3; the kernel fetches that start, and its frame is the general path's
   (which skips nothing) within 0.5 dE76 everywhere, and shows the spike
   (mean dE76 over 5 from a TF without it). */
static void test_skip_front(void)
{
  lc_Brick *b = prep_made("slab", slab);
  if (!b) return;
  lc_TF spike, none;
  make_tf(&spike, (const double[][5]){{0, 0, 0, 0, 0}, {0.29, 1, 0.5, 0.2, 0}, {0.3, 1, 0.5, 0.2, 1},
                                      {0.31, 1, 0.5, 0.2, 0}}, 4, LC_TF_NORMALISED);
  make_tf(&none, (const double[][5]){{0, 1, 0.5, 0.2, 0}, {1, 1, 0.5, 0.2, 0}}, 2, LC_TF_NORMALISED);
  const double dir[3] = {1, 0.05, 0.03};
  lc_RenderOptions opt = lc_render_defaults();
  opt.width = opt.height = 64;
  opt.tf = &spike;
  opt.camera = view(lc_brick_header(b), dir);
  opt.step = 2;
  opt.preintegrate = 1;
  lc_DiffStats d, shown;
  lc_Image *with = NULL, *without = NULL;
  lc_Err err = {0};
  if (shortcuts_diff(b, &opt, &d) == LC_OK) {
    printf("  slab face after skipped air, step 2: shortcuts vs general path max dE76 %.3f\n", d.de76_max);
    CHECK(d.de76_max <= 0.5, "slab: the skip moves a pixel by %.3f dE76", d.de76_max);
  }
  int rc = lc_render(renderer, b, &opt, &with, NULL, &err);
  opt.tf = &none;
  if (rc == LC_OK) rc = lc_render(renderer, b, &opt, &without, NULL, &err);
  if (rc == LC_OK) rc = lc_image_diff(with, without, &shown, NULL, &err);
  CHECK(rc == LC_OK && shown.de76_mean > 5, "slab: the spike shows by mean dE76 %.3f (%s)", rc == LC_OK ? shown.de76_mean : 0,
        err.msg);
  lc_image_free(with);
  lc_image_free(without);
  lc_brick_close(b);
}

int main(void)
{
  const char *base = getenv("LODCAST_TMP");
  snprintf(tmpdir, sizeof tmpdir, "%s/preint-XXXXXX", base && *base ? base : "/tmp");
  if (!mkdtemp(tmpdir)) return 1;
  test_segments();
  test_table();
  lc_Err err = {0};
  renderer = new_renderer(0, &err);
  CHECK(renderer != NULL, "OpenCL renderer: %s", err.msg);
  if (!renderer) return check_summary();
  lc_Brick *ball_brick = prep_made("ball", ball);
  lc_Reference *ball_ref = ball_brick ? lc_reference_new(ball_brick, &err) : NULL;
  if (ball_ref) test_thin_shell(ball_brick, ball_ref);
  lc_reference_free(ball_ref);
  lc_brick_close(ball_brick);
  lc_TF skin_bone;
  lc_tf_preset(&skin_bone, "ct-skin-bone", &err);
  char path[1200];
  snprintf(path, sizeof path, "%s/ct-chest-256x256x133-u8/LIDC2.mha", check_data_dir());
  lc_Brick *chest = prep_file(path, "chest", 16);
  if (chest) test_chest(chest, &skin_bone);
  if (chest) test_shortcuts(chest);
  test_skip_front();
  lc_brick_close(chest);
  lc_renderer_free(renderer);
  char cmd[1200];
  snprintf(cmd, sizeof cmd, "rm -rf '%s'", tmpdir);
  if (system(cmd) != 0) return 1;
  return check_summary();
}
