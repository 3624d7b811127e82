/* Lighting, gradient opacity and jitter: the OpenCL kernel's gradient build
   against the double-precision reference on real CT (NB and II, perspective
   and orthographic, shading and gradient opacity, the shortcuts against the
   general path), both against the colour Blinn-Phong predicts for a linear
   ramp (whose gradient is known: with anisotropic spacing too, and a constant
   volume for the zero gradient, and a sheared affine), a turned and moved
   volume lit as the axis-aligned one, gradient opacity against the TF it amounts to, jitter's
   phases and the same jitter in both renderers, and bad options. */
#include <stdint.h>
#include <string.h>
#include <unistd.h>

#include "../kernels/lc_shared.h"
#include "check.h"
#include "render_fixture.h"
#include "lodcast.h"
#include "render.h"
#include "space.h"



/* An n^3 u8 volume of value(x, y, z) with the NRRD geometry lines given, in
   blocks of `block`. */
static lc_Brick *prep_placed(const char *name, int n, const char *geometry, uint32_t block,
                             uint8_t (*value)(int, int, int))
{
  char path[1200];
  snprintf(path, sizeof path, "%s/%s.nrrd", tmpdir, name);
  FILE *f = fopen(path, "wb");
  CHECK(f != NULL, "%s: cannot write", path);
  if (!f) return NULL;
  fprintf(f, "NRRD0004\ntype: uchar\ndimension: 3\nsizes: %d %d %d\n%sencoding: raw\n\n", n, n, n, geometry);
  for (int z = 0; z < n; z++)
    for (int y = 0; y < n; y++)
      for (int x = 0; x < n; x++) fputc(value(x, y, z), f);
  fclose(f);
  return prep_file(path, name, block);
}

/* The same with NRRD spacings ("1 1 2.5"): no orientation. */
static lc_Brick *prep_made(const char *name, int n, const char *spacings, uint32_t block,
                           uint8_t (*value)(int, int, int))
{
  char geometry[200];
  snprintf(geometry, sizeof geometry, "spacings: %s\n", spacings);
  return prep_placed(name, n, geometry, block, value);
}

/* Looking at the volume's centre along `dir` (unit, in the volume's own
   frame), from `dist` times the box's half diagonal. */
static lc_Camera view(const lc_BrickHeader *h, const double dir[3], double dist, int ortho)
{
  lc_Camera c = {.fov = 30, .ortho = ortho, .up = {0, 0, 1}};
  double r = 0;
  for (int a = 0; a < 3; a++) {
    c.target[a] = 0.5 * h->dims[a] * h->spacing[a];
    r += c.target[a] * c.target[a];
  }
  r = sqrt(r);
  for (int a = 0; a < 3; a++) c.eye[a] = c.target[a] - dir[a] * dist * r;
  c.ortho_height = 2.2 * r;
  return in_world(h, c);
}

static lc_RenderOptions shaded_options(const lc_Brick *b, const lc_TF *tf, const double dir[3], int ortho,
                                       uint32_t size)
{
  lc_RenderOptions opt = lc_render_defaults();
  opt.width = opt.height = size;
  opt.tf = tf;
  opt.camera = view(lc_brick_header(b), dir, 2.5, ortho);
  opt.shading = lc_shading_defaults();
  return opt;
}

/* The kernel's and the reference's images of opt and their difference. */
static int both(lc_Brick *b, lc_Reference *ref, const lc_RenderOptions *opt, lc_Image **kernel, lc_Image **cpu,
                lc_DiffStats *d)
{
  lc_Err err = {0};
  *kernel = *cpu = NULL;
  int rc = lc_render(renderer, b, opt, kernel, NULL, &err);
  CHECK(rc == LC_OK, "render: %s", err.msg);
  if (rc == LC_OK) rc = lc_reference_render(ref, opt, cpu, NULL, &err);
  CHECK(rc == LC_OK, "reference: %s", err.msg);
  if (rc == LC_OK) rc = lc_image_diff(*kernel, *cpu, d, NULL, &err);
  return rc;
}

static int compare(lc_Brick *b, lc_Reference *ref, const lc_RenderOptions *opt, lc_DiffStats *d)
{
  lc_Image *k, *c;
  int rc = both(b, ref, opt, &k, &c, d);
  lc_image_free(k);
  lc_image_free(c);
  return rc;
}

