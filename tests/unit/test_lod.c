/* Level-of-detail selection on constructed volumes whose right answer is known:
   raw volumes with known structure are written to $LODCAST_TMP, prepped with
   lc_prep, and each policy (fixed, tf, view, hybrid, callback) and the budget
   fit are checked against what the structure implies. */
#include <stdint.h>
#include <string.h>
#include <unistd.h>

#include "brickfile.h"
#include "check.h"
#include "lod.h"
#include "lodcast.h"

static char tmpdir[1024];


/* Value of voxel (x, y, z) of a constructed volume. */
typedef uint32_t (*VoxelFn)(uint32_t x, uint32_t y, uint32_t z);

/* Writes the volume fn describes as raw u8 or u16, preps it (block B, `bins`
   bins) and opens the brick file; NULL (with a failed check) on any error. */
static lc_Brick *prep_volume(const char *name, const uint32_t d[3], lc_VoxelType type, uint32_t B,
                             uint32_t bins, VoxelFn fn)
{
  char raw_path[1100], out[1200];
  if (snprintf(raw_path, sizeof raw_path, "%s/%s.raw", tmpdir, name) >= (int)sizeof raw_path) abort();
  snprintf(out, sizeof out, "%s.lcv", raw_path);
  size_t n = (size_t)d[0] * d[1] * d[2], elem = type == LC_U8 ? 1 : 2;
  uint8_t *data = malloc(n * elem);
  if (!data) abort();
  for (uint32_t z = 0, i = 0; z < d[2]; z++)
    for (uint32_t y = 0; y < d[1]; y++)
      for (uint32_t x = 0; x < d[0]; x++, i++) {
        uint32_t v = fn(x, y, z);
        if (elem == 1) data[i] = (uint8_t)v;
        else memcpy(data + 2 * (size_t)i, &(uint16_t){(uint16_t)v}, 2);
      }
  FILE *f = fopen(raw_path, "wb");
  CHECK(f && fwrite(data, elem, n, f) == n, "write %s", raw_path);
  if (f) fclose(f);
  free(data);
  lc_RawOptions raw = {.has_dims = 1, .dims = {d[0], d[1], d[2]}, .type = type, .spacing = {1, 1, 1}};
  lc_Err err = {0};
  lc_Source *src = lc_source_open(raw_path, &raw, &err);
  CHECK(src != NULL, "open raw %s: %s", raw_path, err.msg);
  if (!src) return NULL;
  lc_PrepOptions opt = lc_prep_defaults();
  opt.block = B;
  opt.bins = bins;
  opt.threads = 2;
  opt.progress = 0;
  int rc = lc_prep(src, out, &opt, NULL, &err);
  lc_source_close(src);
  CHECK(rc == LC_OK, "prep %s: %s", name, err.msg);
  if (rc != LC_OK) return NULL;
  lc_Brick *b = lc_brick_open(out, &err);
  CHECK(b != NULL, "open %s: %s", out, err.msg);
  return b;
}

/* ---- transfer functions (normalised values) ---- */

/* Zero opacity on [0, 0.2], then a ramp to 1. */
static lc_TF tf_clear_below(void)
{
  static const double p[3][5] = {{0, 1, 1, 1, 0}, {0.2, 1, 1, 1, 0}, {1, 1, 1, 1, 1}};
  lc_TF tf;
  lc_Err err;
  if (lc_tf_init(&tf, p, 3, 0, &err) != LC_OK) abort();
  return tf;
}

/* Opaque everywhere: alpha = 0.1 + 0.9 v, white. */
static lc_TF tf_opaque_ramp(void)
{
  static const double p[2][5] = {{0, 1, 1, 1, 0.1}, {1, 1, 1, 1, 1}};
  lc_TF tf;
  lc_Err err;
  if (lc_tf_init(&tf, p, 2, 0, &err) != LC_OK) abort();
  return tf;
}

/* A ramp up to 0.5, constant RGBA above. */
static lc_TF tf_plateau(void)
{
  static const double p[3][5] = {{0, 1, 1, 1, 0.1}, {0.5, 1, 1, 1, 0.8}, {1, 1, 1, 1, 0.8}};
  lc_TF tf;
  lc_Err err;
  if (lc_tf_init(&tf, p, 3, 0, &err) != LC_OK) abort();
  return tf;
}

/* Zero opacity everywhere. */
static lc_TF tf_invisible(void)
{
  static const double p[2][5] = {{0, 1, 1, 1, 0}, {1, 1, 1, 1, 0}};
  lc_TF tf;
  lc_Err err;
  if (lc_tf_init(&tf, p, 2, 0, &err) != LC_OK) abort();
  return tf;
}

/* ---- options and helpers ---- */

static lc_Camera perspective(double ex, double ey, double ez, double tx, double ty, double tz, double fov)
{
  lc_Camera c = {.eye = {ex, ey, ez}, .target = {tx, ty, tz}, .up = {0, 0, 1}, .fov = fov};
  return c;
}

/* A camera far out on -y that sees the whole of a volume of dims d. */
static lc_Camera overview(const uint32_t d[3])
{
  return perspective(d[0] / 2.0, -8.0 * d[0] - 100, d[2] / 2.0, d[0] / 2.0, d[1] / 2.0, d[2] / 2.0, 30);
}

static lc_LodOptions options(lc_LodPolicy policy, double threshold, const lc_TF *tf, lc_Camera cam)
{
  lc_LodOptions o = {.policy = policy, .threshold = threshold, .tf = tf, .camera = cam, .width = 64, .height = 64};
  return o;
}

/* Runs a selection that must succeed; levels NULL on failure (checked). */
static lc_Selection run(const lc_Brick *b, const lc_LodOptions *o, const char *what)
{
  lc_Selection s;
  lc_Err err = {0};
  int rc = lc_lod_select(b, o, &s, &err);
  CHECK(rc == LC_OK && s.levels, "%s: %s", what, err.msg);
  return s;
}

static uint32_t grid_index(const lc_Brick *b, uint32_t gx, uint32_t gy, uint32_t gz)
{
  return gx + lc_brick_header(b)->grid[0] * (gy + lc_brick_header(b)->grid[1] * gz);
}

static uint64_t bytes_at(const lc_Brick *b, int level)
{
  uint64_t n = lc_brick_header(b)->block >> level;
  return n * n * n * lc_voxel_size(lc_brick_header(b)->stored_type);
}

/* Captures every block's metadata through a callback policy (that culls nothing). */
typedef struct Capture {
  lc_BlockInfo *infos;
  uint32_t hist[64][LC_MAX_BINS];
  int level;
} Capture;

static int capture_policy(void *ctx, const lc_BlockInfo *block, int *level, lc_Err *err)
{
  (void)err;
  Capture *c = ctx;
  c->infos[block->index] = *block;
  if (block->index < 64) memcpy(c->hist[block->index], block->hist, block->bins * sizeof *block->hist);
  *level = c->level;
  return LC_OK;
}

static lc_BlockInfo *capture(const lc_Brick *b, const lc_TF *tf, lc_Camera cam, uint32_t w, uint32_t h, Capture *c)
{
  c->infos = calloc(lc_brick_header(b)->nblocks, sizeof *c->infos);
  c->level = 0;
  lc_LodOptions o = options(LC_LOD_CALLBACK, 0, tf, cam);
  o.width = w;
  o.height = h;
  o.callback = capture_policy;
  o.callback_ctx = c;
  lc_Selection s = run(b, &o, "capture");
  lc_selection_free(&s);
  return c->infos;
}

