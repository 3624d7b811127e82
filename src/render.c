#include "render.h"

#include <math.h>
#include <string.h>

#include "space.h"

lc_RenderOptions lc_render_defaults(void)
{
  return (lc_RenderOptions){.width = 512, .height = 512, .tf_size = 0, .step = 0.5,
                            .sampling = LC_II, .ert = 0.99};
}

lc_Shading lc_shading_defaults(void)
{
  return (lc_Shading){.on = 1, .ambient = 0.1, .diffuse = 0.7, .specular = 0.2, .shininess = 10};
}

int lc_render_needs_gradients(const lc_RenderOptions *opt)
{
  return opt->shading.on || opt->gradient_opacity.on;
}

/* One function maps gradients for the kernel and the reference alike: G is
   the transposed inverse of the index -> world linear part (space.c: the
   header's affine, diag(spacing) for a file without orientation). */
void lc_gradient_to_world(const lc_BrickHeader *h, double g[9])
{
  double lin[3][3], inv[3][3];
  lc_space_linear(h, lin, inv);
  for (int r = 0; r < 3; r++)
    for (int c = 0; c < 3; c++) g[3 * r + c] = inv[c][r];
}

static int check_shading(const lc_RenderOptions *opt, lc_Err *err)
{
  const lc_Shading *s = &opt->shading;
  const double k[3] = {s->ambient, s->diffuse, s->specular};
  static const char *const names[3] = {"ambient", "diffuse", "specular"};
  for (int i = 0; i < 3 && s->on; i++)
    if (!(k[i] >= 0 && k[i] <= 1)) return lc_fail(err, LC_E_USAGE, "shading %s %g is outside 0..1", names[i], k[i]);
  if (s->on && !(s->shininess >= 0 && s->shininess <= 128))
    return lc_fail(err, LC_E_USAGE, "shading shininess %g is outside 0..128", s->shininess);
  const lc_GradientOpacity *g = &opt->gradient_opacity;
  if (g->on && !(g->lo >= 0 && g->hi >= g->lo && isfinite(g->hi)))
    return lc_fail(err, LC_E_USAGE, "gradient opacity {%g, %g} must have 0 <= lo <= hi (data units per mm)", g->lo,
                   g->hi);
  return LC_OK;
}

int lc_render_check_options(const lc_RenderOptions *opt, lc_Err *err)
{
  if (opt->width < 1 || opt->height < 1 || opt->width > LC_MAX_IMAGE_SIDE || opt->height > LC_MAX_IMAGE_SIDE)
    return lc_fail(err, LC_E_USAGE, "image size %ux%u is outside 1x1..%ux%u", opt->width, opt->height,
                   LC_MAX_IMAGE_SIDE, LC_MAX_IMAGE_SIDE);
  if (!(opt->step >= 1e-3 && opt->step <= 1e3))
    return lc_fail(err, LC_E_USAGE, "step %g is outside 0.001..1000 voxels", opt->step);
  if (!(opt->ert > 0 && opt->ert <= 1))
    return lc_fail(err, LC_E_USAGE, "early termination threshold %g is outside (0, 1]", opt->ert);
  if (!opt->tf) return lc_fail(err, LC_E_USAGE, "no transfer function");
  if (opt->tf_size == 1 || opt->tf_size > LC_TF_MAX_SIZE)
    return lc_fail(err, LC_E_USAGE, "transfer function table size %u is outside 2..%u (or 0: sized for the TF)",
                   opt->tf_size, LC_TF_MAX_SIZE);
  if (opt->sampling != LC_NB && opt->sampling != LC_II) return lc_fail(err, LC_E_USAGE, "unknown sampling");
  if (opt->mode != LC_COMPLETE && opt->mode != LC_PROGRESSIVE) return lc_fail(err, LC_E_USAGE, "unknown mode");
  for (int c = 0; c < 3; c++)
    if (!(opt->background[c] >= 0 && opt->background[c] <= 1))
      return lc_fail(err, LC_E_USAGE, "background components must be in [0, 1]");
  return check_shading(opt, err);
}

int lc_render_levels(const lc_RenderOptions *opt, const lc_Brick *b, uint8_t *levels, uint8_t *culled,
                     uint32_t *per_level, uint32_t *nculled, lc_Err *err)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  const uint8_t coarsest = (uint8_t)(h->levels - 1);
  if (!opt->levels && (opt->level < 0 || (uint32_t)opt->level >= h->levels))
    return lc_fail(err, LC_E_RANGE, "block 0: level %d is outside 0..%u", opt->level, h->levels - 1);
  memset(per_level, 0, sizeof *per_level * LC_MAX_LEVELS);
  *nculled = 0;
  for (uint32_t i = 0; i < h->nblocks; i++) {
    uint8_t l = opt->levels ? opt->levels[i] : (uint8_t)opt->level;
    culled[i] = l == LC_LEVEL_CULLED;
    if (culled[i]) {
      levels[i] = coarsest;
      ++*nculled;
      continue;
    }
    if (l > coarsest) return lc_fail(err, LC_E_RANGE, "block %u: level %d is outside 0..%u", i, l, h->levels - 1);
    levels[i] = l;
    per_level[l]++;
  }
  return LC_OK;
}

double lc_render_step_world(const lc_RenderOptions *opt, const lc_BrickHeader *h)
{
  double s = fmin(h->spacing[0], fmin(h->spacing[1], h->spacing[2]));
  return opt->step * s;
}

int lc_render_check_step(const lc_RenderOptions *opt, const lc_BrickHeader *h, lc_Err *err)
{
  double diagonal = 0; /* in voxels of the smallest spacing, the step's unit */
  const double voxel = lc_render_step_world(opt, h) / opt->step;
  for (int a = 0; a < 3; a++) diagonal += pow(h->dims[a] * h->spacing[a] / voxel, 2);
  diagonal = sqrt(diagonal);
  if (opt->step > diagonal)
    return lc_fail(err, LC_E_USAGE, "step %g voxels is longer than the volume's diagonal (%.4g voxels of the "
                   "smallest spacing)", opt->step, diagonal);
  return LC_OK;
}

uint32_t lc_render_tf_size(const lc_RenderOptions *opt, const lc_BrickHeader *h)
{
  if (opt->tf_size) return opt->tf_size;
  /* The narrowest gap between two of the TF's points, normalised; 0 for a step.
     Entries hold opacity corrected for the step, which is not linear between
     two points, so even a gap of one stored value needs several. */
  const lc_TF *tf = opt->tf;
  const double unit = tf->raw_units ? (h->value_max > h->value_min ? h->value_max - h->value_min : 1.0) : 1.0;
  double gap = 1.0;
  for (int i = 1; i < tf->npoints; i++) gap = fmin(gap, (tf->value[i] - tf->value[i - 1]) / unit);
  const double wanted = gap > 0 ? ceil(8.0 / gap) + 1 : LC_TF_MAX_SIZE;
  return (uint32_t)fmin(LC_TF_MAX_SIZE, fmax(LC_TF_DEFAULT_SIZE, wanted));
}