/* Real CT at L0: kernel and reference agree, lit and with gradient opacity, as
   closely as unlit frames must (test_render.c: mean < 0.5, max < 3 dE76); the
   lit image is not the unlit one (gradient opacity from 2 % to 15 % of the
   value range per mm). II is trilinear at L0 like the reference;
   NB differs from it at block faces already unlit, and lit it stays within
   that difference (its gradients take the neighbouring block's NB values). */
static void test_against_reference(lc_Brick *b, const char *name, const lc_TF *tf)
{
  const double range = lc_brick_header(b)->value_max - lc_brick_header(b)->value_min;
  lc_Err err = {0};
  lc_Reference *ref = lc_reference_new(b, &err);
  CHECK(ref != NULL, "reference: %s", err.msg);
  if (!ref) return;
  const double oblique[3] = {-0.6, 0.64, -0.48}, side[3] = {1, 0, 0};
  struct { const char *what; const double *dir; int ortho, gradient_opacity; } views[] = {
    {"perspective, lit", oblique, 0, 0}, {"orthographic along x, lit", side, 1, 0},
    {"perspective, lit, gradient opacity", oblique, 0, 1}, {"orthographic, gradient opacity alone", oblique, 1, 2},
  };
  for (size_t i = 0; i < sizeof views / sizeof views[0]; i++) {
    lc_RenderOptions opt = shaded_options(b, tf, views[i].dir, views[i].ortho, 112);
    opt.gradient_opacity = (lc_GradientOpacity){.on = views[i].gradient_opacity != 0, .lo = 0.02 * range,
                                                .hi = 0.15 * range};
    opt.shading.on = views[i].gradient_opacity != 2;
    lc_DiffStats d, unlit;
    if (compare(b, ref, &opt, &d) != LC_OK) continue;
    printf("  %s, %s: kernel vs reference mean dE76 %.3f p99 %.3f max %.3f\n", name, views[i].what, d.de76_mean,
           d.de76_p99, d.de76_max);
    CHECK(d.de76_mean < 0.5 && d.de76_max < 3, "%s, %s: kernel vs reference mean dE76 %.3f max %.3f", name,
          views[i].what, d.de76_mean, d.de76_max);
    lc_RenderOptions plain = opt;
    plain.shading.on = plain.gradient_opacity.on = 0;
    lc_Image *lit = NULL, *flat = NULL;
    if (lc_render(renderer, b, &opt, &lit, NULL, &err) == LC_OK &&
        lc_render(renderer, b, &plain, &flat, NULL, &err) == LC_OK && lc_image_diff(lit, flat, &unlit, NULL, &err) == LC_OK)
      CHECK(unlit.de76_mean > 2, "%s, %s: the look changes the image (mean dE76 %.3f from unlit)", name,
            views[i].what, unlit.de76_mean);
    lc_image_free(lit);
    lc_image_free(flat);
  }
  lc_RenderOptions opt = shaded_options(b, tf, oblique, 0, 112);
  opt.sampling = LC_NB;
  lc_RenderOptions plain = opt;
  plain.shading.on = 0;
  lc_DiffStats lit, unlit;
  if (compare(b, ref, &opt, &lit) == LC_OK && compare(b, ref, &plain, &unlit) == LC_OK) {
    printf("  %s, NB: kernel vs reference mean dE76 lit %.3f, unlit %.3f\n", name, lit.de76_mean, unlit.de76_mean);
    CHECK(lit.de76_mean < 1.5 * unlit.de76_mean + 0.2, "%s, NB lit: mean dE76 %.3f against unlit NB's %.3f", name,
          lit.de76_mean, unlit.de76_mean);
  }
  lc_reference_free(ref);
}

/* A smooth ball, 32^3 in one block of 32, where NB is trilinear too, with the
   given spacing: NB and II lit against the reference. */
static uint8_t ball(int x, int y, int z)
{
  const double r = sqrt((x - 15.5) * (x - 15.5) + (y - 15.5) * (y - 15.5) + (z - 15.5) * (z - 15.5));
  return (uint8_t)(r < 15 ? 255 * (1 - r / 15) : 0);
}