/* ---- (a) transparent regions ---- */

/* x < 16: zeros; x >= 16: values in 400..999, one voxel at 1000. */
static uint32_t half_zero(uint32_t x, uint32_t y, uint32_t z)
{
  if (x == 31 && y == 15 && z == 15) return 1000;
  return x < 16 ? 0 : 400 + rng() % 600;
}

static void test_transparent_culled(void)
{
  const uint32_t d[3] = {32, 16, 16};
  lc_Brick *b = prep_volume("half_zero", d, LC_U16, 8, 32, half_zero);
  if (!b) return;
  CHECK(lc_brick_header(b)->nblocks == 16 && lc_brick_header(b)->stored_min == 0 && lc_brick_header(b)->stored_max == 1000, "16 blocks, range 0..1000");
  lc_TF tf = tf_clear_below();
  const lc_LodPolicy policies[4] = {LC_LOD_TF, LC_LOD_HYBRID, LC_LOD_VIEW, LC_LOD_FIXED};
  const char *names[4] = {"tf", "hybrid", "view", "fixed"};
  for (int p = 0; p < 4; p++) {
    lc_LodOptions o = options(policies[p], 0.001, &tf, overview(d));
    o.level = 1;
    lc_Selection s = run(b, &o, names[p]);
    if (!s.levels) continue;
    int culls_tf = p < 2, wrong = 0;
    for (uint32_t gz = 0; gz < 2; gz++)
      for (uint32_t gy = 0; gy < 2; gy++)
        for (uint32_t gx = 0; gx < 4; gx++) {
          int culled = s.levels[grid_index(b, gx, gy, gz)] == LC_LEVEL_CULLED;
          wrong += culled != (culls_tf && gx < 2);
        }
    CHECK(wrong == 0, "%s: %d blocks culled wrongly (zero blocks culled only by tf and hybrid)", names[p], wrong);
    CHECK(s.culled == (culls_tf ? 8u : 0u), "%s: culled %u", names[p], s.culled);
    lc_selection_free(&s);
  }
  /* The class the policies see: transparent for the zero blocks, varying for the rest. */
  Capture c;
  lc_BlockInfo *info = capture(b, &tf, overview(d), 64, 64, &c);
  int bad = 0;
  for (uint32_t i = 0; i < lc_brick_header(b)->nblocks; i++)
    bad += info[i].tf_class != (info[i].pos[0] < 2 ? LC_TF_TRANSPARENT : LC_TF_VARYING) ||
           (info[i].pos[0] < 2 && (info[i].zeta != 0 || info[i].max != 0)) ||
           (info[i].pos[0] >= 2 && !(info[i].zeta > 0));
  CHECK(bad == 0, "%d blocks with the wrong TF class or zeta", bad);
  free(info);
  lc_brick_close(b);
}

/* ---- (b) homogeneous regions ---- */

/* x < 16: constant 700; 16 <= x < 24: 600..1000; x >= 24: 0..1000. */
static uint32_t constant_left(uint32_t x, uint32_t y, uint32_t z)
{
  (void)y, (void)z;
  if (x < 16) return 700;
  if (x < 24) return 600 + rng() % 401;
  return rng() % 1001;
}

static void test_homogeneous_coarsest(void)
{
  const uint32_t d[3] = {32, 16, 16};
  lc_Brick *b = prep_volume("constant", d, LC_U16, 8, 32, constant_left);
  if (!b) return;
  const int coarsest = (int)lc_brick_header(b)->levels - 1;
  CHECK(coarsest == 3, "B = 8 has levels L0..L3, got %d", coarsest);
  lc_TF opaque = tf_opaque_ramp(), plateau = tf_plateau();
  /* threshold 0: anything the TF cannot prove homogeneous goes to L0 */
  for (int p = 0; p < 2; p++) {
    lc_LodPolicy policy = p == 0 ? LC_LOD_TF : LC_LOD_HYBRID;
    lc_LodOptions o = options(policy, 0, &opaque, overview(d));
    lc_Selection s = run(b, &o, "opaque");
    if (s.levels) {
      int wrong = 0;
      for (uint32_t i = 0; i < lc_brick_header(b)->nblocks; i++) {
        uint32_t gx = i % 4;
        wrong += s.levels[i] != (gx < 2 ? coarsest : 0);
      }
      CHECK(wrong == 0, "policy %d, opaque TF: constant blocks coarsest, varying ones L0 (%d wrong)", policy, wrong);
      CHECK(s.blocks_per_level[coarsest] == 8 && s.blocks_per_level[0] == 8 && s.culled == 0, "8 coarsest, 8 at L0");
    }
    lc_selection_free(&s);
    /* a TF constant over [0.5, 1]: the 600..1000 blocks are homogeneous too */
    o.tf = &plateau;
    s = run(b, &o, "plateau");
    if (s.levels) {
      int wrong = 0;
      for (uint32_t i = 0; i < lc_brick_header(b)->nblocks; i++) wrong += s.levels[i] != (i % 4 < 3 ? coarsest : 0);
      CHECK(wrong == 0, "policy %d, plateau TF: blocks under constant TF coarsest (%d wrong)", policy, wrong);
    }
    lc_selection_free(&s);
  }
  /* the view policy knows nothing of the TF: at a tiny threshold everything is L0 */
  lc_LodOptions o = options(LC_LOD_VIEW, 1e-6, &opaque, overview(d));
  lc_Selection s = run(b, &o, "view");
  if (s.levels) CHECK(s.blocks_per_level[0] == lc_brick_header(b)->nblocks, "view at 1e-6 px: all L0, got %u", s.blocks_per_level[0]);
  lc_selection_free(&s);
  Capture c;
  lc_BlockInfo *info = capture(b, &plateau, overview(d), 64, 64, &c);
  CHECK(info[0].tf_class == LC_TF_HOMOGENEOUS && info[0].zeta == 0 && fabs(info[0].min - 0.7) < 1e-12 &&
            info[0].min == info[0].max,
        "constant block: homogeneous, zeta 0, min = max = 0.7 (got class %d, %g..%g)", info[0].tf_class, info[0].min,
        info[0].max);
  CHECK(info[2].tf_class == LC_TF_HOMOGENEOUS && info[3].tf_class == LC_TF_VARYING, "plateau block homogeneous, others varying");
  free(info);
  lc_brick_close(b);
}

/* ---- (c) a sharp edge, and (h) zeta and RMS by hand ---- */

static uint32_t step_edge(uint32_t x, uint32_t y, uint32_t z)
{
  (void)y, (void)z;
  return x < 11 ? 0 : 1000;
}

