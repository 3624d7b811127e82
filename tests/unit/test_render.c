/* The OpenCL ray caster against the double-precision CPU reference on real CT
   data: L0 agreement (perspective, orthographic, outside, inside, axis-aligned
   and grazing rays), II against NB on a checkerboard of levels, II at a uniform
   level against trilinear on that level, and determinism. */
#include <stdint.h>
#include <string.h>
#include <unistd.h>

#include "brickfile.h"
#include "check.h"
#include "render_fixture.h"
#include "metrics.h"
#include "camera.h"
#include "lodcast.h"
#include "render.h"
#include "space.h"



static lc_Brick *prep_data(const char *rel, const char *name, uint32_t block)
{
  char path[1200];
  snprintf(path, sizeof path, "%s/%s", check_data_dir(), rel);
  return prep_file(path, name, block);
}

/* Preps an n^3 u8 volume of value(x, y, z) with the given NRRD spacings, written
   to tmpdir/NAME.nrrd first. */
static lc_Brick *prep_made(const char *name, int n, const char *spacings, uint8_t (*value)(int, int, int))
{
  char path[1200];
  snprintf(path, sizeof path, "%s/%s.nrrd", tmpdir, name);
  FILE *f = fopen(path, "wb");
  CHECK(f != NULL, "%s: cannot write", path);
  if (!f) return NULL;
  fprintf(f, "NRRD0004\ntype: uchar\ndimension: 3\nsizes: %d %d %d\nspacings: %s\nencoding: raw\n\n", n, n, n,
          spacings);
  for (int z = 0; z < n; z++)
    for (int y = 0; y < n; y++)
      for (int x = 0; x < n; x++) fputc(value(x, y, z), f);
  fclose(f);
  return prep_file(path, name, 16);
}

/* A camera looking at the volume's centre from direction dir (unit, in the
   volume's own frame), at `dist` times the box's half diagonal. */
static lc_Camera view(const lc_BrickHeader *h, const double dir[3], double dist, int ortho)
{
  lc_Camera c = {.fov = 30, .ortho = ortho, .up = {0, 0, 1}};
  double r = 0;
  for (int a = 0; a < 3; a++) {
    c.target[a] = 0.5 * h->dims[a] * h->spacing[a];
    r += c.target[a] * c.target[a];
  }
  r = sqrt(r);
  for (int a = 0; a < 3; a++) c.eye[a] = c.target[a] + dir[a] * dist * r;
  if (fabs(dir[2]) > 0.99) c.up[0] = 0, c.up[1] = 1, c.up[2] = 0;
  c.ortho_height = 2.2 * r;
  return in_world(h, c);
}

/* Defaults at size x size, with tf, looking at b's centre from dir (perspective). */
static lc_RenderOptions options_for(const lc_Brick *b, const lc_TF *tf, const double dir[3], double dist,
                                    uint32_t size)
{
  lc_RenderOptions opt = lc_render_defaults();
  opt.width = opt.height = size;
  opt.tf = tf;
  opt.camera = view(lc_brick_header(b), dir, dist, 0);
  return opt;
}

typedef struct Compare {
  lc_DiffStats d;
  uint64_t samples_kernel, samples_reference;
} Compare;

static int compare(lc_Brick *b, lc_Reference *ref, const lc_RenderOptions *opt, const lc_RenderOptions *ref_opt,
                   Compare *out)
{
  lc_Err err = {0};
  lc_Image *a = NULL, *r = NULL;
  lc_RenderStats sa, sr;
  int rc = lc_render(renderer, b, opt, &a, &sa, &err);
  CHECK(rc == LC_OK, "render: %s", err.msg);
  if (rc == LC_OK) rc = lc_reference_render(ref, ref_opt ? ref_opt : opt, &r, &sr, &err);
  CHECK(rc == LC_OK, "reference: %s", err.msg);
  if (rc == LC_OK) rc = lc_image_diff(a, r, &out->d, NULL, &err);
  if (rc == LC_OK) {
    out->samples_kernel = sa.samples;
    out->samples_reference = sr.samples;
  }
  lc_image_free(a);
  lc_image_free(r);
  return rc;
}

static void test_l0_against_reference(lc_Brick *b, const char *name, const lc_TF *tf)
{
  lc_Err err = {0};
  lc_Reference *ref = lc_reference_new(b, &err);
  CHECK(ref != NULL, "reference volume: %s", err.msg);
  if (!ref) return;
  const double front[3] = {0, -1, 0}, oblique[3] = {0.6, -0.64, 0.48}, axis_x[3] = {1, 0, 0}, top[3] = {0, 0, 1};
  struct { const char *what; const double *dir; double dist; int ortho; } views[] = {
    {"perspective outside", oblique, 2.5, 0}, {"orthographic outside", oblique, 2.5, 1},
    {"perspective along +x", axis_x, 2.5, 0}, {"orthographic along z (axis-aligned rays)", top, 2.5, 1},
    {"perspective inside", oblique, 0.3, 0}, {"orthographic inside", front, 0.2, 1},
  };
  for (size_t i = 0; i < sizeof views / sizeof views[0]; i++) {
    lc_RenderOptions opt = lc_render_defaults();
    opt.width = 128, opt.height = 112;
    opt.tf = tf;
    opt.camera = view(lc_brick_header(b), views[i].dir, views[i].dist, views[i].ortho);
    Compare c;
    if (compare(b, ref, &opt, NULL, &c) != LC_OK) continue;
    CHECK(c.d.de76_mean < 0.5 && c.d.de76_max < 3, "%s, %s: kernel vs reference mean dE76 %.3f max %.3f", name,
          views[i].what, c.d.de76_mean, c.d.de76_max);
    /* The kernel skips transparent blocks; the reference samples everything. */
    CHECK(c.samples_kernel > 0 && c.samples_kernel <= c.samples_reference + c.samples_reference / 100,
          "%s, %s: samples %llu vs %llu", name, views[i].what, (unsigned long long)c.samples_kernel,
          (unsigned long long)c.samples_reference);
  }
  /* Grazing: orthographic rays exactly in the plane y = 0 of the box's face. */
  lc_RenderOptions opt = lc_render_defaults();
  opt.width = 96, opt.height = 96;
  opt.tf = tf;
  double ext_x = lc_brick_header(b)->dims[0] * lc_brick_header(b)->spacing[0], ext_z = lc_brick_header(b)->dims[2] * lc_brick_header(b)->spacing[2];
  opt.camera = in_world(lc_brick_header(b), (lc_Camera){.eye = {-10, 0, 0.5 * ext_z}, .target = {ext_x, 0, 0.5 * ext_z},
                                                         .up = {0, 0, 1}, .ortho = 1, .ortho_height = 2 * ext_z});
  Compare c;
  if (compare(b, ref, &opt, NULL, &c) == LC_OK)
    CHECK(c.d.de76_max < 3, "%s, grazing rays on a face: max dE76 %.3f", name, c.d.de76_max);
  lc_reference_free(ref);
}

/* A far eye: the kernel's float positions must not lose the volume's own
   precision. Orthographic views from 1e2 to 1e12 voxels before the volume's
   bounding sphere are one image
   (the distance does not matter there), and it is the reference's;
   perspective views framed to the volume (the fov shrinking with distance)
   agree with the reference up to 1e8 voxels away. */
static void test_far_eye(lc_Brick *b, const char *name, const lc_TF *tf)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  lc_Err err = {0};
  lc_Reference *ref = lc_reference_new(b, &err);
  CHECK(ref != NULL, "reference volume: %s", err.msg);
  if (!ref) return;
  const double dir[3] = {0.6, -0.64, 0.48};
  double radius = 0; /* the box's half diagonal, world units */
  for (int a = 0; a < 3; a++) radius += 0.25 * h->dims[a] * h->spacing[a] * h->dims[a] * h->spacing[a];
  radius = sqrt(radius);
  const double voxel = fmin(h->spacing[0], fmin(h->spacing[1], h->spacing[2]));
  lc_Image *near = NULL;
  for (int e = 2; e <= 12; e++) {
    lc_RenderOptions opt = options_for(b, tf, dir, 1, 96);
    opt.camera = view(h, dir, (radius + pow(10.0, e) * voxel) / radius, 1);
    lc_Image *img = NULL;
    if (lc_render(renderer, b, &opt, &img, NULL, &err) != LC_OK) {
      CHECK(0, "%s, orthographic at 1e%d voxels: %s", name, e, err.msg);
      break;
    }
    lc_DiffStats d = {0};
    if (near && lc_image_diff(img, near, &d, NULL, &err) == LC_OK)
      CHECK(d.de76_max < 1, "%s, orthographic at 1e%d voxels against 1e2: mean dE76 %.3f max %.3f", name, e,
            d.de76_mean, d.de76_max);
    if (e == 12) {
      Compare c;
      if (compare(b, ref, &opt, NULL, &c) == LC_OK)
        CHECK(c.d.de76_mean < 0.5 && c.d.de76_max < 3, "%s, orthographic at 1e12 voxels: kernel vs reference mean "
              "dE76 %.3f max %.3f", name, c.d.de76_mean, c.d.de76_max);
    }
    if (near) lc_image_free(img);
    else near = img;
  }
  lc_image_free(near);
  for (int e = 2; e <= 8; e += 2) {
    lc_RenderOptions opt = options_for(b, tf, dir, 1, 96);
    const double dist = radius + pow(10.0, e) * voxel;
    opt.camera = view(h, dir, dist / radius, 0);
    opt.camera.fov = 2.2 * atan(radius / dist) * 180 / M_PI;
    Compare c;
    if (compare(b, ref, &opt, NULL, &c) == LC_OK)
      CHECK(c.d.de76_mean < 0.5 && c.d.de76_max < 3, "%s, perspective at 1e%d voxels (fov %.3g): kernel vs "
            "reference mean dE76 %.3f max %.3f", name, e, opt.camera.fov, c.d.de76_mean, c.d.de76_max);
  }
  lc_reference_free(ref);
}

static uint8_t ball(int x, int y, int z)
{
  const double r = sqrt((x - 15.5) * (x - 15.5) + (y - 15.5) * (y - 15.5) + (z - 15.5) * (z - 15.5));
  return (uint8_t)(r < 15 ? 255 * (1 - r / 15) : 0);
}