static void test_ball(const char *spacings)
{
  lc_Brick *b = prep_made("ball", 32, spacings, 32, ball);
  lc_Err err = {0};
  lc_Reference *ref = b ? lc_reference_new(b, &err) : NULL;
  CHECK(!b || ref, "reference: %s", err.msg);
  const double points[3][5] = {{0.0, 0, 0, 0, 0}, {0.3, 0.9, 0.6, 0.4, 0.05}, {0.6, 1, 1, 1, 0.6}};
  lc_TF tf;
  lc_tf_init(&tf, points, 3, 0, &err);
  const double dir[3] = {-0.6, 0.64, -0.48};
  for (int s = 0; s < 2 && ref; s++) {
    lc_RenderOptions opt = shaded_options(b, &tf, dir, 0, 96);
    opt.sampling = s ? LC_II : LC_NB;
    lc_DiffStats d;
    if (compare(b, ref, &opt, &d) == LC_OK)
      CHECK(d.de76_mean < 0.5 && d.de76_max < 3, "ball, spacing %s, %s lit: kernel vs reference mean dE76 %.3f max "
            "%.3f", spacings, s ? "II" : "NB", d.de76_mean, d.de76_max);
  }
  lc_reference_free(ref);
  lc_brick_close(b);
}

/* The ball with spacing 1 x 1 x 2.5 axis-aligned, and the same voxels turned
   (space directions: a rotation by 30 degrees about z after 20 about x, times
   the spacing) and moved: lit from the same camera relative to the volume
   (test_render.c's mapping through the affine), the images are one, kernel
   (II and NB) and reference alike. (A rotation leaves |G g| as it is, so this
   shows the lit ray setup follows the affine; the sheared ramp below shows G.) */
static void test_turned_affine(void)
{
  const double cz = cos(M_PI / 6), sz = sin(M_PI / 6), cx = cos(M_PI / 9), sx = sin(M_PI / 9);
  const double rot[3][3] = {{cz, -sz * cx, sz * sx}, {sz, cz * cx, -cz * sx}, {0, sx, cx}}, spacing[3] = {1, 1, 2.5};
  char geometry[600];
  int len = snprintf(geometry, sizeof geometry, "space: right-anterior-superior\nspace directions:");
  for (int c = 0; c < 3; c++)
    len += snprintf(geometry + len, sizeof geometry - (size_t)len, " (%.17g,%.17g,%.17g)", rot[0][c] * spacing[c],
                    rot[1][c] * spacing[c], rot[2][c] * spacing[c]);
  snprintf(geometry + len, sizeof geometry - (size_t)len, "\nspace origin: (-40,25,300)\n");
  lc_Brick *plain = prep_made("ball-plain", 32, "1 1 2.5", 16, ball);
  lc_Brick *turned = prep_placed("ball-turned", 32, geometry, 16, ball);
  lc_Err err = {0};
  lc_Reference *ref[2] = {plain ? lc_reference_new(plain, &err) : NULL, turned ? lc_reference_new(turned, &err) : NULL};
  CHECK(ref[0] && ref[1], "references: %s", err.msg);
  const double points[3][5] = {{0.0, 0, 0, 0, 0}, {0.3, 0.9, 0.6, 0.4, 0.05}, {0.6, 1, 1, 1, 0.6}};
  lc_TF tf;
  lc_tf_init(&tf, points, 3, 0, &err);
  const double dir[3] = {-0.6, 0.64, -0.48};
  for (int k = 0; k < 3 && ref[0] && ref[1]; k++) {
    lc_Image *img[2] = {NULL, NULL};
    for (int v = 0; v < 2; v++) {
      lc_Brick *b = v ? turned : plain;
      lc_RenderOptions opt = shaded_options(b, &tf, dir, 0, 96);
      opt.sampling = k == 1 ? LC_NB : LC_II;
      int rc = k == 2 ? lc_reference_render(ref[v], &opt, &img[v], NULL, &err)
                      : lc_render(renderer, b, &opt, &img[v], NULL, &err);
      CHECK(rc == LC_OK, "turned ball: %s", err.msg);
    }
    lc_DiffStats d;
    const char *what = k == 0 ? "II" : k == 1 ? "NB" : "reference";
    if (img[0] && img[1] && lc_image_diff(img[0], img[1], &d, NULL, &err) == LC_OK) {
      printf("  lit ball turned and moved, %s: mean dE76 %.3f max %.3f from the axis-aligned one\n", what,
             d.de76_mean, d.de76_max);
      CHECK(d.de76_mean < 0.05 && d.de76_max < 2, "lit ball turned, %s: mean dE76 %.3f max %.3f", what, d.de76_mean,
            d.de76_max);
    }
    lc_image_free(img[0]);
    lc_image_free(img[1]);
  }
  lc_reference_free(ref[0]);
  lc_reference_free(ref[1]);
  lc_brick_close(plain);
  lc_brick_close(turned);
}