static void test_edge_refined(void)
{
  const uint32_t d[3] = {32, 16, 16};
  lc_Brick *b = prep_volume("edge", d, LC_U16, 8, 32, step_edge);
  if (!b) return;
  const int coarsest = (int)lc_brick_header(b)->levels - 1;
  lc_TF tf = tf_opaque_ramp();
  Capture c;
  lc_BlockInfo *info = capture(b, &tf, overview(d), 64, 64, &c);
  /* Block (1,0,0) covers x = 8..15: three zeros, then five voxels of 1000 along x.
     L1 = 0, 500, 1000, 1000: two voxels off by 500 of eight -> 250.
     L2 = 250, 1000: three off by 250, one by 750 -> sqrt(750000 / 8).
     L3 = 625: three off by 625, five by 375 -> sqrt(1875000 / 8). */
  const lc_BlockInfo *e = &info[1];
  CHECK(e->tf_class == LC_TF_VARYING, "edge block varying");
  CHECK_NEAR(e->rms[0], 0, 1e-12, "edge rms L0");
  CHECK_NEAR(e->rms[1], 0.25, 1e-6, "edge rms L1");
  CHECK_NEAR(e->rms[2], sqrt(750000.0 / 8) / 1000, 1e-6, "edge rms L2");
  CHECK_NEAR(e->rms[3], sqrt(1875000.0 / 8) / 1000, 1e-6, "edge rms L3");
  CHECK_NEAR(e->mean, 0.625, 1e-6, "edge mean");
  /* Eq. 3.7 by hand: 32 bins of width 1001/32 stored units; 3/8 of the voxels in
     bin 0 (centre 15.140625 -> 0.015140625), 5/8 in bin 31 (centre 984.859375).
     a(v) = 0.1 + 0.9 v; a(mean) = a(0.625) = 0.6625. */
  double a0 = 0.1 + 0.9 * 0.015140625, a31 = 0.1 + 0.9 * 0.984859375, am = 0.6625;
  double zeta = sqrt(((a0 - am) * (a0 - am) * 0.375 + (a31 - am) * (a31 - am) * 0.625) / 32);
  CHECK_NEAR(zeta, 0.0746935449637784, 1e-12, "hand-computed zeta");
  CHECK_NEAR(e->zeta, zeta, 1e-9, "edge block zeta (eq. 3.7)");
  CHECK(c.hist[1][0] == 192 && c.hist[1][31] == 320, "edge histogram: 192 in bin 0, 320 in bin 31 (got %u, %u)",
        c.hist[1][0], c.hist[1][31]);
  CHECK(info[0].tf_class == LC_TF_HOMOGENEOUS && info[2].tf_class == LC_TF_HOMOGENEOUS, "flat blocks homogeneous");

  /* tf: refine while zeta * rms[k] > threshold */
  struct { double threshold; int level; } cases[] = {
    {1e-6, 0}, {zeta * 0.25 - 1e-6, 0}, {zeta * 0.25 + 1e-6, 1},
    {zeta * sqrt(750000.0 / 8) / 1000 + 1e-6, 2}, {zeta * sqrt(1875000.0 / 8) / 1000 + 1e-6, 3}, {10, 3}};
  for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
    lc_LodOptions o = options(LC_LOD_TF, cases[k].threshold, &tf, overview(d));
    lc_Selection s = run(b, &o, "tf edge");
    if (!s.levels) continue;
    int flat_wrong = 0;
    for (uint32_t i = 0; i < lc_brick_header(b)->nblocks; i++)
      if (i % 4 != 1) flat_wrong += s.levels[i] != coarsest;
    CHECK(s.levels[grid_index(b, 1, 1, 1)] == cases[k].level && s.levels[1] == cases[k].level,
          "tf threshold %g: edge block at L%d, want L%d", cases[k].threshold, s.levels[1], cases[k].level);
    CHECK(flat_wrong == 0, "tf threshold %g: %d flat blocks not coarsest", cases[k].threshold, flat_wrong);
    lc_selection_free(&s);
  }
  /* hybrid: small threshold refines the edge to L0, a large one leaves it coarsest,
     and the level never gets finer as the threshold grows */
  int last = -1, monotone = 1;
  const double hyb[] = {1e-9, 1e-4, 1e-3, 0.01, 0.03, 0.1, 0.3, 1, 1e6};
  for (size_t k = 0; k < sizeof hyb / sizeof hyb[0]; k++) {
    lc_LodOptions o = options(LC_LOD_HYBRID, hyb[k], &tf, overview(d));
    lc_Selection s = run(b, &o, "hybrid edge");
    if (!s.levels) continue;
    int l = s.levels[1];
    if (k == 0) CHECK(l == 0, "hybrid 1e-9: edge at L0, got L%d", l);
    if (k == sizeof hyb / sizeof hyb[0] - 1) CHECK(l == coarsest, "hybrid 1e6: edge coarsest, got L%d", l);
    monotone &= l >= last;
    last = l;
    lc_selection_free(&s);
  }
  CHECK(monotone, "hybrid: a larger threshold never refines the edge");
  free(info);
  lc_brick_close(b);
}

static void test_zeta_by_hand(void)
{
  /* (1/4) * (0.25 * 0.5 + 0 + 0.25 * 0.25 + 0.0625 * 0.25) = 0.05078125 */
  const uint32_t hist[4] = {2, 0, 1, 1};
  const double alpha[4] = {0, 0.5, 1, 0.25};
  CHECK_NEAR(lc_lod_zeta(hist, 4, alpha, 0.5), sqrt(0.05078125), 1e-15, "zeta of a 4-bin histogram");
  CHECK_NEAR(lc_lod_zeta(hist, 4, alpha, 0.5), 0.22534695471649932, 1e-15, "zeta, literal");
  const uint32_t empty[4] = {0, 0, 0, 0};
  CHECK(lc_lod_zeta(empty, 4, alpha, 0.5) == 0, "zeta of an empty histogram is 0");
  const double flat[4] = {0.3, 0.3, 0.3, 0.3};
  CHECK(lc_lod_zeta(hist, 4, flat, 0.3) == 0, "zeta under a constant TF is 0");
  /* scaling the counts does not change zeta (shares, not counts) */
  const uint32_t scaled[4] = {200, 0, 100, 100};
  CHECK_NEAR(lc_lod_zeta(scaled, 4, alpha, 0.5), sqrt(0.05078125), 1e-15, "zeta uses shares");
}

/* ---- (d) the view frustum ---- */

static uint32_t noise_opaque(uint32_t x, uint32_t y, uint32_t z)
{
  if (x == 0 && y == 0 && z == 0) return 0;
  if (x == 1 && y == 0 && z == 0) return 1000;
  return 100 + rng() % 900;
}

static void check_in_view(const lc_Brick *b, const lc_TF *tf, lc_Camera cam, uint32_t gy_lo, uint32_t gy_hi,
                          const char *what)
{
  const lc_LodPolicy policies[4] = {LC_LOD_VIEW, LC_LOD_HYBRID, LC_LOD_TF, LC_LOD_FIXED};
  for (int p = 0; p < 4; p++) {
    lc_LodOptions o = options(policies[p], 0, tf, cam);
    lc_Selection s = run(b, &o, what);
    if (!s.levels) continue;
    int wrong = 0, view_driven = p < 2;
    for (uint32_t i = 0; i < lc_brick_header(b)->nblocks; i++) {
      uint32_t gy = (i / lc_brick_header(b)->grid[0]) % lc_brick_header(b)->grid[1];
      int culled = s.levels[i] == LC_LEVEL_CULLED, outside = gy < gy_lo || gy > gy_hi;
      wrong += culled != (view_driven && outside);
    }
    CHECK(wrong == 0, "%s, policy %d: %d blocks culled wrongly (want culled: rows outside %u..%u, view/hybrid only)",
          what, policies[p], wrong, gy_lo, gy_hi);
    lc_selection_free(&s);
  }
}

