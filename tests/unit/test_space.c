/* Index <-> world (space.c) and framing (lc_camera_frame): the mapping and its
   inverse for rotated, sheared and flipped affines, the exact old mapping for
   files without orientation, world bounds, the affine checks, and cameras for
   each named view in RAS and LPS. */
#include <math.h>
#include <string.h>

#include "check.h"
#include "lodcast.h"
#include "space.h"

static lc_BrickHeader header_with(const double affine[3][3], const double origin[3], lc_AnatomicalSpace space)
{
  lc_BrickHeader h;
  memset(&h, 0, sizeof h);
  h.dims[0] = 40, h.dims[1] = 30, h.dims[2] = 20;
  memcpy(h.affine, affine, sizeof h.affine);
  memcpy(h.origin, origin, sizeof h.origin);
  lc_space_column_norms(affine, h.spacing);
  h.space = space;
  return h;
}

static double rnd(void) { return (double)(rng() % 2000001) / 1000000.0 - 1.0; } /* [-1, 1] */

static void test_round_trip(void)
{
  int worst_ok = 1;
  for (int trial = 0; trial < 200; trial++) {
    double a[3][3], o[3];
    for (int r = 0; r < 3; r++) {
      for (int c = 0; c < 3; c++) a[r][c] = (r == c ? 2.0 : 0.0) + rnd(); /* sheared, far from singular */
      o[r] = 100 * rnd();
    }
    if (lc_space_check("t", "affine", a, o, NULL) != LC_OK) continue;
    lc_BrickHeader h = header_with(a, o, LC_SPACE_UNKNOWN);
    lc_Space s;
    lc_space_from_header(&h, &s);
    for (int k = 0; k < 10; k++) {
      const double cell[3] = {40 * (rnd() + 1) / 2, 30 * (rnd() + 1) / 2, 20 * (rnd() + 1) / 2};
      double w[3], back[3];
      lc_space_to_world(&s, cell, w);
      lc_space_to_cell(&s, w, back);
      for (int i = 0; i < 3; i++) worst_ok &= fabs(back[i] - cell[i]) < 1e-10;
    }
    /* voxel (1, 2, 3)'s centre is cell (1.5, 2.5, 3.5), at affine * (1, 2, 3) + origin */
    const double centre[3] = {1.5, 2.5, 3.5};
    double w[3];
    lc_space_to_world(&s, centre, w);
    for (int r = 0; r < 3; r++) worst_ok &= fabs(w[r] - (a[r][0] + 2 * a[r][1] + 3 * a[r][2] + o[r])) < 1e-10;
    double lin[3][3], inv[3][3];
    lc_space_linear(&h, lin, inv);
    for (int r = 0; r < 3; r++)
      for (int c = 0; c < 3; c++) {
        double p = inv[r][0] * lin[0][c] + inv[r][1] * lin[1][c] + inv[r][2] * lin[2][c];
        worst_ok &= fabs(p - (r == c)) < 1e-12;
      }
  }
  CHECK(worst_ok, "cell -> world -> cell, voxel centres at affine * index + origin, inv * lin = I");
}

/* A file without orientation: world = cell * spacing exactly, as before. */
static void test_default_frame(void)
{
  const double spacing[3] = {3.2, 0.7, 1.5};
  double a[3][3], o[3];
  lc_space_default(spacing, a, o);
  lc_BrickHeader h = header_with(a, o, LC_SPACE_UNKNOWN);
  lc_Space s;
  lc_space_from_header(&h, &s);
  int exact = 1;
  for (int k = 0; k < 1000; k++) {
    const double cell[3] = {40 * (rnd() + 1) / 2, 30 * (rnd() + 1) / 2, 20 * (rnd() + 1) / 2};
    double w[3];
    lc_space_to_world(&s, cell, w);
    for (int i = 0; i < 3; i++) exact &= w[i] == cell[i] * spacing[i];
  }
  CHECK(exact, "default frame: world is exactly cell * spacing");
  double lo[3], hi[3], c[3];
  lc_brick_world_bounds(&h, lo, hi);
  lc_brick_world_centre(&h, c);
  for (int i = 0; i < 3; i++) {
    CHECK(lo[i] == 0 && hi[i] == h.dims[i] * spacing[i], "default bounds along %d: %g .. %g", i, lo[i], hi[i]);
    CHECK_NEAR(c[i], 0.5 * h.dims[i] * spacing[i], 1e-12, "default centre");
  }
}

