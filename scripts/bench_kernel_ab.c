/* Two kernel folders against each other in one process, frame by frame: the
   same host code, brick files and cameras, renderer A's frame then B's, so the
   machine's load falls on both alike (on a shared machine separate runs differ by
   up to 2x). For kernels whose lc_FrameParams agree on the fields both read (a
   newer struct that only adds fields after the older one's, as the lighting
   fields did). Prints per brick file the median and min kernel ms
   (lc_RenderStats.ms_render) of A and B over an orbit at L0, ii (nb with -n),
   step 0.5, and the median of B/A per frame.

     make build/bench/bench_kernel_ab
     build/bench/bench_kernel_ab [-j] [-s] [-n] [-N] [-1] [-a] [-b RATIO] KERNELS_A KERNELS_B FRAMES SIZE FILE.lcv TF [FILE.lcv TF ...]

   e.g. A = kernels/ of a checkout of main, B = kernels/ of this one.

   TF is a preset name, or "bonsai" for scripts/bench_render.lua's bonsai TF.
   With -j, B's frames are jittered, with -s lit (VTK's lighting): with A = B,
   what each costs. With -1, A casts one ray per work item where B casts the
   device's packets (lc_renderer_set_packet; unlit nb and ii frames): with A = B, what
   packets gain. With -N, A samples nb and B ii: with A = B, what ii costs over
   nb (the ratio). With -a, both sample adaptively. With -b R, each
   frame's levels are a hybrid selection (threshold 0) under a budget of 1/R of
   L0's bytes, as bench_peers.lua's R:1 frames
   (mixed levels, where II blends blocks), in place of L0. Frame 1 (kernel
   build, atlas upload) is left out. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lodcast.h"
#include "render.h"

static int by_value(const void *a, const void *b)
{
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

static double median(double *v, int n)
{
  qsort(v, (size_t)n, sizeof *v, by_value);
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

static int load_tf(const char *name, lc_TF *tf, lc_Err *err)
{
  static const double bonsai[5][5] = {{0.00, 0, 0, 0, 0}, {0.12, 0.2, 0.5, 0.1, 0}, {0.25, 0.3, 0.7, 0.2, 0.1},
                                      {0.45, 0.7, 0.5, 0.3, 0.5}, {1.00, 1, 1, 1, 0.9}};
  if (strcmp(name, "bonsai") == 0) return lc_tf_init(tf, bonsai, 5, 0, err);
  return lc_tf_preset(tf, name, err);
}

/* Camera i of an orbit of n around the volume's centre: radius 2.6 bounding
   radii, 20 degrees up (as lodcast.path.orbit in bench_render.lua). */
static lc_Camera orbit(const lc_BrickHeader *h, int i, int n)
{
  lc_Camera c = {.fov = 30, .up = {0, 0, 1}};
  double r = 0;
  for (int a = 0; a < 3; a++) {
    c.target[a] = 0.5 * h->dims[a] * h->spacing[a];
    r += c.target[a] * c.target[a];
  }
  const double dist = 2.6 * sqrt(r), az = 2 * M_PI * i / n, el = 20 * M_PI / 180;
  c.eye[0] = c.target[0] + dist * cos(el) * cos(az);
  c.eye[1] = c.target[1] + dist * cos(el) * sin(az);
  c.eye[2] = c.target[2] + dist * sin(el);
  return c;
}

/* The hybrid policy's levels (threshold 0) for opt's frame under a budget of
   1/ratio of L0's bytes as the selection counts them (bench_peers.lua's
   budgets); lc_selection_free frees *sel. */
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

