/* The CPU reference renderer: the same optical model as the kernels in double
   precision, at full resolution (L0) with trilinear reconstruction, any step,
   one thread per CPU. It is the ground truth for every error figure. With
   preintegrate it integrates each segment between two samples itself
   (lc_tf_preintegrate at the two values), where the kernel interpolates a
   table of such segments. */
#include "lodcast.h"

#include <math.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>

#include "../kernels/lc_shared.h"
#include "brickfile.h"
#include "camera.h"
#include "clock.h"
#include "pool.h"
#include "render.h"
#include "space.h"
#include "tf.h"

struct lc_Reference {
  lc_BrickHeader h;
  void *voxels;                 /* dense L0, x fastest, stored type */
};

lc_Reference *lc_reference_new(lc_Brick *b, lc_Err *err)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  const size_t elem = lc_voxel_size(h->stored_type), B = h->block;
  lc_Reference *ref = calloc(1, sizeof *ref);
  uint8_t *block = malloc((size_t)lc_brick_level_bytes(h, 0));
  lc_BrickReader *rd = lc_brick_reader_new();
  if (ref) ref->voxels = malloc((size_t)h->dims[0] * h->dims[1] * h->dims[2] * elem);
  if (!ref || !block || !rd || !ref->voxels) {
    lc_fail(err, LC_E_NOMEM, "%s: out of memory for the reference volume", lc_brick_path(b));
    goto fail;
  }
  ref->h = *h;
  for (uint32_t i = 0; i < h->nblocks; i++) {
    const lc_BlockMeta *m = lc_brick_block(b, i);
    uint32_t ext[3];
    if (lc_brick_read_level(b, rd, i, 0, block, err) != LC_OK) goto fail;
    lc_brick_block_extent(h, m->pos, ext);
    for (uint32_t z = 0; z < ext[2]; z++)
      for (uint32_t y = 0; y < ext[1]; y++) {
        size_t dst = (((size_t)m->pos[2] * B + z) * h->dims[1] + m->pos[1] * B + y) * h->dims[0] + m->pos[0] * B;
        memcpy((uint8_t *)ref->voxels + dst * elem, block + ((z * B + y) * B) * elem, ext[0] * elem);
      }
  }
  free(block);
  lc_brick_reader_free(rd);
  return ref;
fail:
  free(block);
  lc_brick_reader_free(rd);
  lc_reference_free(ref);
  return NULL;
}

void lc_reference_free(lc_Reference *ref)
{
  if (!ref) return;
  free(ref->voxels);
  free(ref);
}

typedef struct Frame {
  const lc_Reference *ref;
  const lc_RenderOptions *opt;
  lc_CameraBasis cam;
  double step_world, value_scale, value_bias, box[3]; /* box: dims, in voxel units */
  lc_Space space;
  double grad_to_world[9], data_scale; /* lc_gradient_to_world; data units per stored unit */
  lc_Image *img;
  atomic_uint_fast64_t samples, rays_in_volume, rays_capped;
} Frame;

static double voxel_at(const lc_Reference *ref, size_t i)
{
  return ref->h.stored_type == LC_U8 ? ((const uint8_t *)ref->voxels)[i] : ((const uint16_t *)ref->voxels)[i];
}

/* Trilinear between cell centres, clamp-to-edge outside; p in voxels. */
static double trilinear(const lc_Reference *ref, const double p[3])
{
  const uint32_t *d = ref->h.dims;
  size_t i0[3], i1[3];
  double t[3];
  for (int a = 0; a < 3; a++) {
    double q = p[a] - 0.5, hi = d[a] - 1.0;
    q = q < 0 ? 0 : (q > hi ? hi : q);
    double f = floor(q);
    i0[a] = (size_t)f;
    i1[a] = i0[a] + 1 < d[a] ? i0[a] + 1 : i0[a];
    t[a] = q - f;
  }
  double v = 0;
  for (int c = 0; c < 8; c++) {
    size_t x = c & 1 ? i1[0] : i0[0], y = c & 2 ? i1[1] : i0[1], z = c & 4 ? i1[2] : i0[2];
    double w = (c & 1 ? t[0] : 1 - t[0]) * (c & 2 ? t[1] : 1 - t[1]) * (c & 4 ? t[2] : 1 - t[2]);
    if (w != 0) v += w * voxel_at(ref, (z * d[1] + y) * d[0] + x);
  }
  return v;
}