static void test_frustum(void)
{
  /* 8 x 6 x 2 blocks of 8^3; the camera looks along +x from x = -10, at y = 24, z = 8. */
  const uint32_t d[3] = {64, 48, 16};
  lc_Brick *b = prep_volume("frustum", d, LC_U16, 8, 32, noise_opaque);
  if (!b) return;
  lc_TF tf = tf_opaque_ramp();
  /* fov 10: half-width tan(5 deg) * 74 = 6.5 mm at the far end x = 64, so only the
     block rows y in [16, 32) (gy 2 and 3) are in view */
  check_in_view(b, &tf, perspective(-10, 24, 8, 100, 24, 8, 10), 2, 3, "perspective fov 10");
  /* orthographic, 20 mm high: y in [14, 34] sees rows gy 1..4 */
  lc_Camera ortho = perspective(-10, 24, 8, 100, 24, 8, 30);
  ortho.ortho = 1;
  ortho.ortho_height = 20;
  check_in_view(b, &tf, ortho, 1, 4, "orthographic 20 mm");
  /* looking away (-x) from outside: nothing is in view */
  check_in_view(b, &tf, perspective(-10, 24, 8, -100, 24, 8, 60), 99, 99, "looking away");
  /* from inside the volume (x = 36) along +x: blocks behind the eye (x <= 32) are culled */
  lc_LodOptions o = options(LC_LOD_VIEW, 0, &tf, perspective(36, 24, 8, 100, 24, 8, 90));
  lc_Selection s = run(b, &o, "from inside");
  if (s.levels) {
    int behind_kept = 0, ahead_culled = 0;
    for (uint32_t gz = 0; gz < 2; gz++)
      for (uint32_t gy = 0; gy < 6; gy++)
        for (uint32_t gx = 0; gx < 8; gx++) {
          int culled = s.levels[grid_index(b, gx, gy, gz)] == LC_LEVEL_CULLED;
          behind_kept += gx < 4 && !culled;
          ahead_culled += gx >= 4 && (gy == 2 || gy == 3) && culled;
        }
    CHECK(behind_kept == 0 && ahead_culled == 0, "from inside: %d blocks behind kept, %d on the axis ahead culled",
          behind_kept, ahead_culled);
  }
  lc_selection_free(&s);
  lc_brick_close(b);
}

/* ---- (e) distance: nearer never coarser ---- */

static uint32_t pattern[16 * 16 * 16];

/* The same 16^3 pattern repeated along x. */
static uint32_t repeated(uint32_t x, uint32_t y, uint32_t z) { return pattern[((z % 16) * 16 + (y % 16)) * 16 + x % 16]; }

static void test_nearer_not_coarser(void)
{
  for (int i = 0; i < 16 * 16 * 16; i++) pattern[i] = 50 + rng() % 900;
  pattern[0] = 0;
  pattern[1] = 1000;
  const uint32_t d[3] = {128, 16, 16};
  lc_Brick *b = prep_volume("repeated", d, LC_U16, 16, 32, repeated);
  if (!b) return;
  const int coarsest = (int)lc_brick_header(b)->levels - 1;
  lc_TF tf = tf_opaque_ramp();
  /* 8 identical blocks in a row along +x, the eye on the axis behind the first */
  lc_Camera cam = perspective(-30, 8, 8, 200, 8, 8, 40);
  const uint32_t W = 256, H = 256;
  Capture c;
  lc_BlockInfo *info = capture(b, &tf, cam, W, H, &c);
  int meta_same = 1, sizes_ok = 1;
  double px_per_tan = H / (2 * tan(20 * 3.14159265358979323846 / 180));
  for (uint32_t i = 0; i < lc_brick_header(b)->nblocks; i++) {
    meta_same &= info[i].zeta == info[0].zeta && memcmp(info[i].rms, info[0].rms, sizeof info[0].rms) == 0;
    double dist = 16.0 * i + 8 + 30, size = sqrt(3.0) / dist * px_per_tan;
    sizes_ok &= fabs(info[i].distance - dist) < 1e-9 && fabs(info[i].screen_size - size) < 1e-9 * size;
  }
  CHECK(meta_same, "repeated blocks have identical metadata");
  CHECK(sizes_ok, "screen size = sqrt(3) / d * H / (2 tan(fov / 2)) (block 0: %g px at %g mm)", info[0].screen_size,
        info[0].distance);
  int distinct_levels = 0;
  for (int p = 0; p < 2; p++) {
    lc_LodPolicy policy = p == 0 ? LC_LOD_VIEW : LC_LOD_HYBRID;
    const double view_th[] = {0.5, 1, 2, 4, 8, 16, 32}, hyb_th[] = {0.001, 0.003, 0.01, 0.03, 0.1, 0.3};
    const double *th = p == 0 ? view_th : hyb_th;
    size_t nth = p == 0 ? 7 : 6;
    for (size_t t = 0; t < nth; t++) {
      lc_LodOptions o = options(policy, th[t], &tf, cam);
      o.width = W;
      o.height = H;
      lc_Selection s = run(b, &o, "distance");
      if (!s.levels) continue;
      int inverted = 0, formula = 0;
      for (uint32_t i = 0; i + 1 < lc_brick_header(b)->nblocks; i++) inverted += s.levels[i] > s.levels[i + 1];
      distinct_levels += s.levels[0] != s.levels[lc_brick_header(b)->nblocks - 1];
      if (policy == LC_LOD_VIEW)
        for (uint32_t i = 0; i < lc_brick_header(b)->nblocks; i++) {
          /* the coarsest k whose voxel footprint size * 2^k is within the threshold */
          int want = coarsest;
          while (want > 0 && info[i].screen_size * (1 << want) > th[t]) want--;
          formula += s.levels[i] != want;
        }
      CHECK(inverted == 0, "policy %d threshold %g: %d nearer blocks coarser than the next farther", policy, th[t],
            inverted);
      CHECK(formula == 0, "view threshold %g: %d blocks off the screen-size rule", th[t], formula);
      lc_selection_free(&s);
    }
  }
  CHECK(distinct_levels >= 4, "the distance actually changes levels (%d selections)", distinct_levels);
  /* orthographic: no perspective, so identical blocks get identical levels */
  lc_Camera ortho = cam;
  ortho.ortho = 1;
  ortho.ortho_height = 40;
  lc_LodOptions o = options(LC_LOD_VIEW, 12, &tf, ortho);
  o.width = W;
  o.height = H;
  lc_Selection s = run(b, &o, "ortho distance");
  if (s.levels) {
    /* 256 px over 40 mm: sqrt(3) * 6.4 = 11.09 px per voxel, so 12 px allows L0 only */
    int same = 1;
    for (uint32_t i = 0; i < lc_brick_header(b)->nblocks; i++) same &= s.levels[i] == 0;
    CHECK(same, "ortho: every identical block at L0 (11.09 px per voxel, threshold 12)");
  }
  lc_selection_free(&s);
  o.threshold = 23;
  s = run(b, &o, "ortho distance 23");
  if (s.levels) CHECK(s.blocks_per_level[1] == lc_brick_header(b)->nblocks, "ortho threshold 23: every block at L1");
  lc_selection_free(&s);
  free(info);
  lc_brick_close(b);
}

/* ---- (f) the budget, (g) stats ---- */