/* The ramp 4x + 3z: an index-space gradient (4, 0, 3), in world units
   (4 / sx, 0, 3 / sz). */
static uint8_t ramp(int x, int y, int z)
{
  (void)y;
  return (uint8_t)(4 * x + 3 * z);
}

static uint8_t hundred(int x, int y, int z)
{
  (void)x, (void)y, (void)z;
  return 100;
}

/* The largest difference (0..255) of pixel (x, y) in the middle half of img
   from grey level `want` (0..1). */
static double centre_error(const lc_Image *img, double want)
{
  double worst = 0;
  for (uint32_t y = img->height / 4; y < 3 * img->height / 4; y++)
    for (uint32_t x = img->width / 4; x < 3 * img->width / 4; x++)
      for (int c = 0; c < 3; c++)
        worst = fmax(worst, fabs(img->rgba[4 * ((size_t)y * img->width + x) + c] - 255 * want));
  return worst;
}

/* An opaque grey TF (0.5): every pixel is its ray's first sample, lit. On the
   ramp, orthographic rays along d, the normal n = G g / |G g| and
   c = |n.d| give 0.5 (0.1 + 0.7 c) + 0.2 c^10 under VTK's lighting, from the
   kernel (NB and II) and the reference, within one 8-bit level plus rounding,
   in the middle of the image (away from the clamped edges); with anisotropic
   spacing the normal is not the index-space one, and the colour that
   ignoring the spacing would give is more than 3 levels off. A constant volume
   has no gradient: 0.5 (0.1 + 0.7), no highlight. */
static void test_ramp_colour(const char *spacings, const double s[3], uint32_t block)
{
  lc_Brick *b = prep_made("ramp", 32, spacings, block, ramp);
  lc_Err err = {0};
  lc_Reference *ref = b ? lc_reference_new(b, &err) : NULL;
  CHECK(!b || ref, "reference: %s", err.msg);
  if (!ref) {
    lc_brick_close(b);
    return;
  }
  const double grey[2][5] = {{0, 0.5, 0.5, 0.5, 1}, {1, 0.5, 0.5, 0.5, 1}};
  lc_TF tf;
  lc_tf_init(&tf, grey, 2, 0, &err);
  const double len = sqrt(0.6 * 0.6 + 1 + 0.5 * 0.5), dir[3] = {0.6 / len, 1 / len, -0.5 / len}; /* into y = 0 */
  double n[3] = {4 / s[0], 0, 3 / s[2]}, ni[3] = {4, 0, 3};
  const double nl = sqrt(n[0] * n[0] + n[2] * n[2]), nil = 5;
  const double c = fabs(n[0] * dir[0] + n[2] * dir[2]) / nl, ci = fabs(ni[0] * dir[0] + ni[2] * dir[2]) / nil;
  const double want = 0.5 * (0.1 + 0.7 * c) + 0.2 * pow(c, 10), index_space = 0.5 * (0.1 + 0.7 * ci) + 0.2 * pow(ci, 10);
  if (s[0] != s[2])
    CHECK(fabs(want - index_space) * 255 > 3, "spacing %s: the test tells world from index normals (%.1f levels)",
          spacings, fabs(want - index_space) * 255);
  for (int k = 0; k < 3; k++) {
    if (k == 1 && block < 32) continue; /* NB takes a neighbour's clamped values near block faces */
    lc_RenderOptions opt = shaded_options(b, &tf, dir, 1, 64);
    opt.camera.ortho_height = 12; /* rays hit the middle of the y = 0 face */
    opt.sampling = k == 1 ? LC_NB : LC_II;
    lc_Image *img = NULL;
    int rc = k < 2 ? lc_render(renderer, b, &opt, &img, NULL, &err) : lc_reference_render(ref, &opt, &img, NULL, &err);
    CHECK(rc == LC_OK, "ramp: %s", err.msg);
    if (rc != LC_OK) continue;
    const double e = centre_error(img, want);
    const char *what = k == 0 ? "II" : k == 1 ? "NB" : "reference";
    printf("  ramp, spacing %s, block %u, %s: lit grey %.2f levels from Blinn-Phong's %.1f\n", spacings, block, what,
           e, 255 * want);
    CHECK(e <= 1.5, "ramp, spacing %s, %s: %.2f levels from %.1f", spacings, what, e, 255 * want);
    lc_image_free(img);
  }
  lc_reference_free(ref);
  lc_brick_close(b);
  b = prep_made("constant", 8, spacings, block, hundred);
  ref = b ? lc_reference_new(b, &err) : NULL;
  for (int k = 0; k < 2 && ref; k++) {
    lc_RenderOptions opt = shaded_options(b, &tf, dir, 1, 32);
    opt.camera.ortho_height = 3;
    lc_Image *img = NULL;
    int rc = k ? lc_reference_render(ref, &opt, &img, NULL, &err) : lc_render(renderer, b, &opt, &img, NULL, &err);
    if (rc == LC_OK)
      CHECK(centre_error(img, 0.5 * 0.8) <= 0.5, "constant volume, %s: zero gradient lit %.2f levels from %.1f",
            k ? "reference" : "kernel", centre_error(img, 0.4), 0.4 * 255);
    lc_image_free(img);
  }
  lc_reference_free(ref);
  lc_brick_close(b);
}

