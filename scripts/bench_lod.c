/* Benchmark of level-of-detail selection (what `make bench-lod` runs):
 *
 *   build/bench/bench_lod [DIR]
 *
 * Preps gen:noise:N,N,N (N = $BENCH_LOD_N, default 384) with 8^3 blocks
 * (110,592 blocks at 384) once per histogram bin count 16, 32, 64, 128, 256,
 * then times lc_lod_select with the tf and hybrid policies (median of
 * $BENCH_LOD_RUNS runs, default 9), a Lua policy through lodcast.select on an
 * embedded lua_State, and how far the selection at each bin count deviates from
 * the one at 256 bins for the same TF, camera and threshold. With DIR the brick
 * files are kept there and reused on the next run; without it they go to a
 * temporary folder under $LODCAST_TMP (or /tmp) that is removed at the end.
 *
 * It reports, it does not assert: the exit status is non-zero only when something
 * fails to run, never because a target is missed. */
#include <lauxlib.h>
#include <lualib.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "lodcast.h"
#include "lua_api.h"
#include "bench_cpu.h"

/* Monotonic seconds: only differences are used. */
static double now_s(void)
{
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

enum { NBINS = 5, MAX_RUNS = 99 };
static const uint32_t bin_counts[NBINS] = {256, 128, 64, 32, 16};
static const double thesis_ms[NBINS] = {0.0078, 0.0043, 0.0024, 0.0012, 0.0004};

#define TARGET_C_MS 0.0001   /* per block, C, 32 bins */
#define TARGET_LUA_MS 0.002  /* per block, a Lua policy */
#define THESIS_DEVIATION 0.3 /* percent at 32 bins */

/* Transparent below 0.4, a ramp, constant above 0.6: all three classes occur
   (at 384^3: 575 transparent, 939 homogeneous, 109,078 varying blocks). */
static const double tf_points[5][5] = {
  {0.0, 0.0, 0.0, 0.0, 0.0}, {0.4, 0.9, 0.5, 0.3, 0.0}, {0.5, 1.0, 0.8, 0.6, 0.3},
  {0.6, 1.0, 1.0, 1.0, 0.8}, {1.0, 1.0, 1.0, 1.0, 0.8}};
static const char *tf_lua = "{{0, 0, 0, 0, 0}, {0.4, 0.9, 0.5, 0.3, 0}, {0.5, 1, 0.8, 0.6, 0.3}, "
                            "{0.6, 1, 1, 1, 0.8}, {1, 1, 1, 1, 0.8}}";

typedef struct Bench {
  uint32_t n;            /* volume edge */
  int runs;
  lc_TF tf;
  lc_Camera camera;
  uint32_t width, height;
  double tf_threshold, hybrid_threshold;
} Bench;

static int die(const char *what, const lc_Err *err)
{
  fprintf(stderr, "bench-lod: %s: %s\n", what, err ? err->msg : "failed");
  exit(1);
}

static int cmp_double(const void *a, const void *b)
{
  double x = *(const double *)a, y = *(const double *)b;
  return x < y ? -1 : x > y;
}

static double median(double *v, int n)
{
  qsort(v, (size_t)n, sizeof *v, cmp_double);
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

static void brick_path(char *out, size_t size, const char *dir, uint32_t n, uint32_t bins)
{
  if (snprintf(out, size, "%s/noise%u-b8-bins%u.lcv", dir, n, bins) >= (int)size) {
    fprintf(stderr, "bench-lod: path too long\n");
    exit(1);
  }
}

/* Preps the noise volume with `bins` bins unless the file is already there. */
static void ensure_brick(const char *path, uint32_t n, uint32_t bins)
{
  struct stat st;
  if (stat(path, &st) == 0) return;
  char spec[64];
  snprintf(spec, sizeof spec, "gen:noise:%u,%u,%u", n, n, n);
  lc_Err err = {0};
  lc_Source *src = lc_source_open(spec, NULL, &err);
  if (!src) die(spec, &err);
  lc_PrepOptions opt = lc_prep_defaults();
  opt.block = 8;
  opt.bins = bins;
  opt.zstd_level = 1; /* the voxels are never read here: only the block table matters */
  opt.progress = 0;
  double t0 = now_s();
  if (lc_prep(src, path, &opt, NULL, &err) != LC_OK) die("prep", &err);
  lc_source_close(src);
  fprintf(stderr, "prepped %s (%u bins) in %.1f s\n", spec, bins, now_s() - t0);
}

static lc_LodOptions options(const Bench *bn, lc_LodPolicy policy, double threshold)
{
  lc_LodOptions o = {.policy = policy, .threshold = threshold, .tf = &bn->tf, .camera = bn->camera,
                     .width = bn->width, .height = bn->height};
  return o;
}

static lc_Selection select_or_die(const lc_Brick *b, const lc_LodOptions *o)
{
  lc_Selection s;
  lc_Err err = {0};
  if (lc_lod_select(b, o, &s, &err) != LC_OK) die("lc_lod_select", &err);
  return s;
}

/* Median wall time of one lc_lod_select, ms. */
static double time_select(const Bench *bn, const lc_Brick *b, lc_LodPolicy policy, double threshold)
{
  double t[MAX_RUNS];
  lc_LodOptions o = options(bn, policy, threshold);
  lc_Selection warm = select_or_die(b, &o);
  lc_selection_free(&warm);
  for (int r = 0; r < bn->runs; r++) {
    double t0 = now_s();
    lc_Selection s = select_or_die(b, &o);
    t[r] = 1000.0 * (now_s() - t0);
    lc_selection_free(&s);
  }
  return median(t, bn->runs);
}

/* ---- the Lua policy, through lodcast.select on an embedded state ---- */

static int l_now(lua_State *L)
{
  lua_pushnumber(L, now_s());
  return 1;
}

/* Returns (median ms inside lc_lod_select, median ms of the whole lodcast.select
   call) for each of: the C tf policy, a trivial Lua function, a Lua tf policy. */
static const char *lua_bench =
  "local path, runs, threshold, W, H, tfp, eye, target, now = ...\n"
  "local vol = assert(lodcast.open(path))\n"
  "local tf = lodcast.tf(load('return ' .. tfp)())\n"
  "local camera = lodcast.camera{eye = eye, target = target, up = {0, 0, 1}, fov = 30}\n"
  "local function trivial(b, ctx) return 0 end\n"
  "local function tf_policy(b, ctx)\n"
  "  if b.class == 'transparent' then return nil end\n"
  "  if b.class == 'homogeneous' then return ctx.nlevels - 1 end\n"
  "  local k = ctx.nlevels - 1\n"
  "  while k > 0 and b.zeta * b.rms[k] > ctx.threshold do k = k - 1 end\n"
  "  return k\n"
  "end\n"
  "local function median(t)\n"
  "  table.sort(t)\n"
  "  local n = #t\n"
  "  return n % 2 == 1 and t[(n + 1) // 2] or (t[n // 2] + t[n // 2 + 1]) / 2\n"
  "end\n"
  "local function bench(policy)\n"
  "  local inside, whole = {}, {}\n"
  "  local opts = {camera = camera, tf = tf, width = W, height = H, policy = policy, threshold = threshold}\n"
  "  lodcast.select(vol, opts)\n"
  "  for r = 1, runs do\n"
  "    local t0 = now()\n"
  "    local sel = lodcast.select(vol, opts)\n"
  "    whole[r] = 1000 * (now() - t0)\n"
  "    inside[r] = sel.ms\n"
  "  end\n"
  "  return median(inside), median(whole)\n"
  "end\n"
  "local c_in, c_all = bench('tf')\n"
  "local t_in, t_all = bench(trivial)\n"
  "local l_in, l_all = bench(tf_policy)\n"
  "local same = true\n"
  "local a = lodcast.select(vol, {camera = camera, tf = tf, width = W, height = H, policy = 'tf', threshold = threshold})\n"
  "local b = lodcast.select(vol, {camera = camera, tf = tf, width = W, height = H, policy = tf_policy, threshold = threshold})\n"
  "for i = 1, vol.nblocks do same = same and a.levels[i] == b.levels[i] end\n"
  "vol:close()\n"
  "return c_in, c_all, t_in, t_all, l_in, l_all, same\n";

static void push_vec3(lua_State *L, const double v[3])
{
  lua_createtable(L, 3, 0);
  for (int i = 0; i < 3; i++) {
    lua_pushnumber(L, v[i]);
    lua_rawseti(L, -2, i + 1);
  }
}

static int lua_pmain(lua_State *L)
{
  const Bench *bn = lua_touserdata(L, 1);
  const char *path = lua_tostring(L, 2);
  luaL_openlibs(L);
  luaL_requiref(L, "lodcast", luaopen_lodcast, 1);
  lua_pop(L, 1);
  if (luaL_loadstring(L, lua_bench) != LUA_OK) return lua_error(L);
  lua_pushstring(L, path);
  lua_pushinteger(L, bn->runs);
  lua_pushnumber(L, bn->tf_threshold);
  lua_pushinteger(L, bn->width);
  lua_pushinteger(L, bn->height);
  lua_pushstring(L, tf_lua);
  push_vec3(L, bn->camera.eye);
  push_vec3(L, bn->camera.target);
  lua_pushcfunction(L, l_now);
  lua_call(L, 9, 7);
  return 7;
}

typedef struct LuaTimes {
  double c_inside, c_whole, trivial_inside, trivial_whole, policy_inside, policy_whole;
  int same;
} LuaTimes;

static LuaTimes time_lua(const Bench *bn, const char *path)
{
  lua_State *L = luaL_newstate();
  if (!L) die("luaL_newstate", NULL);
  lua_pushcfunction(L, lua_pmain);
  lua_pushlightuserdata(L, (void *)bn);
  lua_pushstring(L, path);
  if (lua_pcall(L, 2, 7, 0) != LUA_OK) {
    fprintf(stderr, "bench-lod: Lua: %s\n", lua_tostring(L, -1));
    exit(1);
  }
  LuaTimes t = {lua_tonumber(L, 1), lua_tonumber(L, 2), lua_tonumber(L, 3), lua_tonumber(L, 4),
                lua_tonumber(L, 5), lua_tonumber(L, 6), lua_toboolean(L, 7)};
  lua_close(L);
  return t;
}

/* ---- deviation from 256 bins ---- */

typedef struct Deviation {
  double differ_pct;               /* blocks whose level (or culling) differs */
  long per_level[LC_MAX_LEVELS + 1]; /* blocks at L0..Lmax, then culled, minus the 256-bin counts */
} Deviation;

static Deviation deviation(const lc_Selection *ref, const lc_Selection *s, int levels)
{
  Deviation d = {0};
  uint32_t differ = 0;
  for (uint32_t i = 0; i < s->nblocks; i++) differ += s->levels[i] != ref->levels[i];
  d.differ_pct = 100.0 * differ / s->nblocks;
  for (int k = 0; k < levels; k++) d.per_level[k] = (long)s->blocks_per_level[k] - (long)ref->blocks_per_level[k];
  d.per_level[levels] = (long)s->culled - (long)ref->culled;
  return d;
}

static void print_distribution(const char *label, const lc_Selection *s, int levels)
{
  printf("  %-34s", label);
  for (int k = 0; k < levels; k++) printf(" L%d %6u", k, s->blocks_per_level[k]);
  printf("  culled %6u  reduction %6.2f:1\n", s->culled, s->data_reduction);
}

static void print_deviation(const char *label, const Deviation *d, int levels)
{
  printf("  %-34s %6.2f %%  ", label, d->differ_pct);
  for (int k = 0; k < levels; k++) printf(" L%d %+6ld", k, d->per_level[k]);
  printf("  culled %+6ld\n", d->per_level[levels]);
}

static const char *verdict(int met) { return met ? "met" : "MISSED"; }

int main(int argc, char **argv)
{
  Bench bn = {.n = 384, .runs = 9, .width = 512, .height = 512};
  const char *env_n = getenv("BENCH_LOD_N"), *env_runs = getenv("BENCH_LOD_RUNS");
  if (env_n && *env_n) bn.n = (uint32_t)strtoul(env_n, NULL, 10);
  if (env_runs && *env_runs) bn.runs = atoi(env_runs);
  if (bn.n < 16 || bn.n > 2048 || bn.runs < 1 || bn.runs > MAX_RUNS) {
    fprintf(stderr, "bench-lod: BENCH_LOD_N must be 16..2048 and BENCH_LOD_RUNS 1..%d\n", MAX_RUNS);
    return 1;
  }
  lc_Err err = {0};
  if (lc_tf_init(&bn.tf, tf_points, 5, 0, &err) != LC_OK) die("tf", &err);
  /* From outside a corner, above: part of the volume falls outside the frustum. */
  double c = bn.n / 2.0;
  bn.camera = (lc_Camera){.eye = {c + 1.1 * bn.n, c - 1.3 * bn.n, c + 0.9 * bn.n}, .target = {c * 0.8, c * 1.1, c}, .up = {0, 0, 1}, .fov = 30};
  /* at 256 bins these spread the blocks over every level (3:1 and 8:1 reduction) */
  bn.tf_threshold = 3e-4;
  bn.hybrid_threshold = 2e-3;

  char dir[1024];
  int keep = argc > 1;
  if (keep) {
    snprintf(dir, sizeof dir, "%s", argv[1]);
    mkdir(dir, 0777);
  } else {
    const char *base = getenv("LODCAST_TMP");
    snprintf(dir, sizeof dir, "%s/bench-lod-XXXXXX", base && *base ? base : "/tmp");
    if (!mkdtemp(dir)) {
      perror("bench-lod: mkdtemp");
      return 1;
    }
  }

  lc_Brick *bricks[NBINS];
  char paths[NBINS][1200];
  for (int i = 0; i < NBINS; i++) {
    brick_path(paths[i], sizeof paths[i], dir, bn.n, bin_counts[i]);
    ensure_brick(paths[i], bn.n, bin_counts[i]);
    if (!(bricks[i] = lc_brick_open(paths[i], &err))) die("open", &err);
  }
  const uint32_t nblocks = lc_brick_header(bricks[0])->nblocks;
  const int levels = (int)lc_brick_header(bricks[0])->levels;

  printf("LOD selection benchmark: gen:noise:%u,%u,%u, 8^3 blocks, %u blocks, L0..L%d; %ux%u view; median of %d runs\n",
         bn.n, bn.n, bn.n, nblocks, levels - 1, bn.width, bn.height, bn.runs);
  print_cpu();
  printf("thresholds: tf %g, hybrid %g (the same at every bin count)\n\n", bn.tf_threshold, bn.hybrid_threshold);

  /* selection time per block */
  double tf_ms[NBINS], hybrid_ms[NBINS], view_ms = time_select(&bn, bricks[0], LC_LOD_VIEW, 2.0);
  printf("selection time per block (lc_lod_select, ms per block)\n");
  printf("  %5s  %12s  %12s  %12s  %s\n", "bins", "tf", "hybrid", "thesis 5.3", "tf vs thesis");
  for (int i = 0; i < NBINS; i++) {
    tf_ms[i] = time_select(&bn, bricks[i], LC_LOD_TF, bn.tf_threshold) / nblocks;
    hybrid_ms[i] = time_select(&bn, bricks[i], LC_LOD_HYBRID, bn.hybrid_threshold) / nblocks;
    printf("  %5u  %12.7f  %12.7f  %12.4f  %.0fx faster\n", bin_counts[i], tf_ms[i], hybrid_ms[i], thesis_ms[i],
           thesis_ms[i] / tf_ms[i]);
  }
  printf("  (view policy, which needs no histogram: %.7f ms per block)\n\n", view_ms / nblocks);

  /* Lua policy on the 32- and 256-bin files (each call copies the histogram into Lua) */
  const int i32 = 3;
  LuaTimes lt = time_lua(&bn, paths[i32]), lt256 = time_lua(&bn, paths[0]);
  printf("Lua policy through lodcast.select (ms per block; inside = lc_lod_select's own time,\n"
         "whole = the lodcast.select call, which also builds the %u-entry result table)\n", nblocks);
  printf("  %-40s %12s %12s %12s %12s\n", "policy", "32 inside", "32 whole", "256 inside", "256 whole");
  printf("  %-40s %12.7f %12.7f %12.7f %12.7f\n", "C tf policy (policy = \"tf\")", lt.c_inside / nblocks,
         lt.c_whole / nblocks, lt256.c_inside / nblocks, lt256.c_whole / nblocks);
  printf("  %-40s %12.7f %12.7f %12.7f %12.7f\n", "trivial Lua function (return 0)", lt.trivial_inside / nblocks,
         lt.trivial_whole / nblocks, lt256.trivial_inside / nblocks, lt256.trivial_whole / nblocks);
  printf("  %-40s %12.7f %12.7f %12.7f %12.7f\n", "tf policy written in Lua", lt.policy_inside / nblocks,
         lt.policy_whole / nblocks, lt256.policy_inside / nblocks, lt256.policy_whole / nblocks);
  double lua_overhead = (lt.trivial_inside - lt.c_inside) / nblocks;
  printf("  overhead of a Lua function call per block at 32 bins: %.7f ms (trivial minus C, inside); at 256: %.7f ms\n",
         lua_overhead, (lt256.trivial_inside - lt256.c_inside) / nblocks);
  printf("  the Lua tf policy selects %s the C tf policy (32 bins), %s (256 bins)\n\n",
         lt.same ? "exactly what" : "SOMETHING OTHER THAN", lt256.same ? "the same" : "NOT THE SAME");

  /* deviation of the LOD distribution from 256 bins */
  printf("LOD distribution and deviation from 256 bins (same TF, camera, threshold)\n");
  double dev32[2] = {0, 0}, dev32_scaled[2] = {0, 0};
  for (int p = 0; p < 2; p++) {
    lc_LodPolicy policy = p == 0 ? LC_LOD_TF : LC_LOD_HYBRID;
    double threshold = p == 0 ? bn.tf_threshold : bn.hybrid_threshold;
    lc_LodOptions o = options(&bn, policy, threshold);
    lc_Selection ref = select_or_die(bricks[0], &o);
    char label[96];
    snprintf(label, sizeof label, "%s at 256 bins:", p == 0 ? "tf" : "hybrid");
    print_distribution(label, &ref, levels);
    printf("  %-34s %8s   %s\n", "", "differ", "blocks per level minus the 256-bin counts");
    for (int i = 1; i < NBINS; i++) {
      lc_Selection s = select_or_die(bricks[i], &o);
      Deviation d = deviation(&ref, &s, levels);
      snprintf(label, sizeof label, "%3u bins, threshold %g", bin_counts[i], threshold);
      print_deviation(label, &d, levels);
      if (bin_counts[i] == 32) dev32[p] = d.differ_pct;
      lc_selection_free(&s);
      /* eq. 3.7's 1/N makes zeta scale as 1/sqrt(N): the same selection needs the
         threshold scaled by sqrt(256/N) */
      lc_LodOptions scaled = options(&bn, policy, threshold * sqrt(256.0 / bin_counts[i]));
      s = select_or_die(bricks[i], &scaled);
      d = deviation(&ref, &s, levels);
      snprintf(label, sizeof label, "%3u bins, threshold x sqrt(256/N)", bin_counts[i]);
      print_deviation(label, &d, levels);
      if (bin_counts[i] == 32) dev32_scaled[p] = d.differ_pct;
      lc_selection_free(&s);
    }
    lc_selection_free(&ref);
    printf("\n");
  }

  printf("targets\n");
  printf("  %-58s %12s %10s  %s\n", "", "measured", "target", "");
  printf("  %-58s %12.7f %10.4f  %s\n", "C selection at 32 bins, tf, ms per block", tf_ms[i32], TARGET_C_MS,
         verdict(tf_ms[i32] < TARGET_C_MS));
  printf("  %-58s %12.7f %10.4f  %s\n", "C selection at 32 bins, hybrid, ms per block", hybrid_ms[i32], TARGET_C_MS,
         verdict(hybrid_ms[i32] < TARGET_C_MS));
  printf("  %-58s %12.7f %10.4f  %s\n", "Lua policy (tf in Lua) at 32 bins, ms per block", lt.policy_inside / nblocks,
         TARGET_LUA_MS, verdict(lt.policy_inside / nblocks < TARGET_LUA_MS));
  printf("  %-58s %12.7f %10.4f  %s\n", "Lua policy (trivial) at 32 bins, ms per block", lt.trivial_inside / nblocks,
         TARGET_LUA_MS, verdict(lt.trivial_inside / nblocks < TARGET_LUA_MS));
  printf("  %-58s %12.7f %10.4f  %s\n", "Lua policy (tf in Lua) at 256 bins, ms per block", lt256.policy_inside / nblocks,
         TARGET_LUA_MS, verdict(lt256.policy_inside / nblocks < TARGET_LUA_MS));
  printf("  %-58s %12.7f %10.4f  %s\n", "thesis table 5.3, 256 bins (ms per block)", tf_ms[0], thesis_ms[0],
         verdict(tf_ms[0] < thesis_ms[0]));
  printf("  %-58s %12.7f %10.4f  %s\n", "thesis table 5.3, 32 bins (ms per block)", tf_ms[i32], thesis_ms[3],
         verdict(tf_ms[i32] < thesis_ms[3]));
  printf("  %-58s %11.2f%% %9.1f%%  %s\n", "deviation from 256 bins at 32, tf, same threshold", dev32[0],
         THESIS_DEVIATION, verdict(dev32[0] <= THESIS_DEVIATION));
  printf("  %-58s %11.2f%% %9.1f%%  %s\n", "deviation from 256 bins at 32, hybrid, same threshold", dev32[1],
         THESIS_DEVIATION, verdict(dev32[1] <= THESIS_DEVIATION));
  printf("  %-58s %11.2f%% %9.1f%%  %s\n", "deviation at 32, tf, threshold x sqrt(256/32)", dev32_scaled[0],
         THESIS_DEVIATION, verdict(dev32_scaled[0] <= THESIS_DEVIATION));
  printf("  %-58s %11.2f%% %9.1f%%  %s\n", "deviation at 32, hybrid, threshold x sqrt(256/32)", dev32_scaled[1],
         THESIS_DEVIATION, verdict(dev32_scaled[1] <= THESIS_DEVIATION));

  for (int i = 0; i < NBINS; i++) lc_brick_close(bricks[i]);
  if (!keep) {
    for (int i = 0; i < NBINS; i++) remove(paths[i]);
    rmdir(dir);
  }
  return 0;
}