/* Smooth waves with noise; zero (transparent under tf_clear_below) for z < 16,
   constant (homogeneous) for z >= 56. */
static uint32_t waves(uint32_t x, uint32_t y, uint32_t z)
{
  if (z < 16) return x == 63 && y == 63 ? 1000 : 0;
  if (z >= 56) return 800;
  double v = 550 + 300 * sin(x * 0.21) * cos(y * 0.13 + z * 0.07);
  uint32_t noise = x % 16 < 8 ? rng() % 120 : rng() % 8;
  return (uint32_t)v + noise;
}

/* Everything the stats say, recomputed from the levels. */
static void check_stats(const lc_Brick *b, const lc_Selection *s, const char *what)
{
  uint64_t bytes = 0;
  uint32_t per_level[LC_MAX_LEVELS] = {0}, culled = 0;
  for (uint32_t i = 0; i < s->nblocks; i++) {
    if (s->levels[i] == LC_LEVEL_CULLED) culled++;
    else per_level[s->levels[i]]++, bytes += bytes_at(b, s->levels[i]);
  }
  uint64_t full = (uint64_t)lc_brick_header(b)->nblocks * bytes_at(b, 0);
  CHECK(s->nblocks == lc_brick_header(b)->nblocks, "%s: nblocks", what);
  CHECK(s->bytes == bytes, "%s: bytes %llu, recomputed %llu", what, (unsigned long long)s->bytes,
        (unsigned long long)bytes);
  CHECK(s->full_bytes == full, "%s: full bytes %llu, want %llu", what, (unsigned long long)s->full_bytes,
        (unsigned long long)full);
  CHECK(s->culled == culled && memcmp(per_level, s->blocks_per_level, sizeof per_level) == 0, "%s: level counts", what);
  if (bytes) CHECK_NEAR(s->data_reduction, (double)full / (double)bytes, 1e-12 * s->data_reduction, what);
  else CHECK(isinf(s->data_reduction), "%s: everything culled: infinite reduction", what);
  CHECK(s->ms >= 0 && s->ms < 1e4, "%s: ms %g", what, s->ms);
}

/* The error of block info at level k as the policy measures it. */
static double policy_error(lc_LodPolicy p, const lc_BlockInfo *info, int k)
{
  double data = info->zeta * info->rms[k], pixels = info->screen_size * (double)(1 << k);
  return p == LC_LOD_VIEW ? pixels : p == LC_LOD_HYBRID ? data * pixels : data;
}

/* The atlas a selection of `bytes` needs: whole slots for it and the stand-ins. */
static uint64_t atlas_of(uint64_t slot, uint64_t stand_ins, uint64_t bytes)
{
  return (bytes + stand_ins + slot - 1) / slot * slot;
}

static void test_budget(void)
{
  const uint32_t d[3] = {64, 64, 64};
  lc_Brick *b = prep_volume("waves", d, LC_U16, 8, 32, waves);
  if (!b) return;
  const int coarsest = (int)lc_brick_header(b)->levels - 1;
  lc_TF tf = tf_clear_below();
  lc_Camera cam = perspective(32, -150, 40, 32, 32, 32, 30);
  Capture c;
  lc_BlockInfo *info = capture(b, &tf, cam, 64, 64, &c);
  const lc_LodPolicy policies[4] = {LC_LOD_TF, LC_LOD_HYBRID, LC_LOD_VIEW, LC_LOD_FIXED};
  const double thresholds[4] = {0.002, 0.01, 4.0, 0};
  for (int p = 0; p < 4; p++) {
    lc_LodOptions o = options(policies[p], thresholds[p], &tf, cam);
    o.level = 2;
    lc_Selection free_choice = run(b, &o, "unbudgeted");
    if (!free_choice.levels) continue;
    check_stats(b, &free_choice, "unbudgeted");
    const uint64_t U = free_choice.bytes, full = free_choice.full_bytes;
    const uint64_t C = (uint64_t)(lc_brick_header(b)->nblocks - free_choice.culled) * bytes_at(b, coarsest);
    CHECK(C < U && U < full, "policy %d: the unbudgeted choice (%llu bytes) is strictly between coarsest %llu and full %llu",
          policies[p], (unsigned long long)U, (unsigned long long)C, (unsigned long long)full);
    /* The budget bounds the renderer's atlas: whole L0 slots holding the
       selection and each culled block's coarsest level (II's stand-in). The
       bricks may take the budget's whole slots less the stand-ins. */
    const uint64_t slot = bytes_at(b, 0), stand_ins = (uint64_t)free_choice.culled * bytes_at(b, coarsest);
    const uint64_t AC = atlas_of(slot, stand_ins, C), AU = atlas_of(slot, stand_ins, U);
    const uint64_t budgets[] = {AC, AC + 13, AC + 1000, AU / 4 > AC ? AU / 4 : AC + slot, AU / 2 > AC ? AU / 2 : AC + 2 * slot,
                                AU - 1, AU, AU + 1, AU + 5000, (AU + full) / 2, full - 1, full, 2 * full};
    for (size_t k = 0; k < sizeof budgets / sizeof budgets[0]; k++) {
      uint64_t budget = budgets[k], fit = budget / slot * slot - stand_ins;
      o.budget_mb = (double)budget / 1048576.0;
      lc_Selection s = run(b, &o, "budgeted");
      if (!s.levels) continue;
      char what[96];
      snprintf(what, sizeof what, "policy %d budget %llu", policies[p], (unsigned long long)budget);
      check_stats(b, &s, what);
      CHECK(s.bytes <= fit && atlas_of(slot, stand_ins, s.bytes) <= budget,
            "%s: %llu bytes (an atlas of %llu) over the budget", what, (unsigned long long)s.bytes,
            (unsigned long long)atlas_of(slot, stand_ins, s.bytes));
      CHECK(s.culled == free_choice.culled, "%s: culling does not depend on the budget", what);
      int wrong_way = 0, room_left = 0;
      uint64_t room = fit - s.bytes;
      for (uint32_t i = 0; i < lc_brick_header(b)->nblocks; i++) {
        int l = s.levels[i], f = free_choice.levels[i];
        if (f == (int)LC_LEVEL_CULLED) continue;
        /* over the unbudgeted choice: only coarsening; under it: only refining */
        wrong_way += fit < U ? l < f : l > f;
        /* used when data is available: no finer level that lowers this block's error still fits */
        if (fit >= U)
          for (int j = l - 1; j >= 0; j--)
            if (policy_error(o.policy == LC_LOD_FIXED ? LC_LOD_TF : o.policy, &info[i], j) <
                policy_error(o.policy == LC_LOD_FIXED ? LC_LOD_TF : o.policy, &info[i], l)) {
              room_left += bytes_at(b, j) - bytes_at(b, l) <= room;
              break;
            }
      }
      CHECK(wrong_way == 0, "%s: %d blocks moved the wrong way from the unbudgeted choice", what, wrong_way);
      CHECK(room_left == 0, "%s: %d blocks could still be refined within the %llu bytes left", what, room_left,
            (unsigned long long)room);
      if (fit >= U) CHECK(s.bytes >= U, "%s: refining never lowers the bytes", what);
      if (fit == U) CHECK(memcmp(s.levels, free_choice.levels, lc_brick_header(b)->nblocks) == 0, "%s: budget = choice: unchanged", what);
      if (fit < U) CHECK(fit - s.bytes < bytes_at(b, 0), "%s: coarsening stops as soon as the budget is met", what);
      lc_selection_free(&s);
    }
    /* below the all-coarsest selection's atlas: LC_E_RANGE naming both sizes */
    o.budget_mb = (double)(AC - 1) / 1048576.0;
    lc_Selection s;
    lc_Err err = {0};
    int rc = lc_lod_select(b, &o, &s, &err);
    char want_budget[64], want_coarsest[64];
    snprintf(want_budget, sizeof want_budget, "%llu bytes", (unsigned long long)(AC - 1));
    snprintf(want_coarsest, sizeof want_coarsest, "%llu bytes", (unsigned long long)AC);
    CHECK(rc == LC_E_RANGE && s.levels == NULL, "policy %d: budget below the coarsest: LC_E_RANGE, got %d", policies[p], rc);
    CHECK(strstr(err.msg, want_budget) && strstr(err.msg, want_coarsest), "message names %s and %s: %s", want_budget,
          want_coarsest, err.msg);
    lc_selection_free(&s);
    lc_selection_free(&free_choice);
  }
  /* budget spent only where the error drops: flat blocks (homogeneous, zero error
     at every level) stay coarsest under tf even with room for everything at L0 */
  lc_LodOptions o = options(LC_LOD_TF, 1e9, &tf, cam);
  o.budget_mb = 1e6;
  lc_Selection s = run(b, &o, "huge budget");
  if (s.levels) {
    int wasted = 0, unrefined = 0;
    for (uint32_t i = 0; i < lc_brick_header(b)->nblocks; i++) {
      int l = s.levels[i];
      if (l == (int)LC_LEVEL_CULLED) continue;
      int gains = 0, finer_better = 0;
      for (int j = 0; j < coarsest; j++) gains |= info[i].zeta * info[i].rms[j] < info[i].zeta * info[i].rms[coarsest];
      for (int j = 0; j < l; j++) finer_better |= info[i].zeta * info[i].rms[j] < info[i].zeta * info[i].rms[l];
      wasted += !gains && l != coarsest;
      unrefined += finer_better;
    }
    CHECK(wasted == 0, "%d blocks refined with no error to gain", wasted);
    CHECK(unrefined == 0, "%d blocks left where a finer level has less error", unrefined);
    CHECK(s.blocks_per_level[0] > 0 && s.blocks_per_level[coarsest] > 0, "huge budget: error blocks at L0 (%u), flat ones coarsest (%u)",
          s.blocks_per_level[0], s.blocks_per_level[coarsest]);
  }
  lc_selection_free(&s);
  /* bad budgets */
  const double bad[] = {NAN, INFINITY};
  for (int k = 0; k < 2; k++) {
    o.budget_mb = bad[k];
    lc_Err err = {0};
    CHECK(lc_lod_select(b, &o, &s, &err) == LC_E_USAGE && strstr(err.msg, "budget"), "budget %g is a usage error: %s",
          bad[k], err.msg);
  }
  /* everything culled: no bytes, infinite reduction */
  lc_TF none = tf_invisible();
  o = options(LC_LOD_TF, 0.01, &none, cam);
  s = run(b, &o, "invisible");
  if (s.levels) {
    CHECK(s.culled == lc_brick_header(b)->nblocks && s.bytes == 0, "an invisible TF culls everything");
    check_stats(b, &s, "invisible");
  }
  lc_selection_free(&s);
  free(info);
  lc_brick_close(b);
}