/* Spacing (1e-6, 1, 1) mm: in world units the volume is a sheet, in voxels a
   cube; the kernel, which works in voxels, shows the reference's image. */
static void test_anisotropic_spacing(const lc_TF *tf)
{
  lc_Brick *b = prep_made("sheet", 32, "1e-6 1 1", ball);
  lc_Reference *ref = NULL;
  lc_Err err = {0};
  if (b) ref = lc_reference_new(b, &err);
  CHECK(!b || ref != NULL, "reference volume: %s", err.msg);
  const double dir[3] = {0.6, -0.64, 0.48};
  for (int ortho = 0; ortho < 2 && ref; ortho++) {
    lc_RenderOptions opt = options_for(b, tf, dir, 2.5, 96);
    opt.camera = view(lc_brick_header(b), dir, 2.5, ortho);
    Compare c;
    if (compare(b, ref, &opt, NULL, &c) == LC_OK)
      CHECK(c.d.de76_mean < 0.5 && c.d.de76_max < 3, "spacing 1e-6 x 1 x 1, %s: kernel vs reference mean dE76 %.3f "
            "max %.3f", ortho ? "orthographic" : "perspective", c.d.de76_mean, c.d.de76_max);
  }
  lc_reference_free(ref);
  lc_brick_close(b);
}

static uint8_t hundred(int x, int y, int z)
{
  (void)x, (void)y, (void)z;
  return 100;
}

/* Constant volumes (8^3 and 1^3 of 100): every value normalises to 0, and a
   raw-unit TF is evaluated at the value itself. An orthographic ray along y
   through the middle crosses n voxels, so with opacity a per voxel the pixel
   is colour * (1 - (1 - a)^n) on black, from the kernel and the reference. */
static void test_constant_volume(void)
{
  const double raw[3][5] = {{0, 0, 0, 0, 0}, {100, 1, 0.5, 0, 0.3}, {200, 1, 1, 1, 1}};
  const double normalised[2][5] = {{0, 1, 0.5, 0, 0.5}, {1, 1, 1, 1, 1}};
  lc_TF tfs[2];
  lc_Err err = {0};
  lc_tf_init(&tfs[0], raw, 3, 1, &err);
  lc_tf_init(&tfs[1], normalised, 2, 0, &err);
  const double alpha[2] = {0.3, 0.5};
  for (int n = 1; n <= 8; n += 7) {
    char name[32];
    snprintf(name, sizeof name, "constant-%d", n);
    lc_Brick *b = prep_made(name, n, "1 1 1", hundred);
    lc_Reference *ref = b ? lc_reference_new(b, &err) : NULL;
    for (int t = 0; t < 2 && ref; t++) {
      lc_RenderOptions opt = lc_render_defaults();
      opt.width = opt.height = 9;
      opt.tf = &tfs[t];
      opt.camera = (lc_Camera){.eye = {0.5 * n, -50, 0.5 * n}, .target = {0.5 * n, 0.5 * n, 0.5 * n}, .up = {0, 0, 1},
                               .ortho = 1, .ortho_height = 1.5 * n};
      const double cover = 1 - pow(1 - alpha[t], n);
      const int want[3] = {(int)lround(255 * cover), (int)lround(127.5 * cover), 0};
      lc_Image *img[2] = {NULL, NULL};
      int rc = lc_render(renderer, b, &opt, &img[0], NULL, &err);
      if (rc == LC_OK) rc = lc_reference_render(ref, &opt, &img[1], NULL, &err);
      CHECK(rc == LC_OK, "constant %d^3: %s", n, err.msg);
      for (int k = 0; k < 2 && rc == LC_OK; k++) {
        const uint8_t *px = img[k]->rgba + 4 * (4 * 9 + 4);
        CHECK(abs(px[0] - want[0]) <= 1 && abs(px[1] - want[1]) <= 1 && px[2] <= 1,
              "constant %d^3, %s TF, %s: pixel %d,%d,%d, want %d,%d,%d", n, t ? "normalised" : "raw-unit",
              k ? "reference" : "kernel", px[0], px[1], px[2], want[0], want[1], want[2]);
      }
      lc_image_free(img[0]);
      lc_image_free(img[1]);
    }
    lc_reference_free(ref);
    lc_brick_close(b);
  }
}

/* A sharp TF on u16 data (raw units: transparent to 1000, opaque from 1001):
   the default table, one entry per stored value here, matches the reference,
   which evaluates the TF itself; 1024 entries (3.8 values each) smear it. */
static void test_sharp_tf(lc_Brick *b)
{
  const double points[4][5] = {{0, 0, 0, 0, 0}, {1000, 0, 0, 0, 0}, {1001, 1, 0.9, 0.8, 1}, {4000, 1, 0.9, 0.8, 1}};
  lc_TF tf;
  lc_Err err = {0};
  lc_tf_init(&tf, points, 4, 1, &err);
  lc_Reference *ref = lc_reference_new(b, &err);
  CHECK(ref != NULL, "reference volume: %s", err.msg);
  const double dir[3] = {0.6, -0.64, 0.48};
  for (int coarse = 0; coarse < 2 && ref; coarse++) {
    lc_RenderOptions opt = options_for(b, &tf, dir, 2.5, 96);
    opt.tf_size = coarse ? 1024 : 0;
    Compare c;
    if (compare(b, ref, &opt, NULL, &c) != LC_OK) continue;
    printf("  sharp raw TF on u16, %s table: kernel vs reference mean dE76 %.3f p99 %.3f max %.3f\n",
           coarse ? "a 1024-entry" : "the default", c.d.de76_mean, c.d.de76_p99, c.d.de76_max);
    if (coarse) CHECK(c.d.de76_max > 3, "a 1024-entry table smears the step: max dE76 %.3f", c.d.de76_max);
    else CHECK(c.d.de76_mean < 0.5 && c.d.de76_max < 3, "sharp TF, default table: mean dE76 %.3f max %.3f",
               c.d.de76_mean, c.d.de76_max);
  }
  lc_reference_free(ref);
}

/* Rays along the 32 mm of a slab whose smallest spacing is 1e-6 mm would take
   6.4e7 samples each at step 0.5: they stop at LC_MAX_SAMPLES_PER_RAY, are
   counted, and the kernel and the reference stop at the same sample. */
static void test_sample_cap(void)
{
  lc_Brick *b = prep_made("grazing-slab", 32, "1e-6 1 1", ball);
  lc_Err err = {0};
  lc_Reference *ref = b ? lc_reference_new(b, &err) : NULL;
  CHECK(!b || ref, "reference volume: %s", err.msg);
  if (!ref) {
    lc_brick_close(b);
    return;
  }
  const double faint[2][5] = {{0, 0, 0, 0, 0}, {1, 1, 1, 1, 1e-7}}; /* no ray becomes opaque */
  lc_TF tf;
  lc_tf_init(&tf, faint, 2, 0, &err);
  lc_RenderOptions opt = lc_render_defaults();
  opt.width = opt.height = 4;
  opt.tf = &tf;
  opt.camera = (lc_Camera){.eye = {16e-6, -10, 16}, .target = {16e-6, 16, 16}, .up = {0, 0, 1}, .ortho = 1,
                           .ortho_height = 16e-6}; /* 4x4 rays within the slab's 32e-6 mm */
  lc_Image *img[2] = {NULL, NULL};
  lc_RenderStats st[2];
  int rc = lc_render(renderer, b, &opt, &img[0], &st[0], &err);
  if (rc == LC_OK) rc = lc_reference_render(ref, &opt, &img[1], &st[1], &err);
  lc_DiffStats d = {0};
  if (rc == LC_OK) rc = lc_image_diff(img[0], img[1], &d, NULL, &err);
  CHECK(rc == LC_OK, "grazing slab: %s", err.msg);
  if (rc == LC_OK) {
    printf("  grazing slab: %llu of %llu rays capped (reference %llu), %llu samples, max dE76 against the reference "
           "%.3f\n", (unsigned long long)st[0].rays_capped, (unsigned long long)st[0].rays_in_volume,
           (unsigned long long)st[1].rays_capped, (unsigned long long)st[0].samples, d.de76_max);
    CHECK(st[0].rays_in_volume == 16 && st[0].rays_capped > 0 && st[0].rays_capped == st[1].rays_capped &&
              st[0].samples <= 16ull * LC_MAX_SAMPLES_PER_RAY,
          "grazing slab: %llu rays, %llu capped (reference %llu), %llu samples", (unsigned long long)st[0].rays_in_volume,
          (unsigned long long)st[0].rays_capped, (unsigned long long)st[1].rays_capped,
          (unsigned long long)st[0].samples);
    CHECK(d.de76_max < 3, "grazing slab: kernel against reference max dE76 %.3f", d.de76_max);
  }
  lc_image_free(img[0]);
  lc_image_free(img[1]);
  lc_reference_free(ref);
  lc_brick_close(b);
}


static void test_ii_beats_nb(lc_Brick *b, const char *name, const lc_TF *tf, const double dir[3], double dist)
{
  lc_Err err = {0};
  lc_Reference *ref = lc_reference_new(b, &err);
  if (!ref) return;
  uint8_t *levels = checkerboard(lc_brick_header(b), 2);
  lc_RenderOptions opt = options_for(b, tf, dir, dist, 160);
  opt.levels = levels;
  Compare nb, ii;
  opt.sampling = LC_NB;
  int ok = compare(b, ref, &opt, NULL, &nb) == LC_OK;
  opt.sampling = LC_II;
  ok = ok && compare(b, ref, &opt, NULL, &ii) == LC_OK;
  if (ok) {
    printf("  %s checkerboard L0/L2: NB mean dE76 %.3f p99 %.3f, II mean %.3f p99 %.3f\n", name, nb.d.de76_mean,
           nb.d.de76_p99, ii.d.de76_mean, ii.d.de76_p99);
    CHECK(ii.d.de76_mean < nb.d.de76_mean, "%s: II mean dE76 %.3f must be below NB's %.3f", name, ii.d.de76_mean,
          nb.d.de76_mean);
    CHECK(ii.d.de76_p99 < nb.d.de76_p99, "%s: II p99 dE76 %.3f must be below NB's %.3f", name, ii.d.de76_p99,
          nb.d.de76_p99);
  }
  free(levels);
  lc_reference_free(ref);
}