/* The gradient at p (voxels) as the kernel takes it (lc_shared.h): central
   differences of trilinear one voxel apart, stored units per voxel. */
static void gradient_at(const lc_Reference *ref, const double p[3], double g[3])
{
  for (int a = 0; a < 3; a++) {
    double q[3] = {p[0], p[1], p[2]};
    q[a] = p[a] + 1;
    double hi = trilinear(ref, q);
    q[a] = p[a] - 1;
    g[a] = 0.5 * (hi - trilinear(ref, q));
  }
}

/* The kernel's shade() in double: gradient opacity on rgba's uncorrected
   opacity, then the lighting of lc_Shading for a ray along dir (voxel units
   per world unit along a unit world direction, so that g.dir, g the gradient
   per voxel, is the world gradient's dot product with it). Returns the
   opacity corrected for the step. */
static double shade_sample(const Frame *f, const double p[3], const double dir[3], double rgba[4], double steps)
{
  const lc_RenderOptions *opt = f->opt;
  double g[3], len = 0, along = 0;
  gradient_at(f->ref, p, g);
  for (int r = 0; r < 3; r++) {
    const double gw = f->grad_to_world[3 * r] * g[0] + f->grad_to_world[3 * r + 1] * g[1] +
                      f->grad_to_world[3 * r + 2] * g[2];
    len += gw * gw;
    along += g[r] * dir[r];
  }
  len = sqrt(len);
  if (opt->gradient_opacity.on) {
    const double lo = opt->gradient_opacity.lo, hi = opt->gradient_opacity.hi, m = len * f->data_scale;
    rgba[3] *= hi > lo ? fmin(fmax((m - lo) / (hi - lo), 0), 1) : (m >= lo ? 1 : 0);
  }
  if (opt->shading.on) {
    const lc_Shading *s = &opt->shading;
    const int lit = g[0] * g[0] + g[1] * g[1] + g[2] * g[2] >= (double)LC_ZERO_GRADIENT * LC_ZERO_GRADIENT;
    const double ndv = lit ? fmin(fabs(along) / len, 1) : 1, spec = lit ? s->specular * pow(ndv, s->shininess) : 0;
    for (int c = 0; c < 3; c++) rgba[c] = fmin(rgba[c] * (s->ambient + s->diffuse * ndv) + spec, 1);
  }
  return 1.0 - pow(1.0 - rgba[3], steps);
}

/* The straight colour and opacity (corrected for opt->step) of the sample at
   value v, with front the previous sample's value (pre-integrated: the
   segment between them; NAN for a ray's first sample, its own segment).
   Returns the opacity, rgba its colour. */
static double classify(const Frame *f, double front, double v, double rgba[4])
{
  const lc_RenderOptions *opt = f->opt;
  const lc_BrickHeader *h = &f->ref->h;
  if (!opt->preintegrate) {
    lc_tf_eval(opt->tf, v, h->value_min, h->value_max, rgba);
    return 1.0 - pow(1.0 - rgba[3], opt->step);
  }
  lc_tf_preintegrate(opt->tf, h->value_min, h->value_max, isnan(front) ? v : front, v, opt->step, rgba);
  const double a = rgba[3];
  for (int c = 0; c < 3; c++) rgba[c] = a > 0 ? rgba[c] / a : 0;
  rgba[3] = 1.0 - pow(1.0 - a, 1.0 / opt->step); /* per voxel, as a TF's opacity is (for shading) */
  return a;
}

/* Slab test with axis-parallel components handled explicitly; 0 on a miss. */
static int ray_box(const double o[3], const double dir[3], const double box[3], double *t0, double *t1)
{
  double lo = 0, hi = INFINITY;
  for (int a = 0; a < 3; a++) {
    if (fabs(dir[a]) < 1e-300) {
      if (o[a] < 0 || o[a] > box[a]) return 0;
      continue;
    }
    double ta = -o[a] / dir[a], tb = (box[a] - o[a]) / dir[a];
    lo = fmax(lo, fmin(ta, tb));
    hi = fmin(hi, fmax(ta, tb));
  }
  *t0 = lo;
  *t1 = hi;
  return hi > lo;
}