/* Even block columns: a step from 0 to 1000; odd ones: a gentle ramp 500..535. */
static uint32_t edges_and_ramps(uint32_t x, uint32_t y, uint32_t z)
{
  (void)z;
  if (x / 8 % 2 == 0) return x % 8 < 3 ? 0 : 1000;
  return 500 + 5 * (x % 8) + y % 2;
}

/* Over budget, the cheapest losses per byte go first: the ramps coarsen, the edges stay. */
static void test_budget_coarsens_cheap_losses(void)
{
  const uint32_t d[3] = {32, 16, 16};
  lc_Brick *b = prep_volume("edges_ramps", d, LC_U16, 8, 32, edges_and_ramps);
  if (!b) return;
  lc_TF tf = tf_opaque_ramp();
  lc_LodOptions o = options(LC_LOD_TF, 0, &tf, overview(d));
  lc_Selection free_choice = run(b, &o, "edges and ramps");
  if (!free_choice.levels) return;
  CHECK(free_choice.blocks_per_level[0] == lc_brick_header(b)->nblocks, "threshold 0: every block at L0");
  /* room for the edges at L0 and the ramps at L1, or coarser */
  uint32_t ramps = lc_brick_header(b)->nblocks / 2;
  uint64_t budget = free_choice.bytes - ramps * (bytes_at(b, 0) - bytes_at(b, 1));
  o.budget_mb = (double)budget / 1048576.0;
  lc_Selection s = run(b, &o, "edges and ramps, budgeted");
  if (s.levels) {
    int edges_coarsened = 0, ramps_at_l0 = 0;
    for (uint32_t i = 0; i < lc_brick_header(b)->nblocks; i++) {
      int edge = i % 4 % 2 == 0;
      edges_coarsened += edge && s.levels[i] != 0;
      ramps_at_l0 += !edge && s.levels[i] == 0;
    }
    CHECK(s.bytes <= budget, "within the budget");
    CHECK(edges_coarsened == 0 && ramps_at_l0 == 0, "%d edge blocks coarsened, %d ramps left at L0", edges_coarsened,
          ramps_at_l0);
  }
  lc_selection_free(&s);
  lc_selection_free(&free_choice);
  lc_brick_close(b);
}

/* u8 data: one byte per voxel in every size */
static uint32_t u8_blocks(uint32_t x, uint32_t y, uint32_t z)
{
  (void)y;
  return z < 16 ? 0 : (uint32_t)(x * 7 + rng() % 20) % 256;
}

static void test_u8_stats(void)
{
  const uint32_t d[3] = {32, 32, 32};
  lc_Brick *b = prep_volume("u8", d, LC_U8, 16, 64, u8_blocks);
  if (!b) return;
  CHECK(lc_brick_header(b)->stored_type == LC_U8 && lc_brick_header(b)->nblocks == 8, "u8 stored as u8, 8 blocks");
  lc_TF tf = tf_clear_below();
  lc_LodOptions o = options(LC_LOD_TF, 0.001, &tf, overview(d));
  lc_Selection s = run(b, &o, "u8");
  if (s.levels) {
    check_stats(b, &s, "u8 tf");
    CHECK(s.full_bytes == 8u * 4096 && s.culled == 4, "u8: full bytes %llu (8 * 16^3), 4 culled (got %u)",
          (unsigned long long)s.full_bytes, s.culled);
    CHECK(s.bytes > 0 && s.data_reduction >= 2, "u8: culling halves the data at least (%g)", s.data_reduction);
  }
  lc_selection_free(&s);
  o = options(LC_LOD_FIXED, 0, &tf, overview(d));
  for (int level = 0; level < (int)lc_brick_header(b)->levels; level++) {
    o.level = level;
    s = run(b, &o, "fixed");
    if (s.levels) {
      CHECK(s.blocks_per_level[level] == 8 && s.culled == 0, "fixed L%d: all 8 blocks there", level);
      CHECK(s.bytes == 8 * bytes_at(b, level) && s.data_reduction == (double)(1u << (3 * level)),
            "fixed L%d: reduction %g", level, s.data_reduction);
    }
    lc_selection_free(&s);
  }
  lc_brick_close(b);
}