/* The ramp 4x + 3z under a sheared affine (space directions (1,0,0.6),
   (0,1,0), (0.4,0,2)): its world gradient is A^-T (4, 0, 3), not what the
   column norms alone (the spacing) would give; an orthographic view lit with
   VTK's lighting shows Blinn-Phong's grey for that normal, kernel and
   reference, and the normal without the shear would be more than 3 levels
   off. */
static void test_sheared_ramp(void)
{
  const double A[3][3] = {{1, 0, 0.4}, {0, 1, 0}, {0.6, 0, 2}}; /* columns: the axes' directions */
  char geometry[400];
  snprintf(geometry, sizeof geometry, "space: right-anterior-superior\nspace directions: (%g,%g,%g) (%g,%g,%g) "
           "(%g,%g,%g)\nspace origin: (5,-3,7)\n", A[0][0], A[1][0], A[2][0], A[0][1], A[1][1], A[2][1], A[0][2],
           A[1][2], A[2][2]);
  lc_Brick *b = prep_placed("ramp-sheared", 32, geometry, 16, ramp);
  lc_Err err = {0};
  lc_Reference *ref = b ? lc_reference_new(b, &err) : NULL;
  CHECK(!b || ref, "reference: %s", err.msg);
  if (!ref) {
    lc_brick_close(b);
    return;
  }
  const double grey[2][5] = {{0, 0.5, 0.5, 0.5, 1}, {1, 0.5, 0.5, 0.5, 1}};
  lc_TF tf;
  lc_tf_init(&tf, grey, 2, 0, &err);
  const double len = sqrt(0.6 * 0.6 + 1 + 0.5 * 0.5), dir[3] = {0.6 / len, 1 / len, -0.5 / len};
  lc_RenderOptions opt = shaded_options(b, &tf, dir, 1, 64);
  opt.camera.ortho_height = 12;
  double d[3], dn = 0;
  for (int a = 0; a < 3; a++) {
    d[a] = opt.camera.target[a] - opt.camera.eye[a];
    dn += d[a] * d[a];
  }
  /* A^-T g by solving A^T n = g; column norms alone: g_i / |A e_i|. */
  const double g[3] = {4, 0, 3};
  double At[3][3], n[3], naive[3], nl = 0, nv = 0, c = 0, ci = 0;
  for (int r = 0; r < 3; r++)
    for (int k = 0; k < 3; k++) At[r][k] = A[k][r];
  const double det = At[0][0] * (At[1][1] * At[2][2] - At[1][2] * At[2][1]) -
                     At[0][1] * (At[1][0] * At[2][2] - At[1][2] * At[2][0]) +
                     At[0][2] * (At[1][0] * At[2][1] - At[1][1] * At[2][0]);
  for (int i = 0; i < 3; i++) { /* Cramer's rule */
    double M[3][3];
    memcpy(M, At, sizeof M);
    for (int r = 0; r < 3; r++) M[r][i] = g[r];
    n[i] = (M[0][0] * (M[1][1] * M[2][2] - M[1][2] * M[2][1]) - M[0][1] * (M[1][0] * M[2][2] - M[1][2] * M[2][0]) +
            M[0][2] * (M[1][0] * M[2][1] - M[1][1] * M[2][0])) / det;
    const double norm = sqrt(A[0][i] * A[0][i] + A[1][i] * A[1][i] + A[2][i] * A[2][i]);
    naive[i] = g[i] / norm;
    nl += n[i] * n[i];
    nv += naive[i] * naive[i];
  }
  for (int a = 0; a < 3; a++) c += n[a] * d[a], ci += naive[a] * d[a];
  c = fabs(c) / sqrt(nl * dn), ci = fabs(ci) / sqrt(nv * dn);
  const double want = 0.5 * (0.1 + 0.7 * c) + 0.2 * pow(c, 10), without = 0.5 * (0.1 + 0.7 * ci) + 0.2 * pow(ci, 10);
  CHECK(fabs(want - without) * 255 > 3, "the shear moves the lit grey by %.1f levels only", fabs(want - without) * 255);
  for (int k = 0; k < 2; k++) {
    lc_Image *img = NULL;
    int rc = k ? lc_reference_render(ref, &opt, &img, NULL, &err) : lc_render(renderer, b, &opt, &img, NULL, &err);
    CHECK(rc == LC_OK, "sheared ramp: %s", err.msg);
    if (rc != LC_OK) continue;
    const double e = centre_error(img, want);
    printf("  ramp, sheared affine, %s: lit grey %.2f levels from Blinn-Phong's %.1f (without the shear %.1f)\n",
           k ? "reference" : "II", e, 255 * want, 255 * without);
    CHECK(e <= 1.5, "sheared ramp, %s: %.2f levels from %.1f", k ? "reference" : "II", e, 255 * want);
    lc_image_free(img);
  }
  lc_reference_free(ref);
  lc_brick_close(b);
}