/* The shortcuts (II's margins and uniform neighbourhoods, empty-space
   skipping) against the general path that weighs all 8 blocks everywhere and
   skips nothing: for a checkerboard of levels and for hybrid selections with
   culled blocks at 4:1 and 8:1, no pixel moves by more than 0.5 Delta E, and
   the blended samples are the share the shortcuts could not avoid. */
static void test_shortcuts(lc_Brick *b, const char *name, const lc_TF *tf, const double dir[3], double dist)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  lc_RenderOptions opt = options_for(b, tf, dir, dist, 128);
  uint8_t *board = checkerboard(h, 2);
  lc_Selection sel[2] = {{0}, {0}};
  const char *what[3] = {"checkerboard L0/L2", "hybrid 4:1", "hybrid 8:1"};
  const uint8_t *levels[3] = {board, NULL, NULL};
  lc_Err err = {0};
  for (int k = 0; k < 2; k++) {
    const lc_LodOptions lo = {.policy = LC_LOD_HYBRID, .threshold = 1e-9, .tf = tf, .camera = opt.camera,
                              .width = opt.width, .height = opt.height,
                              .budget_mb = (double)h->dims[0] * h->dims[1] * h->dims[2] *
                                           lc_voxel_size(h->stored_type) / 1048576.0 / (k ? 8 : 4)};
    CHECK(lc_lod_select(b, &lo, &sel[k], &err) == LC_OK, "%s: %s", what[k + 1], err.msg);
    levels[k + 1] = sel[k].levels;
  }
  for (int k = 0; k < 3; k++) {
    if (!levels[k]) continue;
    opt.levels = levels[k];
    lc_Image *fast = NULL, *general = NULL;
    lc_RenderStats sf, sg;
    lc_DiffStats d;
    int rc = render_fast_and_general(b, &opt, &fast, &general, &sf, &sg, &d, &err);
    CHECK(rc == LC_OK, "%s, %s: %s", name, what[k], err.msg);
    if (rc == LC_OK) {
      printf("  %s %s: shortcuts vs general path max dE76 %.3f; %.1f %% of %llu samples blended 8 blocks "
             "(general path: %llu samples)\n", name, what[k], d.de76_max, 100.0 * sf.samples_blended / sf.samples,
             (unsigned long long)sf.samples, (unsigned long long)sg.samples);
      CHECK(d.de76_max <= 0.5, "%s, %s: the shortcuts move a pixel by %.3f dE76", name, what[k], d.de76_max);
      CHECK(sg.samples_blended == sg.samples && sg.samples >= sf.samples && sf.samples_blended < sf.samples,
            "%s, %s: the general path blends every sample (%llu of %llu), the shortcuts fewer (%llu of %llu)", name,
            what[k], (unsigned long long)sg.samples_blended, (unsigned long long)sg.samples,
            (unsigned long long)sf.samples_blended, (unsigned long long)sf.samples);
    }
    lc_image_free(fast);
    lc_image_free(general);
  }
  for (int k = 0; k < 2; k++) lc_selection_free(&sel[k]);
  free(board);
}

/* Rays are cast only for the pixels whose rays can cross the volume's box
   (volume_pixels in src/raycast.c): the rest show the background. Against the
   general path, which casts every pixel: the volume in a corner of an image
   of odd size (tiles cut by the rectangle's edges), orthographic and
   perspective; the volume off screen (no ray cast); an eye inside the volume
   (every ray cast and crossing it; there the general path's other
   differences, no skipping and II blending every sample, show as up to 0.7
   dE76 with voxels this large on screen, so its bound is 1). */
static void test_volume_pixels(lc_Brick *b, const char *name, const lc_TF *tf)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  double centre[3], r = 0;
  for (int a = 0; a < 3; a++) {
    centre[a] = 0.5 * h->dims[a] * h->spacing[a];
    r += centre[a] * centre[a];
  }
  r = sqrt(r);
  enum { CORNER, OFF_SCREEN, INSIDE };
  const struct {
    const char *what;
    double eye[3], target[3]; /* from the centre, in bounding radii */
    int ortho, where;
  } views[] = {
      {"orthographic, volume in a corner", {2.0, 0.9, 0.7}, {0.0, 0.9, 0.7}, 1, CORNER},
      {"perspective, volume in a corner", {2.5, -0.8, -0.6}, {0.0, -0.8, -0.6}, 0, CORNER},
      {"orthographic, volume off screen", {2.0, 3.0, 0.0}, {0.0, 3.0, 0.0}, 1, OFF_SCREEN},
      {"perspective, eye inside the volume", {0.1, 0.05, 0.02}, {-1.0, 0.0, 0.0}, 0, INSIDE},
  };
  lc_Err err = {0};
  for (size_t v = 0; v < sizeof views / sizeof views[0]; v++) {
    lc_Camera c = {.fov = 40, .ortho = views[v].ortho, .ortho_height = 1.5 * r, .up = {0, 0, 1}};
    for (int a = 0; a < 3; a++) {
      c.eye[a] = centre[a] + views[v].eye[a] * r;
      c.target[a] = centre[a] + views[v].target[a] * r;
    }
    lc_RenderOptions opt = lc_render_defaults();
    opt.width = 203, opt.height = 131;
    opt.tf = tf;
    opt.camera = in_world(h, c);
    opt.background[0] = 0.2, opt.background[1] = 0.4, opt.background[2] = 0.6;
    lc_Image *fast = NULL, *general = NULL;
    lc_RenderStats sf, sg;
    lc_DiffStats d;
    int rc = render_fast_and_general(b, &opt, &fast, &general, &sf, &sg, &d, &err);
    CHECK(rc == LC_OK, "%s, %s: %s", name, views[v].what, err.msg);
    if (rc == LC_OK) {
      const size_t pixels = (size_t)opt.width * opt.height;
      size_t background = 0; /* pixels of the background's colour, (51, 102, 153) */
      for (size_t px = 0; px < pixels; px++)
        background += fast->rgba[4 * px] == 51 && fast->rgba[4 * px + 1] == 102 && fast->rgba[4 * px + 2] == 153 &&
                      fast->rgba[4 * px + 3] == 255;
      const int where = views[v].where;
      printf("  %s, %s: %llu rays cross the volume, %zu of %zu pixels background; max dE76 %.3f against every "
             "pixel cast\n", name, views[v].what, (unsigned long long)sf.rays_in_volume, background, pixels,
             d.de76_max);
      CHECK(d.de76_max <= (where == INSIDE ? 1.0 : 0.5) && sf.rays_in_volume == sg.rays_in_volume,
            "%s, %s: max dE76 %.3f, %llu rays cross the volume against %llu with every pixel cast", name,
            views[v].what, d.de76_max, (unsigned long long)sf.rays_in_volume, (unsigned long long)sg.rays_in_volume);
      CHECK(where == CORNER ? background > pixels / 2 && background < pixels && sf.rays_in_volume > 0
            : where == OFF_SCREEN ? background == pixels && sf.rays_in_volume == 0
                                  : background == 0 && sf.rays_in_volume == pixels,
            "%s, %s: %zu of %zu pixels background, %llu rays cross the volume", name, views[v].what, background,
            pixels, (unsigned long long)sf.rays_in_volume);
    }
    lc_image_free(fast);
    lc_image_free(general);
  }
}

/* The hybrid policy's levels (threshold 0) for opt's frame under a budget of
   1/ratio of L0's bytes, as bench_peers.lua's R:1 frames (lc_selection_free
   frees *sel). */
static int select_budgeted(const lc_Brick *b, const lc_TF *tf, const lc_RenderOptions *opt, double ratio,
                           lc_Selection *sel, lc_Err *err)
{
  lc_LodOptions lo = {.policy = LC_LOD_FIXED, .level = 0, .tf = tf, .camera = opt->camera, .width = opt->width,
                      .height = opt->height};
  lc_Selection full;
  int rc = lc_lod_select(b, &lo, &full, err);
  if (rc != LC_OK) return rc;
  lo = (lc_LodOptions){.policy = LC_LOD_HYBRID, .budget_mb = (double)full.bytes / 1048576.0 / ratio, .tf = tf,
                       .camera = opt->camera, .width = opt->width, .height = opt->height};
  lc_selection_free(&full);
  return lc_lod_select(b, &lo, sel, err);
}

/* opt rendered by packets of `width` rays per work item (1: one ray per item). */
static int render_packet(lc_Brick *b, const lc_RenderOptions *opt, int width, lc_Image **img, lc_RenderStats *st,
                         lc_Err *err)
{
  lc_renderer_set_packet(renderer, width);
  int rc = lc_render(renderer, b, opt, img, st, err);
  lc_renderer_set_packet(renderer, 0);
  return rc;
}

/* The packet kernel (NB and II frames on CPUs) against the one-ray kernel, per
   packet width: at L0, on a checkerboard of L0 and L2 and one of L0 and L4
   (bricks of one voxel), adaptive on the first checkerboard, jittered at L0,
   II at L0, on both checkerboards and on a hybrid selection under an 8:1
   budget (several levels side by side, and culled blocks, whose stand-ins
   blend as L0: what II's vector blend must weigh as ii_sample does; a blend
   that took a stand-in's own level for its half voxel passes the
   checkerboards but moves this case's pixels by 28 dE76), each with
   the shortcuts (empty-space skipping) on and off, at a size that leaves partial tiles. The same rays in
   the box, the samples and the blended II samples within 1e-5 of each other and
   no pixel more than 1 dE76 apart: under -cl-fast-relaxed-math the compiler
   fuses multiplies and adds differently in vector code, so a sum may differ in
   its last bit, a channel by one level (0.51 dE76 seen) and a ray may stop one
   sample sooner or later at ERT or a face (5 in 3.1 million seen). The bound is shown to reject a
   wrong level: the checkerboard moves pixels by more; and NB in an II frame:
   II moves the L0/L2 checkerboard's pixels by more. II near faces (the
   blended samples, and every sample with the shortcuts off) is ii_sample on
   the lane, so those counts must be there too: none at L0 (its blocks are
   uniform), all with the shortcuts off. */