/* ---- (i) callbacks and bad options ---- */

typedef struct BadPolicy {
  uint32_t at;
  int level;
  int fail;
  uint32_t calls, out_of_order;
} BadPolicy;

static int bad_policy(void *ctx, const lc_BlockInfo *block, int *level, lc_Err *err)
{
  BadPolicy *p = ctx;
  p->out_of_order += block->index != p->calls++;
  if (block->index != p->at) {
    *level = block->index % 2 ? -1 : 0;
    return LC_OK;
  }
  if (p->fail) return lc_fail(err, LC_E_USAGE, "policy gave up at %u", block->index);
  *level = p->level;
  return LC_OK;
}

static void test_callback_and_options(void)
{
  const uint32_t d[3] = {32, 16, 16};
  lc_Brick *b = prep_volume("callback", d, LC_U16, 8, 32, noise_opaque);
  if (!b) return;
  lc_TF tf = tf_opaque_ramp();
  BadPolicy bp = {.at = 99};
  lc_LodOptions o = options(LC_LOD_CALLBACK, 0, &tf, overview(d));
  o.callback = bad_policy;
  o.callback_ctx = &bp;
  lc_Selection s = run(b, &o, "callback");
  if (s.levels) {
    CHECK(s.culled == 8 && s.blocks_per_level[0] == 8, "callback: odd blocks culled (-1), even at L0");
    CHECK(s.levels[3] == LC_LEVEL_CULLED && s.levels[4] == 0, "callback levels land on their blocks");
    CHECK(bp.calls == lc_brick_header(b)->nblocks && bp.out_of_order == 0, "callback called once per block in row-major order");
  }
  lc_selection_free(&s);
  const int bad_levels[] = {4, 99, -2, -1000};
  for (int k = 0; k < 4; k++) {
    bp = (BadPolicy){.at = 5, .level = bad_levels[k]};
    lc_Err err = {0};
    int rc = lc_lod_select(b, &o, &s, &err);
    char level[32];
    snprintf(level, sizeof level, "%d", bad_levels[k]);
    CHECK(rc == LC_E_RANGE && s.levels == NULL, "level %d: LC_E_RANGE, got %d", bad_levels[k], rc);
    CHECK(strstr(err.msg, "block 5") && strstr(err.msg, level) && strstr(err.msg, "0..3"),
          "message names the block, the level and the range: %s", err.msg);
  }
  bp = (BadPolicy){.at = 7, .fail = 1};
  lc_Err err = {0};
  CHECK(lc_lod_select(b, &o, &s, &err) == LC_E_USAGE && strstr(err.msg, "gave up at 7") && s.levels == NULL,
        "a callback's error is passed on: %s", err.msg);
  o.callback = NULL;
  CHECK(lc_lod_select(b, &o, &s, &err) == LC_E_USAGE, "callback policy without a function");

  o = options(LC_LOD_FIXED, 0, &tf, overview(d));
  o.level = 4;
  CHECK(lc_lod_select(b, &o, &s, &err) == LC_E_RANGE && strstr(err.msg, "0..3"), "fixed level 4 of 0..3: %s", err.msg);
  o.level = -1;
  CHECK(lc_lod_select(b, &o, &s, &err) == LC_E_RANGE, "fixed level -1");
  o = options(LC_LOD_TF, -0.5, &tf, overview(d));
  CHECK(lc_lod_select(b, &o, &s, &err) == LC_E_USAGE && strstr(err.msg, "threshold"), "negative threshold: %s", err.msg);
  o.threshold = NAN;
  CHECK(lc_lod_select(b, &o, &s, &err) == LC_E_USAGE, "NaN threshold");
  o.threshold = INFINITY;
  CHECK(lc_lod_select(b, &o, &s, &err) == LC_E_USAGE, "infinite threshold");
  o = options(LC_LOD_TF, 0.1, NULL, overview(d));
  CHECK(lc_lod_select(b, &o, &s, &err) == LC_E_USAGE && strstr(err.msg, "transfer function"), "no TF: %s", err.msg);
  o = options(LC_LOD_VIEW, 0.1, &tf, perspective(1, 1, 1, 1, 1, 1, 30));
  CHECK(lc_lod_select(b, &o, &s, &err) == LC_E_USAGE && strstr(err.msg, "camera"), "eye = target: %s", err.msg);
  o = options(LC_LOD_VIEW, 0.1, &tf, overview(d));
  o.height = 0;
  CHECK(lc_lod_select(b, &o, &s, &err) == LC_E_USAGE, "no image size");
  lc_selection_free(&s);
  lc_selection_free(&s);

  lc_LodPolicy p = LC_LOD_FIXED;
  CHECK(lc_lod_policy_parse("hybrid", &p) == 0 && p == LC_LOD_HYBRID, "parse hybrid");
  CHECK(lc_lod_policy_parse("view", &p) == 0 && p == LC_LOD_VIEW, "parse view");
  CHECK(lc_lod_policy_parse("tf", &p) == 0 && p == LC_LOD_TF, "parse tf");
  CHECK(lc_lod_policy_parse("fixed", &p) == 0 && p == LC_LOD_FIXED, "parse fixed");
  CHECK(lc_lod_policy_parse("Hybrid", &p) == -1 && lc_lod_policy_parse("", &p) == -1, "unknown names");
  CHECK(lc_lod_default_threshold(LC_LOD_TF) == 1e-4 && lc_lod_default_threshold(LC_LOD_VIEW) == 1.0 &&
            lc_lod_default_threshold(LC_LOD_HYBRID) == 1e-3 && lc_lod_default_threshold(LC_LOD_FIXED) == 0,
        "default thresholds per policy");
  for (lc_LodPolicy q = LC_LOD_FIXED; q <= LC_LOD_HYBRID; q++)
    CHECK(lc_lod_policy_parse(lc_lod_policy_name(q), &p) == 0 && p == q, "name of policy %d reads back", (int)q);
  CHECK(strcmp(lc_lod_policy_name(LC_LOD_CALLBACK), "function") == 0, "a callback policy is a function");
  lc_brick_close(b);
}

/* ---- (h) the selection cache ---- */

static int same_selection(const lc_Selection *a, const lc_Selection *b)
{
  return a->levels && b->levels && a->nblocks == b->nblocks && memcmp(a->levels, b->levels, a->nblocks) == 0 &&
         a->bytes == b->bytes && a->full_bytes == b->full_bytes && a->culled == b->culled &&
         memcmp(a->blocks_per_level, b->blocks_per_level, sizeof a->blocks_per_level) == 0 &&
         a->data_reduction == b->data_reduction;
}

/* One selection through the cache, checked against a fresh lc_lod_select of the
   same options: the same selection, from the cache or not as `want_cached` says.
   Returns the fresh one (the caller frees it). */