/* Gradient opacity on the ramp (|G g| = 5 data units per mm at spacing 1),
   orthographic rays along y (so every sample has that gradient): a TF of
   opacity 0.1 ramped from 0 at 0 to 1 at 10 is the TF of opacity 0.05 without
   it; with lo above 5 nothing shows; with lo = hi below 5 everything does. In
   the kernel and the reference alike, unlit. */
static void test_gradient_opacity(void)
{
  lc_Brick *b = prep_made("ramp-iso", 32, "1 1 1", 16, ramp);
  lc_Err err = {0};
  lc_Reference *ref = b ? lc_reference_new(b, &err) : NULL;
  CHECK(!b || ref, "reference: %s", err.msg);
  const double opaque[2][5] = {{0, 0.5, 0.5, 0.5, 0.1}, {1, 0.5, 0.5, 0.5, 0.1}};
  const double half[2][5] = {{0, 0.5, 0.5, 0.5, 0.05}, {1, 0.5, 0.5, 0.5, 0.05}};
  lc_TF tf_opaque, tf_half;
  lc_tf_init(&tf_opaque, opaque, 2, 0, &err);
  lc_tf_init(&tf_half, half, 2, 0, &err);
  const double dir[3] = {0, 1, 0};
  for (int k = 0; k < 2 && ref; k++) {
    lc_RenderOptions opt = lc_render_defaults();
    opt.width = opt.height = 48;
    opt.camera = view(lc_brick_header(b), dir, 2.5, 1);
    opt.camera.ortho_height = 12;
    lc_Image *ramped = NULL, *halved = NULL, *none = NULL, *all = NULL, *plain = NULL;
    const char *what = k ? "reference" : "kernel";
    int rc = LC_OK;
#define DRAW(img)                                                                                              \
  if (rc == LC_OK)                                                                                             \
  rc = k ? lc_reference_render(ref, &opt, &img, NULL, &err) : lc_render(renderer, b, &opt, &img, NULL, &err)
    opt.tf = &tf_half;
    DRAW(halved);
    opt.tf = &tf_opaque;
    DRAW(plain);
    opt.gradient_opacity = (lc_GradientOpacity){.on = 1, .lo = 0, .hi = 10};
    DRAW(ramped);
    opt.gradient_opacity = (lc_GradientOpacity){.on = 1, .lo = 5.5, .hi = 20};
    DRAW(none);
    opt.gradient_opacity = (lc_GradientOpacity){.on = 1, .lo = 4.5, .hi = 4.5};
    DRAW(all);
#undef DRAW
    CHECK(rc == LC_OK, "gradient opacity, %s: %s", what, err.msg);
    if (rc == LC_OK) {
      lc_DiffStats d;
      double ramp_vs_half = 0, all_vs_plain = 0, none_max = 0;
      for (size_t i = 0; i < (size_t)48 * 48 * 4; i++) {
        size_t x = (i / 4) % 48, y = i / 4 / 48;
        if (i % 4 == 3 || x < 12 || x >= 36 || y < 12 || y >= 36) continue;
        ramp_vs_half = fmax(ramp_vs_half, abs(ramped->rgba[i] - halved->rgba[i]));
        all_vs_plain = fmax(all_vs_plain, abs(all->rgba[i] - plain->rgba[i]));
      }
      for (size_t i = 0; i < (size_t)48 * 48 * 4; i++)
        if (i % 4 != 3) none_max = fmax(none_max, none->rgba[i]);
      CHECK(ramp_vs_half <= 1, "%s: ramp 0..10 at |grad| 5 vs opacity 1/2: %.0f levels apart", what, ramp_vs_half);
      CHECK(all_vs_plain <= 1, "%s: step at 4.5 vs without: %.0f levels apart", what, all_vs_plain);
      CHECK(none_max == 0, "%s: ramp from 5.5 shows something (max level %.0f)", what, none_max);
      CHECK(lc_image_diff(plain, halved, &d, NULL, &err) == LC_OK && d.de76_mean > 3,
            "%s: opacity 0.05 differs from 0.1 (mean dE76 %.3f)", what, d.de76_mean);
    }
    lc_image_free(ramped);
    lc_image_free(halved);
    lc_image_free(none);
    lc_image_free(all);
    lc_image_free(plain);
  }
  lc_reference_free(ref);
  lc_brick_close(b);
}