static void test_packet_matches_one_ray(lc_Brick *b, const char *name, const lc_TF *tf, const double dir[3],
                                        double dist)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  lc_RenderOptions base = options_for(b, tf, dir, dist, 128);
  base.width = 125, base.height = 97;
  uint8_t *board2 = checkerboard(h, 2), *board4 = checkerboard(h, 4);
  lc_Err err = {0};
  lc_Selection mixed = {0};
  CHECK(select_budgeted(b, tf, &base, 8, &mixed, &err) == LC_OK, "%s: hybrid selection under 8:1: %s", name, err.msg);
  if (mixed.levels) {
    int levels = 0;
    for (int l = 0; l < LC_MAX_LEVELS; l++) levels += mixed.blocks_per_level[l] > 0;
    CHECK(levels >= 3 && mixed.culled > 0, "%s: the 8:1 selection has %d levels and %u culled blocks: too plain a case",
          name, levels, mixed.culled);
  }
  struct { const char *what; const uint8_t *levels; int adaptive, jitter; lc_Sampling sampling; } cases[] = {
      {"nb L0", NULL, 0, 0, LC_NB},           {"nb L0 jittered", NULL, 0, 1, LC_NB},
      {"nb L0/L2", board2, 0, 0, LC_NB},      {"nb L0/L2 adaptive", board2, 1, 0, LC_NB},
      {"nb L0/L4", board4, 0, 0, LC_NB},      {"ii L0", NULL, 0, 0, LC_II},
      {"ii L0/L2", board2, 0, 0, LC_II},      {"ii L0/L4", board4, 0, 0, LC_II},
      {"ii hybrid 8:1", mixed.levels, 0, 0, LC_II},
  };
  const size_t nb_l0l2 = 2, ii_l0l2 = 6; /* the cases compared across */
  const int widths[] = {4, 8, 16};
  lc_Image *l0 = NULL, *nb_board2 = NULL;
  for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++)
    for (int shortcuts = 1; shortcuts >= 0; shortcuts--) {
      lc_RenderOptions opt = base;
      opt.levels = cases[c].levels;
      opt.adaptive = cases[c].adaptive;
      opt.jitter = cases[c].jitter;
      opt.sampling = cases[c].sampling;
      lc_renderer_set_shortcuts(renderer, shortcuts);
      lc_Image *one = NULL;
      lc_RenderStats s1;
      int rc = render_packet(b, &opt, 1, &one, &s1, &err);
      CHECK(rc == LC_OK, "%s, %s: one ray per item: %s", name, cases[c].what, err.msg);
      double worst = 0, worst_samples = 0, worst_blended = 0;
      if (rc == LC_OK && opt.sampling == LC_II)
        CHECK(shortcuts ? s1.samples_blended <= s1.samples && (opt.levels == NULL) == (s1.samples_blended == 0)
                        : s1.samples_blended == s1.samples,
              "%s, %s, shortcuts %d: one ray per item blended %llu of %llu samples", name, cases[c].what, shortcuts,
              (unsigned long long)s1.samples_blended, (unsigned long long)s1.samples);
      for (size_t w = 0; rc == LC_OK && w < sizeof widths / sizeof widths[0]; w++) {
        lc_Image *packed = NULL;
        lc_RenderStats sp;
        lc_DiffStats d;
        rc = render_packet(b, &opt, widths[w], &packed, &sp, &err);
        if (rc == LC_OK) rc = lc_image_diff(packed, one, &d, NULL, &err);
        CHECK(rc == LC_OK, "%s, %s, packets of %d: %s", name, cases[c].what, widths[w], err.msg);
        if (rc == LC_OK) {
          worst = fmax(worst, d.de76_max);
          const double apart = fabs((double)sp.samples - (double)s1.samples);
          const double apart_blended = fabs((double)sp.samples_blended - (double)s1.samples_blended);
          worst_samples = fmax(worst_samples, apart);
          worst_blended = fmax(worst_blended, apart_blended);
          CHECK(apart <= 1e-5 * (double)s1.samples && apart_blended <= 1e-5 * (double)s1.samples &&
                    sp.rays_in_volume == s1.rays_in_volume && sp.rays_capped == s1.rays_capped,
                "%s, %s, shortcuts %d, packets of %d: %llu samples (%llu blended), %llu rays in the box; one ray per "
                "item: %llu (%llu), %llu",
                name, cases[c].what, shortcuts, widths[w], (unsigned long long)sp.samples,
                (unsigned long long)sp.samples_blended, (unsigned long long)sp.rays_in_volume,
                (unsigned long long)s1.samples, (unsigned long long)s1.samples_blended,
                (unsigned long long)s1.rays_in_volume);
          CHECK(d.de76_max <= 1.0, "%s, %s, shortcuts %d, packets of %d: max dE76 %.3f against one ray per item",
                name, cases[c].what, shortcuts, widths[w], d.de76_max);
        }
        lc_image_free(packed);
      }
      if (rc == LC_OK)
        printf("  %s %s, shortcuts %s: packets of 4, 8, 16 against one ray per item: max dE76 %.3f, samples %llu "
               "(at most %.0f apart), blended %llu (at most %.0f apart)\n", name, cases[c].what,
               shortcuts ? "on" : "off", worst, (unsigned long long)s1.samples, worst_samples,
               (unsigned long long)s1.samples_blended, worst_blended);
      lc_DiffStats d;
      if (rc == LC_OK && c == 0 && shortcuts) {
        l0 = one, one = NULL;
      } else if (rc == LC_OK && c == nb_l0l2 && shortcuts && l0) {
        CHECK(lc_image_diff(one, l0, &d, NULL, &err) == LC_OK && d.de76_max > 1.0,
              "%s: L0/L2 against L0 max dE76 %.3f: the bound must reject a wrong level", name, d.de76_max);
        nb_board2 = one, one = NULL;
      } else if (rc == LC_OK && c == ii_l0l2 && shortcuts && nb_board2) {
        CHECK(lc_image_diff(one, nb_board2, &d, NULL, &err) == LC_OK && d.de76_max > 1.0,
              "%s: ii L0/L2 against nb L0/L2 max dE76 %.3f: the bound must reject nb in an ii frame", name,
              d.de76_max);
      }
      lc_image_free(one);
    }
  lc_renderer_set_shortcuts(renderer, 1);
  lc_image_free(l0);
  lc_image_free(nb_board2);
  free(board2);
  free(board4);
  lc_selection_free(&mixed);
}

/* Empty-space skipping by cells, in 32^3 volumes of zeros (blocks of 16) with
   one small cube of 200: the image is the general path's, and it takes fewer
   than 1/ratio of its samples. */
static uint8_t corner_cube(int x, int y, int z) { return x < 4 && y < 4 && z < 4 ? 200 : 0; }
static uint8_t inner_cube(int x, int y, int z) { return x >= 6 && x <= 9 && y >= 6 && y <= 9 && z >= 6 && z <= 9 ? 200 : 0; }

static void check_cell_skipping(const char *name, uint8_t (*value)(int, int, int), unsigned ratio)
{
  lc_Brick *b = prep_made(name, 32, "1 1 1", value);
  if (!b) return;
  lc_TF tf;
  const double points[3][5] = {{0, 0, 0, 0, 0}, {0.3, 1, 0.5, 0.2, 0}, {1, 1, 0.9, 0.8, 0.6}};
  lc_Err err = {0};
  lc_tf_init(&tf, points, 3, 0, &err);
  const double dir3[3] = {0.6, -0.64, 0.48};
  for (int sampling = LC_NB; sampling <= LC_II; sampling++) {
    lc_RenderOptions opt = options_for(b, &tf, dir3, 4.0, 96);
    opt.sampling = (lc_Sampling)sampling;
    lc_Image *fast = NULL, *general = NULL;
    lc_RenderStats sf, sg;
    lc_DiffStats d;
    int rc = render_fast_and_general(b, &opt, &fast, &general, &sf, &sg, &d, &err);
    CHECK(rc == LC_OK, "%s: %s", name, err.msg);
    const char *how = sampling == LC_II ? "II" : "NB";
    if (rc == LC_OK) {
      printf("  %s, %s: %llu samples skipping cells, %llu without; max dE76 %.3f, mean %.3f\n", name, how,
             (unsigned long long)sf.samples, (unsigned long long)sg.samples, d.de76_max, d.de76_mean);
      int lit = 0;
      for (size_t px = 0; px < (size_t)opt.width * opt.height; px++) lit += fast->rgba[4 * px] > 20;
      printf("  %s, %s: %d pixels show the cube\n", name, how, lit);
      CHECK(lit >= 20 && d.de76_max <= 0.5, "%s: %d pixels lit; skipping moves a pixel by %.3f", name, lit, d.de76_max);
      CHECK(sf.samples > 0 && sf.samples * ratio < sg.samples, "%s, %s: %llu samples of %llu", name, how,
            (unsigned long long)sf.samples, (unsigned long long)sg.samples);
    }
    lc_image_free(fast);
    lc_image_free(general);
  }
  lc_brick_close(b);
}

/* In the corner cube's volume every block neighbours the cube's, so skipping
   whole blocks would skip nothing. The inner cube (voxels 6-9) lies across the
   middle of its block, where it reaches all 8 halves of the block but only 8
   of its 64 quarter cells (lc_shared.h), the rest of the volume skipped:
   about 1/64 of the samples, where halves would take 1/8. */
static void test_cell_skipping(void)
{
  check_cell_skipping("corner cube", corner_cube, 10);
  check_cell_skipping("inner cube", inner_cube, 20);
}

/* The skip masks a frame reuses from the one before (same TF tables, same
   resident blocks) must not outlive either: the corner cube under a TF that
   hides everything, then under one that shows it, then at L1, each the image
   of a renderer that reuses nothing. */
