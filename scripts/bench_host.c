/* Benchmark of the host work per frame (what `make bench-host` runs):
 *
 *   build/bench/bench_host [FILE]
 *
 * Renders FILE (a brick file; without it gen:noise:512,512,512 in 8^3 blocks,
 * 262,144 blocks, is prepped into a temporary folder under $LODCAST_TMP or /tmp
 * and removed at the end) at 128 x 128 and times, per frame, the host work:
 * the selection (lc_lod_select) plus lc_render's time outside the kernel and
 * the read-back (levels, residency, TF tables, classification). Frames alternate
 * between "fresh" (lc_lod_select, and lc_renderer_set_caching(r, 0): everything
 * recomputed) and "reused" (lc_lod_select_cached, caching on), $BENCH_HOST_RUNS
 * (default 9) of each, and the medians are printed, per scenario: an unchanged
 * frame under the view, hybrid and tf policies, and a camera that moves every
 * frame under the tf policy (which does not read the camera), the hybrid policy
 * (a new selection, from the blocks' TF classes and zetas kept) and the view policy,
 * also with the selections of 4 frames to come prefetched, as bench-stream's
 * fly-throughs do. Fresh and reused frames take turns along one orbit, so a
 * reused frame finds 3 of its 5 selections made by the reused frame two steps
 * before (in an animation of reused frames only it would find 4).
 *
 * It reports, it does not assert: the exit status is non-zero only when something
 * fails to run. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "lodcast.h"
#include "render.h"
#include "bench_cpu.h"

enum { MAX_RUNS = 99, MAX_AHEAD = 4, SIZE = 128 };

static double now_ms(void)
{
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return 1e3 * (double)ts.tv_sec + 1e-6 * (double)ts.tv_nsec;
}

static void die(const char *what, const lc_Err *err)
{
  fprintf(stderr, "bench-host: %s: %s\n", what, err ? err->msg : "failed");
  exit(1);
}

static int cmp_double(const void *a, const void *b)
{
  double x = *(const double *)a, y = *(const double *)b;
  return x < y ? -1 : x > y;
}

static double median(const double *v, int n)
{
  double s[MAX_RUNS];
  memcpy(s, v, sizeof *v * (size_t)n);
  qsort(s, (size_t)n, sizeof *s, cmp_double);
  return n % 2 ? s[n / 2] : 0.5 * (s[n / 2 - 1] + s[n / 2]);
}

/* What one frame cost, ms. */
typedef struct Frame {
  double select, render_host, kernel;
} Frame;

typedef struct Bench {
  lc_Brick *b;
  lc_Renderer *r;
  lc_LodCache *cache;
  lc_TF tf;
  lc_Camera camera;
} Bench;

static lc_Selection select_or_die(Bench *bn, const lc_LodOptions *lo, int reuse)
{
  lc_Err err = {0};
  lc_Selection sel;
  int rc = reuse ? lc_lod_select_cached(bn->cache, bn->b, lo, &sel, &err) : lc_lod_select(bn->b, lo, &sel, &err);
  if (rc != LC_OK) die("selection", &err);
  return sel;
}

/* The camera on a circle around the volume's centre, at step i of an orbit. */
static lc_Camera orbit(const lc_BrickHeader *h, int i)
{
  lc_Camera c = {.up = {0, 0, 1}, .fov = 35};
  double r = 0, a = -1.2 + 0.01 * i, lo[3], hi[3];
  lc_brick_world_bounds(h, lo, hi);
  for (int k = 0; k < 3; k++) {
    c.target[k] = 0.5 * (lo[k] + hi[k]);
    r += 0.25 * (hi[k] - lo[k]) * (hi[k] - lo[k]);
  }
  r = 2.2 * sqrt(r);
  c.eye[0] = c.target[0] + r * cos(a), c.eye[1] = c.target[1] + r * sin(a), c.eye[2] = c.target[2] + 0.4 * r;
  return c;
}

/* Frame i of an orbit under lo (moving: a new camera each frame), with `ahead`
   frames prefetched, fresh or reusing. */
static Frame frame(Bench *bn, lc_LodOptions lo, int i, int moving, int ahead, int reuse)
{
  const lc_BrickHeader *h = lc_brick_header(bn->b);
  lc_Selection sel[1 + MAX_AHEAD];
  lc_Prefetch pre[MAX_AHEAD];
  double t = now_ms();
  for (int k = 0; k <= ahead; k++) {
    lo.camera = orbit(h, moving ? i + k : 0);
    sel[k] = select_or_die(bn, &lo, reuse);
    if (k > 0) pre[k - 1] = (lc_Prefetch){.levels = sel[k].levels, .camera = lo.camera};
  }
  Frame f = {.select = now_ms() - t};
  lc_RenderOptions opt = lc_render_defaults();
  opt.width = opt.height = SIZE;
  opt.tf = lo.tf;
  opt.camera = orbit(h, moving ? i : 0);
  opt.levels = sel[0].levels;
  opt.atlas_mb = lo.budget_mb;
  opt.prefetch = pre;
  opt.nprefetch = (uint32_t)ahead;
  lc_renderer_set_caching(bn->r, reuse);
  lc_Image *img = NULL;
  lc_RenderStats st;
  lc_Err err = {0};
  if (lc_render(bn->r, bn->b, &opt, &img, &st, &err) != LC_OK) die("render", &err);
  f.render_host = st.ms_total - st.ms_render - st.ms_readback;
  f.kernel = st.ms_render;
  lc_image_free(img);
  for (int k = 0; k <= ahead; k++) lc_selection_free(&sel[k]);
  return f;
}