/* Lit frames on a checkerboard of levels L0/L2 and a hybrid selection: the
   shortcuts (II's margins and uniform neighbourhoods, own-brick fetches for
   gradients) against the general path, no pixel by more than 0.5 dE76. */
static void test_shortcuts(lc_Brick *b, const lc_TF *tf)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  uint8_t *board = checkerboard(h, 2);
  const double dir[3] = {-0.6, 0.64, -0.48};
  for (int s = 0; s < 2; s++) {
    lc_RenderOptions opt = shaded_options(b, tf, dir, 0, 96);
    opt.levels = board;
    opt.sampling = s ? LC_II : LC_NB;
    opt.gradient_opacity = (lc_GradientOpacity){.on = 1, .lo = 2, .hi = 30};
    lc_Image *fast = NULL, *general = NULL;
    lc_Err err = {0};
    lc_DiffStats d;
    int rc = render_fast_and_general(b, &opt, &fast, &general, NULL, NULL, &d, &err);
    CHECK(rc == LC_OK, "shortcuts: %s", err.msg);
    if (rc == LC_OK) {
      printf("  lit checkerboard L0/L2, %s: shortcuts vs general path max dE76 %.3f\n", s ? "II" : "NB", d.de76_max);
      CHECK(d.de76_max <= 0.5, "lit, %s: the shortcuts move a pixel by %.3f dE76", s ? "II" : "NB", d.de76_max);
    }
    lc_image_free(fast);
    lc_image_free(general);
  }
  free(board);
}

/* Jitter's phases over a 512 x 512 image lie in [0, 1), average 1/2 and
   are not the same along a row; at step 2 (where the phase moves the samples
   most) the kernel's jittered frame is the reference's jittered one, far
   closer than to the reference without jitter; two jittered frames are one. */
static void test_jitter(lc_Brick *b, const lc_TF *tf)
{
  double sum = 0, lo = 1, hi = 0;
  uint32_t same = 0;
  for (uint32_t y = 0; y < 512; y++)
    for (uint32_t x = 0; x < 512; x++) {
      const double p = lc_jitter_phase(x, y);
      sum += p;
      lo = fmin(lo, p);
      hi = fmax(hi, p);
      same += x && p == lc_jitter_phase(x - 1, y);
    }
  CHECK(lo >= 0 && hi < 1 && fabs(sum / (512 * 512) - 0.5) < 0.01 && same < 8,
        "jitter phases in [%g, %g], mean %g, %u equal to their left neighbour", lo, hi, sum / (512 * 512), same);
  lc_Err err = {0};
  lc_Reference *ref = lc_reference_new(b, &err);
  if (!ref) return;
  const double dir[3] = {-0.6, 0.64, -0.48};
  lc_RenderOptions opt = shaded_options(b, tf, dir, 0, 112);
  opt.shading.on = 0;
  opt.step = 2;
  opt.jitter = 1;
  lc_Image *k = NULL, *c = NULL, *again = NULL, *fixed = NULL;
  lc_DiffStats same_jitter, other, twice;
  lc_RenderOptions unjittered = opt;
  unjittered.jitter = 0;
  if (both(b, ref, &opt, &k, &c, &same_jitter) == LC_OK &&
      lc_reference_render(ref, &unjittered, &fixed, NULL, &err) == LC_OK &&
      lc_image_diff(k, fixed, &other, NULL, &err) == LC_OK && lc_render(renderer, b, &opt, &again, NULL, &err) == LC_OK &&
      lc_image_diff(k, again, &twice, NULL, &err) == LC_OK) {
    printf("  jitter at step 2: kernel vs reference mean dE76 %.3f max %.3f (vs the unjittered reference: mean %.3f)\n",
           same_jitter.de76_mean, same_jitter.de76_max, other.de76_mean);
    CHECK(same_jitter.de76_mean < 0.5 && same_jitter.de76_max < 3 && other.de76_mean > 4 * same_jitter.de76_mean,
          "jitter: kernel vs jittered reference mean %.3f max %.3f, vs unjittered mean %.3f", same_jitter.de76_mean,
          same_jitter.de76_max, other.de76_mean);
    CHECK(memcmp(k->rgba, again->rgba, (size_t)k->width * k->height * 4) == 0, "two jittered frames differ");
  }
  lc_image_free(k);
  lc_image_free(c);
  lc_image_free(again);
  lc_image_free(fixed);
  lc_reference_free(ref);
}