/* Bounds of a rotated box: every corner inside, each face touched by one. */
static void test_bounds(void)
{
  const double t = 0.4;
  const double a[3][3] = {{cos(t), -sin(t), 0}, {sin(t) * 0.5, cos(t) * 0.5, 0}, {0, 0, -2}};
  const double o[3] = {5, -7, 11};
  lc_BrickHeader h = header_with(a, o, LC_SPACE_RAS);
  lc_Space s;
  lc_space_from_header(&h, &s);
  double lo[3], hi[3], got_lo[3] = {INFINITY, INFINITY, INFINITY}, got_hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  lc_brick_world_bounds(&h, lo, hi);
  for (int k = 0; k < 8; k++) {
    const double corner[3] = {k & 1 ? 40 : 0, k & 2 ? 30 : 0, k & 4 ? 20 : 0};
    double w[3];
    lc_space_to_world(&s, corner, w);
    for (int i = 0; i < 3; i++) got_lo[i] = fmin(got_lo[i], w[i]), got_hi[i] = fmax(got_hi[i], w[i]);
  }
  for (int i = 0; i < 3; i++) {
    CHECK_NEAR(lo[i], got_lo[i], 1e-9, "rotated bounds, low end");
    CHECK_NEAR(hi[i], got_hi[i], 1e-9, "rotated bounds, high end");
  }
}

static void test_checks(void)
{
  const double ok[3][3] = {{0, 2, 0}, {-1, 0, 0}, {0, 0, 3}}, zero[3] = {0, 0, 0};
  lc_Err err = {0};
  CHECK(lc_space_check("f.nrrd", "space directions", ok, zero, &err) == LC_OK, "a rotation passes: %s", err.msg);
  struct { double a[3][3]; double o[3]; const char *want; } bad[] = {
    {{{1, 2, 0}, {0, 0, 0}, {0, 0, 1}}, {0, 0, 0}, "linearly dependent"},        /* x and y parallel */
    {{{1, 1, 0}, {0, 1e-7, 0}, {0, 0, 1}}, {0, 0, 0}, "linearly dependent"},     /* nearly so */
    {{{0, 0, 0}, {0, 1, 0}, {0, 0, 1}}, {0, 0, 0}, "direction along x is 0"},     /* a zero column */
    {{{1, 0, 0}, {0, NAN, 0}, {0, 0, 1}}, {0, 0, 0}, "axis y is not finite"},
    {{{1, 0, 0}, {0, 1, 0}, {0, 0, 1e-12}}, {0, 0, 0}, "along z is 1e-12"},       /* below LC_SPACING_MIN */
    {{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}, {0, INFINITY, 0}, "origin along y"},
  };
  for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
    memset(&err, 0, sizeof err);
    int rc = lc_space_check("f.nrrd", "space directions", bad[i].a, bad[i].o, &err);
    CHECK(rc != LC_OK && strstr(err.msg, "f.nrrd: space directions") && strstr(err.msg, bad[i].want),
          "bad affine %zu: %d '%s' (want '%s')", i, rc, err.msg, bad[i].want);
  }
}

/* From each side, in RAS and LPS: eye on the side's world axis, target the
   centre, up superior (anterior for superior and inferior), the box in view. */