static void test_skip_reuse(void)
{
  lc_Brick *b = prep_made("corner cube", 32, "1 1 1", corner_cube);
  if (!b) return;
  lc_TF hidden, shown;
  const double none[2][5] = {{0, 1, 1, 1, 0}, {1, 1, 1, 1, 0}};
  const double cube[3][5] = {{0, 0, 0, 0, 0}, {0.3, 1, 0.5, 0.2, 0}, {1, 1, 0.9, 0.8, 0.6}};
  lc_Err err = {0};
  lc_tf_init(&hidden, none, 2, 0, &err);
  lc_tf_init(&shown, cube, 3, 0, &err);
  const double dir3[3] = {0.6, -0.64, 0.48};
  const lc_TF *tfs[3] = {&hidden, &shown, &shown};
  const int level[3] = {0, 0, 1};
  lc_Image *reused[3] = {NULL, NULL, NULL};
  int rc = LC_OK;
  for (int f = 0; f < 3 && rc == LC_OK; f++) { /* one after the other, each reusing what it can */
    lc_RenderOptions opt = options_for(b, tfs[f], dir3, 4.0, 96);
    opt.level = level[f];
    rc = lc_render(renderer, b, &opt, &reused[f], NULL, &err);
  }
  lc_renderer_set_caching(renderer, 0);
  for (int f = 0; f < 3 && rc == LC_OK; f++) {
    lc_RenderOptions opt = options_for(b, tfs[f], dir3, 4.0, 96);
    opt.level = level[f];
    lc_Image *fresh = NULL;
    lc_DiffStats d;
    rc = lc_render(renderer, b, &opt, &fresh, NULL, &err);
    if (rc == LC_OK) rc = lc_image_diff(reused[f], fresh, &d, NULL, &err);
    if (rc == LC_OK) {
      printf("  skip masks reused, frame %d: max dE76 %.3f against nothing reused\n", f, d.de76_max);
      CHECK(d.de76_max <= 0.5, "skip reuse, frame %d: a pixel moves by %.3f", f, d.de76_max);
    }
    lc_image_free(fresh);
  }
  lc_renderer_set_caching(renderer, 1);
  CHECK(rc == LC_OK, "skip reuse: %s", err.msg);
  for (int f = 0; f < 3; f++) lc_image_free(reused[f]);
  lc_brick_close(b);
}

/* Adaptive sampling: at L0 it is fixed sampling bit for bit; at a uniform L1
   it takes about half the samples and stays within a stated Delta E of fixed
   sampling at L1 (make figure-sampling compares mixed levels with the
   reference). */
static void test_adaptive(lc_Brick *b, const char *name, const lc_TF *tf, const double dir[3], double dist)
{
  lc_Err err = {0};
  lc_RenderOptions opt = options_for(b, tf, dir, dist, 128);
  lc_Image *fixed = NULL, *adaptive = NULL;
  lc_RenderStats sf, sa;
  lc_DiffStats d[2];
  for (int level = 0; level < 2; level++) {
    opt.level = level;
    opt.adaptive = 0;
    int rc = lc_render(renderer, b, &opt, &fixed, &sf, &err);
    opt.adaptive = 1;
    if (rc == LC_OK) rc = lc_render(renderer, b, &opt, &adaptive, &sa, &err);
    if (rc == LC_OK) rc = lc_image_diff(fixed, adaptive, &d[level], NULL, &err);
    CHECK(rc == LC_OK, "%s adaptive at L%d: %s", name, level, err.msg);
    if (rc == LC_OK && level == 0)
      CHECK(memcmp(fixed->rgba, adaptive->rgba, (size_t)opt.width * opt.height * 4) == 0 && sa.samples == sf.samples,
            "%s: adaptive sampling at L0 is fixed sampling (%llu vs %llu samples)", name,
            (unsigned long long)sa.samples, (unsigned long long)sf.samples);
    if (rc == LC_OK && level == 1) {
      const double share = (double)sa.samples / (double)sf.samples;
      printf("  %s uniform L1: adaptive takes %.3f of fixed's %llu samples, dE76 mean %.3f p99 %.3f max %.3f\n", name,
             share, (unsigned long long)sf.samples, d[1].de76_mean, d[1].de76_p99, d[1].de76_max);
      CHECK(share > 0.45 && share < 0.6, "%s: adaptive at L1 takes %.3f of the samples", name, share);
      CHECK(d[1].de76_mean < 1.0 && d[1].de76_p99 < 5.0, "%s: adaptive at L1 against fixed: mean dE76 %.3f p99 %.3f",
            name, d[1].de76_mean, d[1].de76_p99);
    }
    lc_image_free(fixed);
    lc_image_free(adaptive);
    fixed = adaptive = NULL;
  }
}

/* ---- sample values: an orthographic camera inside the volume with a fully
   opaque grey-ramp TF shows, per pixel, the reconstructed value at the ray's
   first sample, which an independent CPU implementation of NB and II
   (DESIGN.md's formulas) predicts. ---- */

typedef struct Decoded {
  const lc_BrickHeader *h;
  uint8_t *levels;  /* per block its level in the atlas (culled blocks: the coarsest) */
  const uint8_t *selection; /* what was asked for, culled marks included */
  double **data;    /* per row-major block: that level as doubles */
} Decoded;

/* Culled blocks (LC_LEVEL_CULLED in levels) stand in with their coarsest level. */
static Decoded decode_selection(lc_Brick *b, const uint8_t *levels)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  Decoded d = {.h = h, .levels = malloc(h->nblocks), .selection = levels, .data = calloc(h->nblocks, sizeof(double *))};
  uint16_t *buf = malloc((size_t)lc_brick_level_bytes(lc_brick_header(b), 0));
  lc_Err err;
  for (uint32_t i = 0; i < lc_brick_header(b)->nblocks; i++) {
    int k = levels[i] == LC_LEVEL_CULLED ? (int)h->levels - 1 : levels[i];
    d.levels[i] = (uint8_t)k;
    size_t n = lc_level_cells(lc_brick_header(b)->block, k);
    d.data[i] = malloc(n * sizeof(double));
    lc_brick_read_level(b, NULL, lc_brick_entry_of(b, i), k, buf, &err);
    for (size_t v = 0; v < n; v++)
      d.data[i][v] = lc_brick_header(b)->stored_type == LC_U8 ? ((uint8_t *)buf)[v] : buf[v];
  }
  free(buf);
  return d;
}

static void free_decoded(Decoded *d)
{
  for (uint32_t i = 0; i < d->h->nblocks; i++) free(d->data[i]);
  free(d->data);
  free(d->levels);
}

static int clampi(int v, int lo, int hi) { return v < lo ? lo : (v > hi ? hi : v); }

/* NB (eq. 3.9-3.10): trilinear inside block g, position clamped to its samples. */
static double cpu_nb(const Decoded *d, const int g[3], const double p[3])
{
  uint32_t i = (uint32_t)g[0] + d->h->grid[0] * ((uint32_t)g[1] + d->h->grid[1] * (uint32_t)g[2]);
  int k = d->levels[i], n = (int)(d->h->block >> k);
  int i0[3];
  double t[3];
  for (int a = 0; a < 3; a++) {
    double u = (p[a] - g[a] * (double)d->h->block) / (double)(1 << k);
    u = fmin(fmax(u, 0.5), n - 0.5) - 0.5;
    i0[a] = n > 1 ? clampi((int)floor(u), 0, n - 2) : 0;
    t[a] = n > 1 ? u - i0[a] : 0;
  }
  double v = 0;
  for (int c = 0; c < 8; c++) {
    int x = i0[0] + (n > 1 && (c & 1)), y = i0[1] + (n > 1 && (c & 2)), z = i0[2] + (n > 1 && (c & 4));
    double w = (c & 1 ? t[0] : 1 - t[0]) * (c & 2 ? t[1] : 1 - t[1]) * (c & 4 ? t[2] : 1 - t[2]);
    v += w * d->data[i][((size_t)z * n + y) * n + x];
  }
  return v;
}

static double edge(double rho, double di, double dj) { return fmin(fmax((rho + di) / (di + dj), 0), 1); }

/* II, Maximum Distance (eq. 3.11-3.25), always the full 8-block formula; a
   culled block's stand-in weighs as a block at L0. */
static double cpu_ii(const Decoded *d, const double p[3])
{
  const double B = d->h->block;
  int corner[3];
  double rho[3], psi[8], delta[8];
  for (int a = 0; a < 3; a++) {
    corner[a] = (int)floor(p[a] / B + 0.5);
    rho[a] = (p[a] - corner[a] * B) / B;
  }
  for (int m = 0; m < 8; m++) {
    int g[3];
    for (int a = 0; a < 3; a++) g[a] = clampi(corner[a] - 1 + ((m >> a) & 1), 0, (int)d->h->grid[a] - 1);
    uint32_t i = (uint32_t)g[0] + d->h->grid[0] * ((uint32_t)g[1] + d->h->grid[1] * (uint32_t)g[2]);
    delta[m] = 0.5 / (double)(d->h->block >> (d->selection[i] == LC_LEVEL_CULLED ? 0 : d->levels[i]));
    psi[m] = cpu_nb(d, g, p);
  }
  /* thesis numbering: block m+1 here is index m */
  double e12 = edge(rho[0], delta[0], delta[1]), e34 = edge(rho[0], delta[2], delta[3]);
  double e56 = edge(rho[0], delta[4], delta[5]), e78 = edge(rho[0], delta[6], delta[7]);
  double e13 = edge(rho[1], delta[0], delta[2]), e24 = edge(rho[1], delta[1], delta[3]);
  double e57 = edge(rho[1], delta[4], delta[6]), e68 = edge(rho[1], delta[5], delta[7]);
  double e15 = edge(rho[2], delta[0], delta[4]), e26 = edge(rho[2], delta[1], delta[5]);
  double e37 = edge(rho[2], delta[2], delta[6]), e48 = edge(rho[2], delta[3], delta[7]);
  double w[8] = {(1 - e12) * (1 - e13) * (1 - e15), e12 * (1 - e24) * (1 - e26), (1 - e34) * e13 * (1 - e37),
                 e34 * e24 * (1 - e48), (1 - e56) * (1 - e57) * e15, e56 * (1 - e68) * e26,
                 (1 - e78) * e57 * e37, e78 * e68 * e48};
  double sum = 0, wsum = 0;
  for (int m = 0; m < 8; m++) sum += w[m] * psi[m], wsum += w[m];
  return sum / wsum;
}