static void test_bad_options(lc_Brick *b, const lc_TF *tf)
{
  const double dir[3] = {0, 1, 0};
  struct { const char *what; lc_Shading s; lc_GradientOpacity g; } bad[] = {
    {"ambient 1.5", {1, 1.5, 0.7, 0.2, 10}, {0}},
    {"shininess -1", {1, 0.1, 0.7, 0.2, -1}, {0}},
    {"diffuse NaN", {1, 0.1, NAN, 0.2, 10}, {0}},
    {"gradient opacity {3, 2}", {0}, {1, 3, 2}},
    {"gradient opacity {-1, 2}", {0}, {1, -1, 2}},
  };
  for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
    lc_RenderOptions opt = shaded_options(b, tf, dir, 0, 16);
    opt.shading = bad[i].s;
    opt.gradient_opacity = bad[i].g;
    lc_Err err = {0};
    lc_Image *img = NULL;
    int rc = lc_render(renderer, b, &opt, &img, NULL, &err);
    CHECK(rc == LC_E_USAGE && !img && (strstr(err.msg, "shading") || strstr(err.msg, "gradient opacity")),
          "%s: rc %d, %s", bad[i].what, rc, err.msg);
    lc_image_free(img);
  }
}

int main(void)
{
  const char *base = getenv("LODCAST_TMP");
  snprintf(tmpdir, sizeof tmpdir, "%s/shading-XXXXXX", base && *base ? base : "/tmp");
  if (!mkdtemp(tmpdir)) return 1;
  lc_Err err = {0};
  renderer = new_renderer(0, &err);
  CHECK(renderer != NULL, "OpenCL renderer: %s", err.msg);
  if (!renderer) return check_summary();
  lc_TF skin_bone, bone;
  lc_tf_preset(&skin_bone, "ct-skin-bone", &err);
  lc_tf_preset(&bone, "ct-bone", &err);
  char path[1200];
  snprintf(path, sizeof path, "%s/ct-chest-256x256x133-u8/LIDC2.mha", check_data_dir());
  lc_Brick *chest = prep_file(path, "chest", 16);
  snprintf(path, sizeof path, "%s/ct-head-64x64x93-i16/quarter.nhdr", check_data_dir());
  lc_Brick *head = prep_file(path, "head", 16);
  if (chest) test_against_reference(chest, "CT chest (u8, 1.4 x 1.4 x 2.5 mm)", &skin_bone);
  if (head) test_against_reference(head, "CT head (u16, 3.2 x 3.2 x 1.5 mm)", &bone);
  test_ball("1 1 1");
  test_ball("1 1 2.5");
  test_ramp_colour("1 1 1", (const double[3]){1, 1, 1}, 16);
  test_ramp_colour("1 1 3", (const double[3]){1, 1, 3}, 16);
  test_ramp_colour("2 1 1", (const double[3]){2, 1, 1}, 32);
  test_gradient_opacity();
  test_turned_affine();
  test_sheared_ramp();
  if (chest) test_shortcuts(chest, &skin_bone);
  if (chest) test_jitter(chest, &skin_bone);
  if (chest) test_bad_options(chest, &skin_bone);
  lc_brick_close(chest);
  lc_brick_close(head);
  lc_renderer_free(renderer);
  char cmd[1200];
  snprintf(cmd, sizeof cmd, "rm -rf '%s'", tmpdir);
  if (system(cmd) != 0) return 1;
  return check_summary();
}