static void scenario(Bench *bn, const char *label, lc_LodPolicy policy, double budget_mb, int moving, int ahead,
                     int runs)
{
  lc_LodOptions lo = {.policy = policy, .threshold = lc_lod_default_threshold(policy), .budget_mb = budget_mb,
                      .tf = &bn->tf, .width = SIZE, .height = SIZE};
  Frame fresh[MAX_RUNS], reused[MAX_RUNS];
  frame(bn, lo, 0, moving, ahead, 1); /* makes the selection resident, and cached */
  for (int i = 0; i < runs; i++) {
    fresh[i] = frame(bn, lo, 2 * i + 1, moving, ahead, 0);
    reused[i] = frame(bn, lo, 2 * i + 2, moving, ahead, 1);
  }
  double v[4][MAX_RUNS];
  for (int i = 0; i < runs; i++) {
    v[0][i] = fresh[i].select + fresh[i].render_host, v[1][i] = reused[i].select + reused[i].render_host;
    v[2][i] = fresh[i].select, v[3][i] = reused[i].select;
  }
  double rh[2][MAX_RUNS], kernel[MAX_RUNS];
  for (int i = 0; i < runs; i++) rh[0][i] = fresh[i].render_host, rh[1][i] = reused[i].render_host,
                                 kernel[i] = reused[i].kernel;
  printf("%-44s %9.2f %9.2f  %9.2f %9.2f  %9.2f %9.2f  %8.1f\n", label, median(v[0], runs), median(v[1], runs),
         median(v[2], runs), median(v[3], runs), median(rh[0], runs), median(rh[1], runs), median(kernel, runs));
}

int main(int argc, char **argv)
{
  const char *env_runs = getenv("BENCH_HOST_RUNS");
  int runs = env_runs && *env_runs ? atoi(env_runs) : 9;
  if (runs < 1 || runs > MAX_RUNS) {
    fprintf(stderr, "bench-host: BENCH_HOST_RUNS must be 1..%d\n", MAX_RUNS);
    return 1;
  }
  lc_Err err = {0};
  char dir[1024] = "", path[1200];
  if (argc > 1) {
    snprintf(path, sizeof path, "%s", argv[1]);
  } else {
    const char *base = getenv("LODCAST_TMP");
    snprintf(dir, sizeof dir, "%s/bench-host-XXXXXX", base && *base ? base : "/tmp");
    if (!mkdtemp(dir)) die("mkdtemp", NULL);
    snprintf(path, sizeof path, "%s/noise512-b8.lcv", dir);
    lc_Source *src = lc_source_open("gen:noise:512,512,512", NULL, &err);
    if (!src) die("gen:noise", &err);
    lc_PrepOptions po = lc_prep_defaults();
    po.block = 8;
    po.zstd_level = 1;
    po.progress = 0;
    if (lc_prep(src, path, &po, NULL, &err) != LC_OK) die("prep", &err);
    lc_source_close(src);
  }
  Bench bn = {0};
  if (!(bn.b = lc_brick_open(path, &err))) die(path, &err);
  char kernels[4200];
  const char *data = getenv("LODCAST_DATA");
  snprintf(kernels, sizeof kernels, "%s/kernels", data && *data ? data : ".");
  const lc_RendererConfig cfg = {.device = getenv("LODCAST_DEVICE"), .kernel_dir = kernels, .cache_mb = 4096};
  if (!(bn.r = lc_renderer_new(&cfg, &err))) die("renderer", &err);
  if (!(bn.cache = lc_lod_cache_new())) die("cache", NULL);
  if (lc_tf_preset(&bn.tf, "ct-skin-bone", &err) != LC_OK) die("tf", &err);

  const lc_BrickHeader *h = lc_brick_header(bn.b);
  printf("host work per frame: %s, %ux%ux%u, %u blocks of %u^3, %ux%u image, %s; medians of %d frames each,\n"
         "fresh (lc_lod_select, renderer caching off) and reused (lc_lod_select_cached, caching on) alternating\n",
         path, h->dims[0], h->dims[1], h->dims[2], h->nblocks, h->block, SIZE, SIZE, lc_renderer_device(bn.r), runs);
  print_cpu();
  printf("\n%-44s %19s  %19s  %19s  %8s\n", "", "host ms", "selection ms", "lc_render host ms", "kernel");
  printf("%-44s %9s %9s  %9s %9s  %9s %9s  %8s\n", "scenario", "fresh", "reused", "fresh", "reused", "fresh", "reused",
         "ms");
  scenario(&bn, "unchanged frame, view, budget 64 MB", LC_LOD_VIEW, 64, 0, 0, runs);
  scenario(&bn, "unchanged frame, hybrid, budget 64 MB", LC_LOD_HYBRID, 64, 0, 0, runs);
  scenario(&bn, "unchanged frame, tf, no budget", LC_LOD_TF, 0, 0, 0, runs);
  scenario(&bn, "camera moving every frame, tf, no budget", LC_LOD_TF, 0, 1, 0, runs);
  scenario(&bn, "camera moving every frame, hybrid, no budget", LC_LOD_HYBRID, 0, 1, 0, runs);
  scenario(&bn, "camera moving every frame, view, budget 64 MB", LC_LOD_VIEW, 64, 1, 0, runs);
  scenario(&bn, "  the same, 4 frames prefetched", LC_LOD_VIEW, 64, 1, 4, runs);

  lc_lod_cache_free(bn.cache);
  lc_renderer_free(bn.r);
  lc_brick_close(bn.b);
  if (*dir) {
    remove(path);
    rmdir(dir);
  }
  return 0;
}