/* Trilinear on one uniform level of the whole volume (cell centres, clamp to edge). */
static double cpu_level_trilinear(const Decoded *d, int k, const double p[3])
{
  const lc_BrickHeader *h = d->h;
  double s = (double)(1 << k);
  int n[3], i0[3];
  double t[3];
  for (int a = 0; a < 3; a++) {
    n[a] = (int)((h->dims[a] + (1u << k) - 1) >> k);
    double u = fmin(fmax(p[a] / s - 0.5, 0), n[a] - 1);
    i0[a] = n[a] > 1 ? clampi((int)floor(u), 0, n[a] - 2) : 0;
    t[a] = n[a] > 1 ? u - i0[a] : 0;
  }
  double v = 0;
  uint32_t bn = h->block >> k;
  for (int c = 0; c < 8; c++) {
    int q[3] = {i0[0] + (n[0] > 1 && (c & 1)), i0[1] + (n[1] > 1 && (c & 2)), i0[2] + (n[2] > 1 && (c & 4))};
    uint32_t g[3], l[3];
    for (int a = 0; a < 3; a++) g[a] = (uint32_t)q[a] / bn, l[a] = (uint32_t)q[a] % bn;
    uint32_t i = g[0] + h->grid[0] * (g[1] + h->grid[1] * g[2]);
    double w = (c & 1 ? t[0] : 1 - t[0]) * (c & 2 ? t[1] : 1 - t[1]) * (c & 4 ? t[2] : 1 - t[2]);
    v += w * d->data[i][((size_t)l[2] * bn + l[1]) * bn + l[0]];
  }
  return v;
}

typedef enum Predict { PREDICT_NB, PREDICT_II, PREDICT_TRILINEAR_L1 } Predict;

/* Renders the slice view and counts pixels further than 1/255 from the prediction. */
static void check_slice_values(lc_Brick *b, const uint8_t *levels, lc_Sampling sampling, Predict predict,
                               const char *what)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  lc_TF grey;
  const double ramp[2][5] = {{0, 0, 0, 0, 1}, {1, 1, 1, 1, 1}};
  lc_Err err = {0};
  lc_tf_init(&grey, ramp, 2, 0, &err);
  const double dir[3] = {0.6, -0.64, 0.48};
  lc_RenderOptions opt = lc_render_defaults();
  opt.width = opt.height = 150;
  opt.tf = &grey;
  opt.sampling = sampling;
  opt.levels = levels;
  opt.camera = view(h, dir, 0.0001, 1); /* the view plane through the centre */
  opt.camera.ortho_height = 0.9 * h->dims[2] * h->spacing[2];
  lc_Image *img = NULL;
  if (lc_render(renderer, b, &opt, &img, NULL, &err) != LC_OK) {
    CHECK(0, "%s: render: %s", what, err.msg);
    return;
  }
  Decoded d = decode_selection(b, levels);
  lc_CameraBasis cam;
  lc_camera_basis(&opt.camera, &cam, &err);
  double step_world = lc_render_step_world(&opt, h), range = (double)h->stored_max - h->stored_min;
  lc_Space space;
  lc_space_from_header(h, &space);
  int checked = 0, wrong = 0, worst = 0;
  for (uint32_t y = 0; y < opt.height; y++)
    for (uint32_t x = 0; x < opt.width; x++) {
      double o[3], dr[3], p[3], first[3], cell_o[3];
      lc_camera_ray(&cam, opt.width, opt.height, x, y, o, dr);
      int inside = 1;
      for (int a = 0; a < 3; a++) first[a] = o[a] + 0.5 * step_world * dr[a];
      lc_space_to_cell(&space, first, p);
      lc_space_to_cell(&space, o, cell_o);
      for (int a = 0; a < 3; a++) inside &= cell_o[a] > 0.5 && cell_o[a] < h->dims[a] - 0.5;
      if (!inside) continue;
      int g[3];
      for (int a = 0; a < 3; a++) g[a] = clampi((int)floor(p[a] / h->block), 0, (int)h->grid[a] - 1);
      if (levels[(uint32_t)g[0] + h->grid[0] * ((uint32_t)g[1] + h->grid[1] * (uint32_t)g[2])] == LC_LEVEL_CULLED)
        continue; /* the ray skips culled blocks */
      double v = predict == PREDICT_NB ? cpu_nb(&d, g, p)
                 : predict == PREDICT_II ? cpu_ii(&d, p) : cpu_level_trilinear(&d, 1, p);
      int expect = (int)lround(255.0 * (v - h->stored_min) / range);
      int got = img->rgba[4 * ((size_t)y * opt.width + x)];
      int off = abs(got - expect);
      checked++;
      wrong += off > 1;
      worst = off > worst ? off : worst;
    }
  CHECK(checked > 1000 && wrong == 0, "%s: %d of %d slice pixels differ by more than 1/255 (worst %d)", what,
        wrong, checked, worst);
  free_decoded(&d);
  lc_image_free(img);
}

static void test_sample_values(lc_Brick *b)
{
  const uint32_t n = lc_brick_header(b)->nblocks;
  uint8_t *mixed = malloc(n), *uniform = malloc(n), *culled = malloc(n);
  for (uint32_t z = 0, i = 0; z < lc_brick_header(b)->grid[2]; z++)
    for (uint32_t y = 0; y < lc_brick_header(b)->grid[1]; y++)
      for (uint32_t x = 0; x < lc_brick_header(b)->grid[0]; x++, i++) {
        mixed[i] = (uint8_t)((x * 7 + y * 3 + z * 5) % lc_brick_header(b)->levels); /* every mix of levels occurs */
        uniform[i] = 1;
        culled[i] = (x + 2 * y + z) % 4 == 0 ? LC_LEVEL_CULLED : mixed[i];
      }
  check_slice_values(b, mixed, LC_NB, PREDICT_NB, "NB, mixed levels");
  check_slice_values(b, mixed, LC_II, PREDICT_II, "II, mixed levels");
  check_slice_values(b, culled, LC_II, PREDICT_II, "II, mixed levels beside culled blocks");
  check_slice_values(b, uniform, LC_II, PREDICT_TRILINEAR_L1, "II at uniform L1 = trilinear on L1");
  free(mixed);
  free(uniform);
  free(culled);
}

static void test_determinism(lc_Brick *b, const lc_TF *tf)
{
  const double dir[3] = {0.3, -0.9, 0.3};
  lc_RenderOptions opt = options_for(b, tf, dir, 2.0, 96);
  uint8_t *levels = checkerboard(lc_brick_header(b), 1);
  opt.levels = levels;
  lc_Err err = {0};
  lc_Image *a = NULL, *c = NULL;
  lc_RenderStats s1, s2;
  int rc = lc_render(renderer, b, &opt, &a, &s1, &err);
  if (rc == LC_OK) rc = lc_render(renderer, b, &opt, &c, &s2, &err);
  CHECK(rc == LC_OK, "render: %s", err.msg);
  if (rc == LC_OK) {
    CHECK(memcmp(a->rgba, c->rgba, (size_t)96 * 96 * 4) == 0, "two renders of one frame are bit-identical");
    CHECK(!s1.atlas_reused && s2.atlas_reused, "the second frame reuses the atlas");
    uint32_t sum = 0;
    for (int k = 0; k < LC_MAX_LEVELS; k++) sum += s1.blocks_per_level[k];
    CHECK(sum == lc_brick_header(b)->nblocks && s1.blocks_per_level[1] > 0, "blocks per level add up");
  }
  lc_image_free(a);
  lc_image_free(c);
  free(levels);
}

/* Renders opt with a renderer of its own, so its atlas is built from scratch. */
static lc_Image *render_fresh(lc_Brick *b, const lc_RenderOptions *opt)
{
  lc_Err err = {0};
  lc_Renderer *fresh = new_renderer(0, &err);
  lc_Image *img = NULL;
  if (fresh) lc_render(fresh, b, opt, &img, NULL, &err);
  CHECK(img != NULL, "fresh render: %s", err.msg);
  lc_renderer_free(fresh);
  return img;
}

/* Renders `levels` on r (whose atlas holds the previous selection) and checks
   the image against a fresh render of the same selection. */
static void check_update(lc_Renderer *r, lc_Brick *b, lc_RenderOptions *opt, const uint8_t *levels,
                         lc_RenderStats *st, const char *what)
{
  lc_Err err = {0};
  lc_Image *updated = NULL, *fresh = NULL;
  opt->levels = levels;
  CHECK(lc_render(r, b, opt, &updated, st, &err) == LC_OK, "%s: %s", what, err.msg);
  if (updated && (fresh = render_fresh(b, opt)))
    CHECK(memcmp(updated->rgba, fresh->rgba, (size_t)opt->width * opt->height * 4) == 0,
          "%s: the updated atlas renders bit for bit what a fresh one does", what);
  lc_image_free(updated);
  lc_image_free(fresh);
}

/* Incremental residency: a changed level moves one brick, a change with no room
   left rebuilds, and either way the image is a fresh render's. */