static lc_Selection cached_vs_fresh(lc_LodCache *c, const lc_Brick *b, const lc_LodOptions *o, int want_cached,
                                    const char *what)
{
  lc_Selection s, fresh = run(b, o, what);
  lc_Err err = {0};
  int rc = lc_lod_select_cached(c, b, o, &s, &err);
  CHECK(rc == LC_OK, "%s: %s", what, err.msg);
  if (rc != LC_OK) return fresh;
  CHECK(s.cached == want_cached, "%s: cached %d, want %d", what, s.cached, want_cached);
  CHECK(same_selection(&s, &fresh), "%s: the cache's selection is a fresh one's", what);
  check_stats(b, &s, what);
  lc_selection_free(&s);
  return fresh;
}

static void check_cache(lc_LodCache *c, const lc_Brick *b, const lc_LodOptions *o, int want_cached, const char *what)
{
  lc_Selection fresh = cached_vs_fresh(c, b, o, want_cached, what);
  lc_selection_free(&fresh);
}

static void test_selection_cache(void)
{
  const uint32_t d[3] = {64, 64, 64};
  lc_Brick *b = prep_volume("waves-cache", d, LC_U16, 8, 32, waves);
  lc_LodCache *c = lc_lod_cache_new();
  CHECK(c != NULL, "a new cache");
  if (!b || !c) return;
  lc_TF tf = tf_clear_below();
  lc_Camera cam = perspective(32, -60, 40, 32, 32, 32, 40);
  lc_LodOptions base = options(LC_LOD_HYBRID, 3e-3, &tf, cam); /* L0 to L3 */
  lc_Selection first = cached_vs_fresh(c, b, &base, 0, "hybrid, first");
  check_cache(c, b, &base, 1, "hybrid, unchanged");

  /* each input the hybrid policy reads: a new selection, which a stale one would not equal */
  lc_TF tf2 = tf;
  tf2.rgba[2][3] = 0.3; /* opacity at 1 */
  lc_LodOptions changed[5] = {base, base, base, base, base};
  const char *names[5] = {"a TF point", "the camera", "the threshold", "the budget", "the image size"};
  changed[0].tf = &tf2;
  changed[1].camera.eye[0] += 40;
  changed[2].threshold = 9e-3;
  changed[3].budget_mb = 0.5 * first.bytes / 1048576.0;
  changed[4].width = changed[4].height = 512;
  for (int i = 0; i < 5; i++) {
    char what[64];
    snprintf(what, sizeof what, "hybrid, %s changed", names[i]);
    lc_Selection fresh = cached_vs_fresh(c, b, &changed[i], 0, what);
    CHECK(!same_selection(&fresh, &first), "%s: the selection changes (else the test proves nothing)", what);
    lc_selection_free(&fresh);
  }
  /* the base is still among the last LC_LOD_CACHE_ENTRIES */
  check_cache(c, b, &base, 1, "hybrid, back to the first");
  /* a moving camera under hybrid: new selections, from the blocks' TF classes
     and zetas of the first */
  for (int i = 1; i <= 3; i++) {
    lc_LodOptions moving = base;
    moving.camera.eye[2] += 7.0 * i;
    check_cache(c, b, &moving, 0, "hybrid, a moving camera");
  }
  lc_selection_free(&first);

  /* what a policy does not read does not count: tf ignores the camera and the
     size, view the TF, fixed (without a budget) both */
  lc_LodOptions tf_only = options(LC_LOD_TF, 2e-4, &tf, cam), moved = tf_only;
  moved.camera.eye[1] -= 100;
  moved.width = 300;
  check_cache(c, b, &tf_only, 0, "tf, first");
  check_cache(c, b, &moved, 1, "tf, camera and size changed");
  moved.tf = &tf2;
  check_cache(c, b, &moved, 0, "tf, TF changed");
  lc_LodOptions view = options(LC_LOD_VIEW, 1, &tf, cam), view_tf2 = view;
  view_tf2.tf = &tf2;
  check_cache(c, b, &view, 0, "view, first");
  check_cache(c, b, &view_tf2, 1, "view, TF changed");
  lc_LodOptions fixed = options(LC_LOD_FIXED, 0, &tf, cam), fixed_budget;
  fixed.level = 1;
  check_cache(c, b, &fixed, 0, "fixed, first");
  fixed.tf = &tf2;
  fixed.camera.eye[2] += 10;
  check_cache(c, b, &fixed, 1, "fixed, TF and camera changed");
  fixed.level = 2;
  check_cache(c, b, &fixed, 0, "fixed, level changed");
  fixed_budget = fixed;
  fixed_budget.level = 0;
  fixed_budget.budget_mb = 0.01;
  check_cache(c, b, &fixed_budget, 0, "fixed under a budget, first");
  fixed_budget.tf = &tf;
  check_cache(c, b, &fixed_budget, 0, "fixed under a budget, TF changed");

  /* a hit is no licence for bad options: the tf policy's key has no camera */
  lc_Selection s;
  lc_Err err = {0};
  moved = tf_only;
  moved.camera.target[0] = moved.camera.eye[0], moved.camera.target[1] = moved.camera.eye[1];
  moved.camera.target[2] = moved.camera.eye[2];
  CHECK(lc_lod_select_cached(c, b, &moved, &s, &err) == LC_E_USAGE && !s.levels && strstr(err.msg, "coincide"),
        "a bad camera fails as without the cache: %s", err.msg);

  /* the entry used longest ago goes first */
  lc_LodOptions views[LC_LOD_CACHE_ENTRIES + 1];
  for (int i = 0; i <= LC_LOD_CACHE_ENTRIES; i++) {
    views[i] = view;
    views[i].camera.eye[0] += 5.0 * (i + 1);
    check_cache(c, b, &views[i], 0, "view, one of many cameras");
  }
  check_cache(c, b, &views[1], 1, "view, the oldest camera kept");
  check_cache(c, b, &views[0], 0, "view, a camera pushed out");

  /* another brick, even of the same file, is another key; callbacks are never cached */
  lc_Brick *again = lc_brick_open(lc_brick_path(b), &err);
  CHECK(again != NULL, "reopen: %s", err.msg);
  if (again) check_cache(c, again, &view, 0, "view, the file opened again");
  lc_brick_close(again);
  Capture cap;
  lc_BlockInfo *infos = capture(b, &tf, cam, 64, 64, &cap);
  lc_LodOptions cb = options(LC_LOD_CALLBACK, 0, &tf, cam);
  cb.callback = capture_policy;
  cb.callback_ctx = &cap;
  check_cache(c, b, &cb, 0, "callback, first");
  check_cache(c, b, &cb, 0, "callback, again");
  free(infos);
  lc_lod_cache_free(c);
  lc_lod_cache_free(NULL);
  lc_brick_close(b);
}

int main(void)
{
  CHECK_RNG_SEED(1234567ull);
  const char *base = getenv("LODCAST_TMP");
  snprintf(tmpdir, sizeof tmpdir, "%s/lod-XXXXXX", base && *base ? base : "/tmp");
  if (!mkdtemp(tmpdir)) return 1;
  test_zeta_by_hand();
  test_transparent_culled();
  test_homogeneous_coarsest();
  test_edge_refined();
  test_frustum();
  test_nearer_not_coarser();
  test_budget();
  test_budget_coarsens_cheap_losses();
  test_u8_stats();
  test_callback_and_options();
  test_selection_cache();
  char cmd[1200];
  snprintf(cmd, sizeof cmd, "rm -rf '%s'", tmpdir);
  if (system(cmd) != 0) return 1;
  return check_summary();
}