static void test_frame(void)
{
  const double a[3][3] = {{2, 0, 0}, {0, 2, 0}, {0, 0, 4}}, o[3] = {-10, 20, 5};
  /* each view: the world axis toward it and its sign in RAS, and the axis that is up */
  const struct { lc_View view; const char *name; int axis, sign, up; } sides[] = {
    {LC_VIEW_ANTERIOR, "anterior", 1, 1, 2}, {LC_VIEW_POSTERIOR, "posterior", 1, -1, 2},
    {LC_VIEW_LEFT, "left", 0, -1, 2}, {LC_VIEW_RIGHT, "right", 0, 1, 2},
    {LC_VIEW_SUPERIOR, "superior", 2, 1, 1}, {LC_VIEW_INFERIOR, "inferior", 2, -1, 1},
  };
  for (int sp = 0; sp < 2; sp++) {
    lc_BrickHeader h = header_with(a, o, sp ? LC_SPACE_LPS : LC_SPACE_RAS);
    double lo[3], hi[3], c[3];
    lc_brick_world_bounds(&h, lo, hi);
    lc_brick_world_centre(&h, c);
    for (size_t i = 0; i < sizeof sides / sizeof sides[0]; i++) {
      lc_View parsed;
      CHECK(lc_view_parse(sides[i].name, &parsed) == 0 && parsed == sides[i].view, "parse %s", sides[i].name);
      lc_FrameOptions fo = lc_frame_defaults(sides[i].view);
      lc_Camera cam;
      lc_Err err = {0};
      CHECK(lc_camera_frame(&h, &fo, &cam, &err) == LC_OK && lc_camera_check(&cam, &err) == LC_OK, "%s", err.msg);
      const int ax = sides[i].axis;
      const double flip = sp && ax < 2 ? -1 : 1; /* LPS turns x and y round */
      const double up_flip = sp && sides[i].up == 1 ? -1 : 1;
      double d = cam.eye[ax] - cam.target[ax];
      CHECK(d * sides[i].sign * flip > 0, "%s in %s: eye on the wrong side (%g)", sides[i].name, sp ? "LPS" : "RAS", d);
      CHECK(cam.up[sides[i].up] == up_flip, "%s in %s: up %g %g %g", sides[i].name, sp ? "LPS" : "RAS", cam.up[0],
            cam.up[1], cam.up[2]);
      /* the box's front face, at distance |d| - half depth, fits the 30 degree view with the margin */
      const int up = sides[i].up, across = 3 - ax - up;
      double half_view = (fabs(d) - 0.5 * (hi[ax] - lo[ax])) * tan(15 * M_PI / 180);
      double need = fmax(0.5 * (hi[up] - lo[up]), 0.5 * (hi[across] - lo[across])) * 1.1;
      CHECK_NEAR(half_view, need, 1e-9, sides[i].name);
      for (int k = 0; k < 3; k++) {
        CHECK_NEAR(cam.target[k], c[k], 1e-12, "frame targets the centre");
        if (k != ax) CHECK_NEAR(cam.eye[k], c[k], 1e-12, "frame: eye on the axis through the centre");
      }
    }
  }
  lc_View v;
  CHECK(lc_view_parse("front", &v) != 0, "'front' is no view");
  lc_BrickHeader h = header_with(a, o, LC_SPACE_RAS);
  lc_Camera cam;
  lc_FrameOptions fo = lc_frame_defaults(LC_VIEW_LEFT);
  fo.ortho = 1;
  fo.margin = 1;
  fo.aspect = 2;
  CHECK(lc_camera_frame(&h, &fo, &cam, NULL) == LC_OK && cam.ortho, "ortho frame");
  /* from the left y runs across (60 mm, over an aspect of 2: 30) and z up (80 mm) */
  CHECK_NEAR(cam.ortho_height, 80, 1e-12, "ortho height holds the taller of z and y / aspect");
  fo = lc_frame_defaults(LC_VIEW_ANTERIOR);
  fo.has_box = 1;
  const double blo[3] = {0, 0, 0}, bhi[3] = {10, 10, 40};
  memcpy(fo.box_lo, blo, sizeof blo);
  memcpy(fo.box_hi, bhi, sizeof bhi);
  CHECK(lc_camera_frame(&h, &fo, &cam, NULL) == LC_OK && cam.target[2] == 20 && cam.target[0] == 5, "box frame");
  struct { double margin, fov, aspect, box_hi_z; const char *want; } bad[] = {
    {0, 30, 1, 40, "margin"}, {1, 180, 1, 40, "fov"}, {1, 30, -1, 40, "aspect"}, {1, 30, 1, -1, "box"},
  };
  for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
    lc_Err err = {0};
    fo.margin = bad[i].margin, fo.fov = bad[i].fov, fo.aspect = bad[i].aspect, fo.box_hi[2] = bad[i].box_hi_z;
    CHECK(lc_camera_frame(&h, &fo, &cam, &err) == LC_E_USAGE && strstr(err.msg, bad[i].want), "bad frame %zu: %s", i,
          err.msg);
  }
}

int main(void)
{
  CHECK_RNG_SEED(20261215ull);
  test_round_trip();
  test_default_frame();
  test_bounds();
  test_checks();
  test_frame();
  CHECK(strcmp(lc_space_name(LC_SPACE_RAS), "RAS") == 0 && strcmp(lc_space_name(LC_SPACE_LPS), "LPS") == 0 &&
            strcmp(lc_space_name((lc_AnatomicalSpace)7), "unknown") == 0,
        "space names");
  return check_summary();
}