static void test_incremental_atlas(lc_Brick *b, const lc_TF *tf)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  const double dir[3] = {0.3, -0.9, 0.3};
  lc_RenderOptions opt = options_for(b, tf, dir, 2.0, 96);
  uint8_t *levels = checkerboard(h, 1);
  lc_RenderStats st;
  check_update(renderer, b, &opt, levels, &st, "checkerboard L0/L1");
  /* A block in the middle, at L0: coarsening it fits in the slot it frees. */
  uint32_t mid = h->grid[0] / 2 + h->grid[0] * (h->grid[1] / 2 + h->grid[1] * (h->grid[2] / 2));
  mid -= levels[mid] != 0;
  levels[mid] = 2;
  check_update(renderer, b, &opt, levels, &st, "one block L0 -> L2");
  const uint64_t frame = lc_brick_block(b, lc_brick_entry_of(b, mid))->csize[2];
  CHECK(st.stream.blocks_uploaded == 1 && st.stream.bytes_read == frame && !st.atlas_rebuilt,
        "one block changed: %u bricks uploaded (one range each), %llu bytes read (its frame: %llu), rebuilt %d",
        st.stream.blocks_uploaded, (unsigned long long)st.stream.bytes_read, (unsigned long long)frame,
        st.atlas_rebuilt);
  CHECK(st.stream.table_writes >= 1 && st.stream.table_writes <= 27,
        "only the block and its neighbours' table entries: %u", st.stream.table_writes);
  /* The atlas has a quarter more room than the selection: one block refined
     to L0 fits, every L1 block refined does not. */
  uint32_t coarse = mid + 1;
  levels[coarse] = 0;
  check_update(renderer, b, &opt, levels, &st, "one block L1 -> L0");
  CHECK(!st.atlas_rebuilt && st.stream.blocks_uploaded == 1, "one refinement fits: rebuilt %d, %u bricks uploaded",
        st.atlas_rebuilt, st.stream.blocks_uploaded);
  for (uint32_t i = 0; i < h->nblocks; i++) levels[i] = 0;
  levels[mid] = 2;
  check_update(renderer, b, &opt, levels, &st, "every L1 block -> L0 in a full atlas");
  CHECK(st.atlas_rebuilt && st.stream.blocks_uploaded == h->nblocks,
        "a full atlas rebuilds: rebuilt %d, %u bricks uploaded", st.atlas_rebuilt, st.stream.blocks_uploaded);
  /* Many blocks at once, coarser and finer. */
  for (uint32_t i = 0; i < h->nblocks; i += 5) levels[i] = (uint8_t)((levels[i] + 1 + i % 3) % h->levels);
  check_update(renderer, b, &opt, levels, &st, "every fifth block changed");
  free(levels);
}

/* What a renderer keeps from frame to frame besides the atlas (the baked TF,
   the blocks' priorities): an unchanged frame reuses it and draws the same
   pixels; a change of any input it was made from makes it anew, and the image
   is a fresh renderer's, which differs from the unchanged frame's. */
static void test_frame_reuse(lc_Brick *b, const lc_TF *tf)
{
  const double dir[3] = {0.3, -0.9, 0.3};
  lc_RenderOptions base = options_for(b, tf, dir, 2.0, 64);
  uint8_t *levels = checkerboard(lc_brick_header(b), 1);
  base.levels = levels;
  base.adaptive = 1; /* a table per level */
  lc_Err err = {0};
  lc_Renderer *r = new_renderer(0, &err);
  CHECK(r != NULL, "renderer: %s", err.msg);
  lc_Image *first = NULL, *again = NULL;
  lc_RenderStats s1, s2;
  if (r && lc_render(r, b, &base, &first, &s1, &err) == LC_OK) lc_render(r, b, &base, &again, &s2, &err);
  CHECK(first && again, "render: %s", err.msg);
  if (!first || !again) goto done;
  CHECK(!s1.tf_reused && s2.tf_reused, "the second frame reuses the TF tables (%d, %d)", s1.tf_reused, s2.tf_reused);
  CHECK(memcmp(first->rgba, again->rgba, (size_t)64 * 64 * 4) == 0, "an unchanged frame draws the same pixels");

  lc_TF tf2 = *tf;
  tf2.rgba[tf2.npoints - 1][3] *= 0.5;
  lc_RenderOptions changed[5] = {base, base, base, base, base};
  const char *names[5] = {"a TF point", "the step", "the table size", "adaptive steps", "the camera"};
  changed[0].tf = &tf2;
  changed[1].step = 0.7;
  changed[2].tf_size = 64;
  changed[3].adaptive = 0;
  changed[4].camera.eye[0] += 30;
  for (int i = 0; i < 5; i++) {
    lc_Image *img = NULL, *fresh = NULL;
    lc_RenderStats st;
    CHECK(lc_render(r, b, &changed[i], &img, &st, &err) == LC_OK, "%s changed: %s", names[i], err.msg);
    if (img && (fresh = render_fresh(b, &changed[i]))) {
      CHECK(memcmp(img->rgba, fresh->rgba, (size_t)64 * 64 * 4) == 0, "%s changed: a fresh renderer's image", names[i]);
      CHECK(memcmp(img->rgba, first->rgba, (size_t)64 * 64 * 4) != 0, "%s changed: a new image", names[i]);
      CHECK(st.tf_reused == (i == 4), "%s changed: TF tables reused %d", names[i], st.tf_reused);
    }
    lc_image_free(img);
    lc_image_free(fresh);
    /* back to the base frame, which must not find the changed one's tables or priorities */
    CHECK(lc_render(r, b, &base, &img, &st, &err) == LC_OK, "back from %s: %s", names[i], err.msg);
    if (img) CHECK(memcmp(img->rgba, first->rgba, (size_t)64 * 64 * 4) == 0, "back from %s: the first image", names[i]);
    lc_image_free(img);
  }
  lc_renderer_set_caching(r, 0);
  lc_Image *uncached = NULL;
  CHECK(lc_render(r, b, &base, &uncached, &s2, &err) == LC_OK && !s2.tf_reused, "without caching: %s", err.msg);
  if (uncached) CHECK(memcmp(first->rgba, uncached->rgba, (size_t)64 * 64 * 4) == 0, "without caching: the same image");
  lc_image_free(uncached);
done:
  lc_image_free(first);
  lc_image_free(again);
  lc_renderer_free(r);
  free(levels);
}

/* An atlas whose free space is there but in pieces: every block at L1 fills
   it to 4/5, dropping every other block to L3 frees half of each slot but no
   slot, and raising 100 of those to L0 needs more whole slots than the
   headroom has. The bricks are slid down on the device instead of reading
   the atlas anew, and the image is a fresh render's. */
static void test_compaction(lc_Brick *b, const lc_TF *tf)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  const double dir[3] = {-0.4, -0.8, 0.45};
  lc_RenderOptions opt = options_for(b, tf, dir, 2.0, 96);
  lc_Err err = {0};
  lc_Renderer *r = new_renderer(0, &err);
  CHECK(r != NULL, "renderer: %s", err.msg);
  if (!r) return;
  uint8_t *levels = malloc(h->nblocks);
  memset(levels, 1, h->nblocks);
  lc_RenderStats st;
  check_update(r, b, &opt, levels, &st, "every block at L1");
  for (uint32_t i = 0; i < h->nblocks; i += 2) levels[i] = 3;
  check_update(r, b, &opt, levels, &st, "every other block L1 -> L3");
  CHECK(!st.atlas_rebuilt && !st.atlas_compacted && st.stream.atlas_fragmentation > 0.5,
        "coarsening fits in place and leaves the free space in pieces: rebuilt %d, compacted %d, fragmentation %.3f",
        st.atlas_rebuilt, st.atlas_compacted, st.stream.atlas_fragmentation);
  const uint64_t slot = lc_level_cells(h->block, 0) * lc_voxel_size(h->stored_type);
  const uint32_t free_slots = (uint32_t)((double)st.atlas_bytes * (1 - st.stream.atlas_fill) *
                                         (1 - st.stream.atlas_fragmentation) / (double)slot + 0.5);
  uint32_t raised = 0;
  for (uint32_t i = 0; i < h->nblocks && raised < 100; i += 2, raised++) levels[i] = 0;
  CHECK(raised > free_slots, "the raise needs %u slots, %u are free", raised, free_slots);
  check_update(r, b, &opt, levels, &st, "100 blocks L3 -> L0 in a fragmented atlas");
  CHECK(st.atlas_compacted && !st.atlas_rebuilt && st.stream.bricks_moved > 0 &&
            st.stream.blocks_uploaded == raised,
        "compacted, not rebuilt: compacted %d, rebuilt %d, %u bricks moved, %u uploaded", st.atlas_compacted,
        st.atlas_rebuilt, st.stream.bricks_moved, st.stream.blocks_uploaded);
  CHECK(st.stream.atlas_fragmentation < 0.1, "fragmentation after compacting: %.3f", st.stream.atlas_fragmentation);
  free(levels);
  lc_renderer_free(r);
}

/* Streaming: a 1 MiB cache (the chest decodes to about 10 MiB) evicts all the
   time yet gives the pixels of a cache that holds everything, and progressive
   frames, coarser while the workers catch up, converge to the complete image. */
static void test_streaming_modes(lc_Brick *b, const lc_TF *tf)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  const double dir[3] = {-0.5, -0.8, 0.3};
  lc_RenderOptions opt = options_for(b, tf, dir, 1.6, 96);
  uint8_t *levels = checkerboard(h, 1);
  opt.levels = levels;
  lc_Err err = {0};
  lc_Renderer *small = new_renderer(1, &err), *large = new_renderer(4096, &err), *prog = new_renderer(64, &err);
  lc_Image *a = NULL, *c = NULL, *p = NULL;
  lc_RenderStats st;
  CHECK(small && large && prog, "renderers: %s", err.msg);
  if (small && large && prog && lc_render(small, b, &opt, &a, &st, &err) == LC_OK &&
      lc_render(large, b, &opt, &c, NULL, &err) == LC_OK) {
    CHECK(memcmp(a->rgba, c->rgba, (size_t)96 * 96 * 4) == 0, "complete mode: a 1 MiB cache renders what a 4 GiB one does");
    CHECK(st.stream.cache_bytes <= (2u << 20), "the 1 MiB cache held %llu bytes after the frame",
          (unsigned long long)st.stream.cache_bytes);
    CHECK(st.stream.wanted_fraction == 1.0, "complete mode: every block at its level (%g)", st.stream.wanted_fraction);
    opt.mode = LC_PROGRESSIVE;
    /* Once with room for everything, once with the 1 MiB cache evicting what
       the frames chose to show before they upload it, were it not held (on a
       new selection, every block at L0, whose complete image `large` makes). */
    lc_Renderer *const progressive[2] = {prog, small};
    for (int run = 0; run < 2; run++) {
      if (run) {
        memset(levels, 0, h->nblocks);
        opt.mode = LC_COMPLETE;
        lc_image_free(c);
        c = NULL;
        if (lc_render(large, b, &opt, &c, NULL, &err) != LC_OK) break;
        opt.mode = LC_PROGRESSIVE;
      }
      int frames = 0;
      double first = -1, waited = 0;
      for (; frames < 400; frames++) {
        lc_image_free(p);
        p = NULL;
        if (lc_render(progressive[run], b, &opt, &p, &st, &err) != LC_OK) break;
        if (first < 0) first = st.stream.wanted_fraction;
        waited += st.stream.ms_wait_io;
        if (st.stream.wanted_fraction == 1.0) break;
        usleep(5000);
      }
      printf("  progressive, cache %s: wanted fraction %.3f on the first frame, 1 after %d frames\n",
             run ? "1 MiB" : "64 MiB", first, frames + 1);
      CHECK(first < 1.0, "the first progressive frame does not wait: wanted fraction %g", first);
      CHECK(waited == 0, "progressive frames never wait for the workers (%g ms)", waited);
      CHECK(p && st.stream.wanted_fraction == 1.0, "progressive frames converge (after %d frames: %g)", frames + 1,
            st.stream.wanted_fraction);
      CHECK(p && memcmp(p->rgba, c->rgba, (size_t)96 * 96 * 4) == 0,
            "the converged progressive frame is the complete one");
    }
  }
  CHECK(err.code == 0, "streaming renders: %s", err.msg);
  lc_image_free(a);
  lc_image_free(c);
  lc_image_free(p);
  lc_renderer_free(small);
  lc_renderer_free(large);
  lc_renderer_free(prog);
  free(levels);
}