int main(int argc, char **argv)
{
  int jitter_b = 0, lit_b = 0, nb = 0, one_ray_a = 0, nb_a = 0, adaptive = 0;
  double budget_ratio = 0;
  for (; argc > 1 && argv[1][0] == '-'; argc--, argv++) {
    jitter_b |= strcmp(argv[1], "-j") == 0;
    lit_b |= strcmp(argv[1], "-s") == 0;
    nb |= strcmp(argv[1], "-n") == 0;
    one_ray_a |= strcmp(argv[1], "-1") == 0;
    nb_a |= strcmp(argv[1], "-N") == 0;
    adaptive |= strcmp(argv[1], "-a") == 0;
    if (strcmp(argv[1], "-b") == 0 && argc > 2) budget_ratio = atof(argv[2]), argc--, argv++;
  }
  if (argc < 7 || (argc - 5) % 2) {
    fprintf(stderr, "usage: bench_kernel_ab [-j] [-s] [-n] [-N] [-1] [-a] [-b RATIO] KERNELS_A KERNELS_B FRAMES SIZE FILE.lcv TF "
                    "[FILE.lcv TF ...]\n");
    return 2;
  }
  const int frames = atoi(argv[3]), size = atoi(argv[4]);
  lc_Err err = {0};
  lc_Renderer *r[2] = {NULL, NULL};
  for (int k = 0; k < 2; k++) {
    const lc_RendererConfig cfg = {.kernel_dir = argv[1 + k], .device = getenv("LODCAST_DEVICE")};
    if (!(r[k] = lc_renderer_new(&cfg, &err))) {
      fprintf(stderr, "renderer %c: %s\n", 'A' + k, err.msg);
      return 1;
    }
  }
  if (one_ray_a) lc_renderer_set_packet(r[0], 1);
  double *ms = malloc(sizeof *ms * 3 * (size_t)frames);
  char levels[64] = "L0";
  if (budget_ratio > 0) snprintf(levels, sizeof levels, "hybrid under %g:1", budget_ratio);
  printf("kernel A %s%s, B %s%s%s: %dx%d, orbit of %d frames, %s, %s, step 0.5%s; kernel ms, frames 2..%d\n", argv[1],
         one_ray_a ? " (one ray per work item)" : "", argv[2], jitter_b ? " jittered" : "", lit_b ? " lit" : "", size,
         size, frames, levels, nb_a ? "A nb, B ii" : nb ? "nb" : "ii", adaptive ? ", adaptive" : "", frames);
  for (int f = 5; f + 1 < argc; f += 2) {
    lc_Brick *b = lc_brick_open(argv[f], &err);
    lc_TF tf;
    if (!b || load_tf(argv[f + 1], &tf, &err) != LC_OK) {
      fprintf(stderr, "%s: %s\n", argv[f], err.msg);
      return 1;
    }
    int n = 0;
    for (int i = 0; i < frames; i++) {
      lc_RenderOptions opt = lc_render_defaults();
      opt.width = opt.height = (uint32_t)size;
      opt.tf = &tf;
      opt.camera = orbit(lc_brick_header(b), i, frames);
      opt.sampling = nb ? LC_NB : LC_II;
      opt.adaptive = adaptive;
      lc_Selection sel = {0};
      if (budget_ratio > 0 && select_budgeted(b, &tf, &opt, budget_ratio, &sel, &err) != LC_OK) {
        fprintf(stderr, "%s, frame %d: %s\n", argv[f], i + 1, err.msg);
        return 1;
      }
      opt.levels = sel.levels;
      double t[2];
      for (int k = 0; k < 2; k++) {
        opt.jitter = k == 1 && jitter_b;
        if (nb_a) opt.sampling = k == 0 ? LC_NB : LC_II;
        opt.shading = lc_shading_defaults();
        opt.shading.on = k == 1 && lit_b;
        lc_Image *img = NULL;
        lc_RenderStats st;
        if (lc_render(r[k], b, &opt, &img, &st, &err) != LC_OK) {
          fprintf(stderr, "%s, frame %d, %c: %s\n", argv[f], i + 1, 'A' + k, err.msg);
          return 1;
        }
        t[k] = st.ms_render;
        lc_image_free(img);
      }
      lc_selection_free(&sel);
      if (i == 0) continue;
      ms[n] = t[0], ms[frames + n] = t[1], ms[2 * frames + n] = t[1] / t[0];
      n++;
    }
    double a_min = ms[0], b_min = ms[frames];
    for (int i = 0; i < n; i++) a_min = fmin(a_min, ms[i]), b_min = fmin(b_min, ms[frames + i]);
    printf("%-40s A median %7.1f min %7.1f  B median %7.1f min %7.1f  B/A median %.3f\n", argv[f],
           median(ms, n), a_min, median(ms + frames, n), b_min, median(ms + 2 * frames, n));
    lc_brick_close(b);
  }
  free(ms);
  lc_renderer_free(r[0]);
  lc_renderer_free(r[1]);
  return 0;
}