static void render_row(void *ctx, int worker, size_t y)
{
  (void)worker;
  Frame *f = ctx;
  const lc_RenderOptions *opt = f->opt;
  uint64_t samples = 0, in_volume = 0, capped = 0;
  const int gradients = lc_render_needs_gradients(opt);
  for (uint32_t x = 0; x < opt->width; x++) {
    double o[3], dir[3], t0, t1, color[3] = {0, 0, 0}, alpha = 0;
    double world_o[3], world_dir[3];
    lc_camera_ray(&f->cam, opt->width, opt->height, x, (uint32_t)y, world_o, world_dir);
    lc_space_to_cell(&f->space, world_o, o); /* in voxel units, t still world length */
    lc_space_vector_to_cell(&f->space, world_dir, dir);
    const double phase = opt->jitter ? (double)lc_jitter_phase(x, (uint32_t)y) : 0.5;
    if (ray_box(o, dir, f->box, &t0, &t1)) {
      in_volume++;
      double front = NAN;
      for (uint64_t k = 0;; k++) {
        double t = t0 + (k + phase) * f->step_world;
        if (t >= t1) break;
        if (k == LC_MAX_SAMPLES_PER_RAY) { /* the kernel's bound */
          capped++;
          break;
        }
        double p[3];
        for (int a = 0; a < 3; a++) p[a] = o[a] + t * dir[a];
        double v = trilinear(f->ref, p) * f->value_scale + f->value_bias, rgba[4];
        double a = classify(f, front, v, rgba);
        if (gradients && a > 0) a = shade_sample(f, p, dir, rgba, opt->step);
        front = v;
        samples++;
        for (int c = 0; c < 3; c++) color[c] += (1 - alpha) * a * rgba[c];
        alpha += (1 - alpha) * a;
        if (alpha >= opt->ert) break;
      }
    }
    uint8_t *px = f->img->rgba + ((size_t)y * opt->width + x) * 4;
    for (int c = 0; c < 3; c++) {
      double v = color[c] + (1 - alpha) * opt->background[c];
      px[c] = (uint8_t)lround(255.0 * (v < 0 ? 0 : (v > 1 ? 1 : v)));
    }
    px[3] = 255;
  }
  atomic_fetch_add(&f->samples, samples);
  atomic_fetch_add(&f->rays_in_volume, in_volume);
  atomic_fetch_add(&f->rays_capped, capped);
}

int lc_reference_render(lc_Reference *ref, const lc_RenderOptions *opt, lc_Image **out,
                        lc_RenderStats *stats, lc_Err *err)
{
  double t_start = lc_now();
  *out = NULL;
  Frame f = {.ref = ref, .opt = opt};
  const lc_BrickHeader *h = &ref->h;
  int rc = lc_render_check_options(opt, err);
  if (rc == LC_OK) rc = lc_render_check_step(opt, h, err);
  if (rc == LC_OK) rc = lc_camera_basis(&opt->camera, &f.cam, err);
  if (rc != LC_OK) return rc;
  lc_brick_normalise_coeffs(h, &f.value_scale, &f.value_bias);
  lc_gradient_to_world(h, f.grad_to_world);
  f.data_scale = f.value_scale * (h->value_max - h->value_min);
  f.step_world = lc_render_step_world(opt, h);
  for (int a = 0; a < 3; a++) f.box[a] = h->dims[a];
  lc_space_from_header(h, &f.space);
  if (!(f.img = lc_image_new(opt->width, opt->height, err))) return err ? err->code : LC_E_NOMEM;
  lc_Pool *pool = lc_pool_new(lc_cpu_count());
  if (!pool) {
    lc_image_free(f.img);
    return lc_fail(err, LC_E_NOMEM, "cannot start the reference renderer's threads");
  }
  lc_pool_start(pool, render_row, &f, opt->height);
  lc_pool_wait(pool);
  lc_pool_free(pool);
  *out = f.img;
  if (stats) {
    memset(stats, 0, sizeof *stats);
    stats->samples = atomic_load(&f.samples);
    stats->rays_in_volume = atomic_load(&f.rays_in_volume);
    stats->rays_capped = atomic_load(&f.rays_capped);
    stats->blocks_per_level[0] = h->nblocks;
    stats->ms_render = stats->ms_total = 1000.0 * (lc_now() - t_start);
  }
  return LC_OK;
}