/* A file cut short while a renderer streams from it: the frame that needs the
   lost bricks fails with a message naming the file and a block, nothing hangs,
   and the renderer goes on rendering what it still has (the pinned levels). */
static void test_truncated_while_streaming(const lc_TF *tf)
{
  char input[1200], path[1200];
  snprintf(input, sizeof input, "%s/ct-head-64x64x93-i16/quarter.nhdr", check_data_dir());
  lc_Brick *b = prep_file(input, "cut", 16);
  if (!b) return;
  const lc_BrickHeader *h = lc_brick_header(b);
  snprintf(path, sizeof path, "%s/cut.lcv", tmpdir);
  const double dir[3] = {0, -1, 0.2};
  lc_RenderOptions opt = options_for(b, tf, dir, 2.0, 48);
  opt.level = (int)h->levels - 1;
  lc_Err err = {0};
  lc_Renderer *r = new_renderer(64, &err);
  lc_Image *img = NULL;
  CHECK(r && lc_render(r, b, &opt, &img, NULL, &err) == LC_OK, "coarsest level before the cut: %s", err.msg);
  lc_image_free(img);
  img = NULL;
  CHECK(truncate(path, (off_t)(h->data_offset + h->data_bytes / 2)) == 0, "truncate %s", path);
  opt.level = 0;
  int rc = r ? lc_render(r, b, &opt, &img, NULL, &err) : LC_E_IO;
  CHECK(rc != LC_OK && !img && strstr(err.msg, path) && strstr(err.msg, "block"),
        "L0 after the cut fails naming the file and a block: %s", err.msg);
  opt.level = (int)h->levels - 1;
  CHECK(r && lc_render(r, b, &opt, &img, NULL, &err) == LC_OK, "the pinned level still renders: %s", err.msg);
  lc_image_free(img);
  lc_renderer_free(r);
  lc_brick_close(b);
}

static void test_bad_options(lc_Brick *b, const lc_TF *tf)
{
  lc_RenderOptions opt = lc_render_defaults();
  opt.tf = tf;
  const double dir[3] = {0, -1, 0};
  opt.camera = view(lc_brick_header(b), dir, 2, 0);
  lc_Err err = {0};
  lc_Image *img = NULL;
  opt.level = 9;
  CHECK(lc_render(renderer, b, &opt, &img, NULL, &err) == LC_E_RANGE && !img && strstr(err.msg, "level 9"),
        "level out of range: %s", err.msg);
  opt.level = 0;
  opt.width = 9000;
  CHECK(lc_render(renderer, b, &opt, &img, NULL, &err) == LC_E_USAGE && strstr(err.msg, "9000"), "size: %s", err.msg);
  opt.width = 64;
  opt.camera.target[0] = opt.camera.eye[0], opt.camera.target[1] = opt.camera.eye[1], opt.camera.target[2] = opt.camera.eye[2];
  CHECK(lc_render(renderer, b, &opt, &img, NULL, &err) == LC_E_USAGE && strstr(err.msg, "coincide"), "camera: %s", err.msg);
}

/* A LOD budget bounds the device atlas to the byte, whatever its size: budgets
   that are not a multiple of the slot, one renderer going through them (and
   moving the camera under one budget, so a full atlas changes in place, is
   compacted or made anew), each frame the image of a fresh renderer. */
static void test_budget_bounds_atlas(lc_Brick *b, const lc_TF *tf)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  const double dir[3] = {0.3, -0.9, 0.3};
  const double budgets_mb[] = {1.0, 1.3, 0.77, 2.7, 1.0 + 4095.0 / 1048576, 1.3, 0.5 + 1.0 / 1048576};
  const uint64_t slot = lc_level_cells(h->block, 0) * lc_voxel_size(h->stored_type);
  lc_Err err = {0};
  lc_Renderer *r = new_renderer(0, &err);
  CHECK(r != NULL, "renderer: %s", err.msg);
  if (!r) return;
  int changed_full = 0;
  for (size_t k = 0; k < sizeof budgets_mb / sizeof budgets_mb[0] * 2; k++) {
    const double mb = budgets_mb[k / 2];
    lc_RenderOptions opt = options_for(b, tf, dir, k % 2 ? 1.7 : 2.0, 64);
    const lc_LodOptions lo = {.policy = LC_LOD_HYBRID, .threshold = 1e-3, .tf = tf, .camera = opt.camera,
                              .width = opt.width, .height = opt.height, .budget_mb = mb};
    lc_Selection sel = {0};
    CHECK(lc_lod_select(b, &lo, &sel, &err) == LC_OK, "budget %g MB: %s", mb, err.msg);
    if (!sel.levels) continue;
    opt.atlas_mb = mb;
    char what[96];
    snprintf(what, sizeof what, "budget %.7f MB, eye %s", mb, k % 2 ? "nearer" : "far");
    lc_RenderStats st = {0};
    check_update(r, b, &opt, sel.levels, &st, what);
    const uint64_t budget = (uint64_t)(mb * 1048576.0);
    CHECK(st.atlas_bytes > 0 && st.atlas_bytes <= budget && st.atlas_bytes % slot == 0,
          "%s: the atlas (%llu bytes) is within the budget (%llu bytes)", what, (unsigned long long)st.atlas_bytes,
          (unsigned long long)budget);
    CHECK(budget - st.atlas_bytes < budget / 4 + slot, "%s: the atlas (%llu bytes) takes the budget's slack (%llu bytes)",
          what, (unsigned long long)st.atlas_bytes, (unsigned long long)budget);
    changed_full += k % 2 && (st.atlas_compacted || st.atlas_rebuilt);
    lc_selection_free(&sel);
  }
  CHECK(changed_full > 0, "a camera move in a full atlas compacted or rebuilt it %d times", changed_full);
  lc_renderer_free(r);
}

int main(void)
{
  const char *base = getenv("LODCAST_TMP");
  snprintf(tmpdir, sizeof tmpdir, "%s/render-XXXXXX", base && *base ? base : "/tmp");
  if (!mkdtemp(tmpdir)) return 1;
  lc_Err err = {0};
  renderer = new_renderer(0, &err);
  CHECK(renderer != NULL, "OpenCL renderer: %s", err.msg);
  if (!renderer) return check_summary();
  lc_TF bone, skin_bone, vessels;
  lc_tf_preset(&bone, "ct-bone", &err);
  lc_tf_preset(&skin_bone, "ct-skin-bone", &err);
  const double vessel_points[3][5] = {{0.0, 0, 0, 0, 0}, {0.25, 1, 0.3, 0.2, 0}, {0.5, 1, 0.9, 0.8, 0.9}};
  lc_tf_init(&vessels, vessel_points, 3, 0, &err);

  lc_Brick *head = prep_data("ct-head-64x64x93-i16/quarter.nhdr", "head", 16);
  lc_Brick *chest = prep_data("ct-chest-256x256x133-u8/LIDC2.mha", "chest", 16);
  lc_Brick *aneurism = prep_data("aneurism-256-u8/aneurism.nhdr", "aneurism", 16);
  if (head) test_l0_against_reference(head, "CT head (u16)", &bone);
  if (chest) test_l0_against_reference(chest, "CT chest (u8)", &skin_bone);
  if (head) test_far_eye(head, "CT head (u16)", &bone);
  if (head) test_sharp_tf(head);
  const double oblique[3] = {0.6, -0.64, 0.48};
  if (aneurism) test_ii_beats_nb(aneurism, "aneurism", &vessels, oblique, 1.2);
  if (aneurism) test_shortcuts(aneurism, "aneurism", &vessels, oblique, 1.2);
  if (chest) test_shortcuts(chest, "chest", &skin_bone, oblique, 2.0);
  if (chest) test_volume_pixels(chest, "chest", &skin_bone);
  if (chest) test_packet_matches_one_ray(chest, "chest (u8)", &skin_bone, oblique, 2.0);
  if (head) test_packet_matches_one_ray(head, "CT head (u16)", &bone, oblique, 1.5);
  test_cell_skipping();
  test_skip_reuse();
  test_constant_volume();
  test_sample_cap();
  test_anisotropic_spacing(&vessels);
  if (chest) test_adaptive(chest, "chest", &skin_bone, oblique, 2.0);
  if (head) test_adaptive(head, "head", &bone, oblique, 2.0);
  if (head) test_sample_values(head);
  if (chest) test_sample_values(chest);
  if (chest) test_determinism(chest, &skin_bone);
  if (chest) test_incremental_atlas(chest, &skin_bone);
  if (chest) test_frame_reuse(chest, &skin_bone);
  if (chest) test_compaction(chest, &skin_bone);
  if (chest) test_streaming_modes(chest, &skin_bone);
  test_truncated_while_streaming(&bone);
  if (head) test_bad_options(head, &bone);
  if (chest) test_budget_bounds_atlas(chest, &skin_bone);
  lc_brick_close(head);
  lc_brick_close(chest);
  lc_brick_close(aneurism);
  lc_renderer_free(renderer);
  char cmd[1200];
  snprintf(cmd, sizeof cmd, "rm -rf '%s'", tmpdir);
  if (system(cmd) != 0) return 1;
  return check_summary();
}
