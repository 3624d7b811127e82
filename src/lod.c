#include "lod.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "progress.h"

int lc_lod_policy_parse(const char *name, lc_LodPolicy *out)
{
  static const struct { const char *name; lc_LodPolicy policy; } names[] = {
    {"fixed", LC_LOD_FIXED}, {"tf", LC_LOD_TF}, {"view", LC_LOD_VIEW}, {"hybrid", LC_LOD_HYBRID}};
  for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
    if (strcmp(name, names[i].name) == 0) {
      *out = names[i].policy;
      return 0;
    }
  return -1;
}

double lc_lod_zeta(const uint32_t *hist, uint32_t bins, const double *bin_alpha, double mean_alpha)
{
  double total = 0, sum = 0;
  for (uint32_t i = 0; i < bins; i++) total += hist[i];
  if (total <= 0) return 0;
  for (uint32_t i = 0; i < bins; i++) {
    double d = bin_alpha[i] - mean_alpha;
    sum += d * d * (hist[i] / total);
  }
  return sqrt(sum / bins);
}

void lc_selection_free(lc_Selection *s)
{
  free(s->levels);
  s->levels = NULL;
}

/* Everything a selection needs that does not change from block to block. */
typedef struct Context {
  const lc_Brick *b;
  const lc_LodOptions *opt;
  lc_CameraBasis cam;
  double planes[5][4];      /* frustum: inside when n . p + d >= 0 */
  double pixels_per_radian; /* perspective: H / (2 tan(fov / 2)); ortho: pixels per mm */
  double voxel_diameter;    /* world size of an L0 voxel's bounding sphere */
  double range;             /* stored units of the volume's value range */
  double bin_alpha[LC_MAX_BINS];
  size_t elem;
} Context;

static void set_plane(double p[4], const double n[3], const double eye[3], double offset)
{
  p[0] = n[0], p[1] = n[1], p[2] = n[2];
  p[3] = offset - (n[0] * eye[0] + n[1] * eye[1] + n[2] * eye[2]);
}

static void frustum_planes(Context *c)
{
  const lc_CameraBasis *k = &c->cam;
  double aspect = (double)c->opt->width / c->opt->height, n[3];
  set_plane(c->planes[0], k->f, k->eye, 0); /* in front of the eye */
  for (int side = 0; side < 4; side++) {
    const double *axis = side < 2 ? k->r : k->u;
    double sign = side % 2 ? 1 : -1, extent = side < 2 ? aspect : 1;
    if (k->ortho) {
      for (int a = 0; a < 3; a++) n[a] = sign * axis[a];
      set_plane(c->planes[side + 1], n, k->eye, k->half_height * extent);
    } else {
      for (int a = 0; a < 3; a++) n[a] = k->tan_half_fov * extent * k->f[a] + sign * axis[a];
      set_plane(c->planes[side + 1], n, k->eye, 0);
    }
  }
}

static int box_in_frustum(const Context *c, const double lo[3], const double hi[3])
{
  for (int p = 0; p < 5; p++) {
    const double *pl = c->planes[p];
    double best = pl[3];
    for (int a = 0; a < 3; a++) best += pl[a] * (pl[a] > 0 ? hi[a] : lo[a]);
    if (best < 0) return 0;
  }
  return 1;
}

static double normalised(const Context *c, double stored)
{
  return c->range > 0 ? (stored - c->b->h.stored_min) / c->range : 0.0;
}

static void describe_block(const Context *c, uint32_t index, lc_BlockInfo *info)
{
  const lc_BrickHeader *h = &c->b->h;
  const uint32_t t = c->b->index_of[index];
  const lc_BlockMeta *m = &c->b->blocks[t];
  uint32_t ext[3];
  double lo[3], hi[3], d2 = 0;
  lc_brick_block_extent(h, m->pos, ext);
  info->index = index;
  for (int a = 0; a < 3; a++) {
    info->pos[a] = m->pos[a];
    lo[a] = (double)m->pos[a] * h->block * h->spacing[a];
    hi[a] = lo[a] + ext[a] * h->spacing[a];
    info->centre[a] = 0.5 * (lo[a] + hi[a]);
    d2 += (info->centre[a] - c->cam.eye[a]) * (info->centre[a] - c->cam.eye[a]);
  }
  info->distance = sqrt(d2);
  info->in_view = box_in_frustum(c, lo, hi);
  info->screen_size = c->cam.ortho ? c->voxel_diameter * c->pixels_per_radian
                                   : c->voxel_diameter / fmax(info->distance, c->voxel_diameter) * c->pixels_per_radian;
  info->min = normalised(c, m->min);
  info->max = normalised(c, m->max);
  info->mean = normalised(c, m->mean);
  info->hist = c->b->hist + (size_t)t * h->bins;
  info->bins = h->bins;
  info->levels = (int)h->levels;
  for (int k = 0; k < LC_MAX_LEVELS; k++) info->rms[k] = k < info->levels && c->range > 0 ? m->rms[k] / c->range : 0;
  const lc_TF *tf = c->opt->tf;
  if (lc_tf_transparent_over(tf, h->value_min, h->value_max, info->min, info->max)) {
    info->tf_class = LC_TF_TRANSPARENT;
    info->zeta = 0;
  } else if (lc_tf_constant_over(tf, h->value_min, h->value_max, info->min, info->max)) {
    info->tf_class = LC_TF_HOMOGENEOUS;
    info->zeta = 0;
  } else {
    double rgba[4];
    lc_tf_eval(tf, info->mean, h->value_min, h->value_max, rgba);
    info->tf_class = LC_TF_VARYING;
    info->zeta = lc_lod_zeta(info->hist, h->bins, c->bin_alpha, rgba[3]);
  }
}

/* The error a policy attaches to showing the block at level k. */
static double level_error(const Context *c, const lc_BlockInfo *info, int k)
{
  double data = info->zeta * info->rms[k], pixels = info->screen_size * (double)(1 << k);
  switch (c->opt->policy) {
  case LC_LOD_VIEW: return pixels;
  case LC_LOD_HYBRID: return data * pixels;
  default: return data;
  }
}

/* The policy's own choice for one block: a level or -1 to cull. */
static int choose_level(const Context *c, const lc_BlockInfo *info, int *level, lc_Err *err)
{
  const lc_LodOptions *o = c->opt;
  const int coarsest = info->levels - 1;
  if (o->policy == LC_LOD_CALLBACK) return o->callback(o->callback_ctx, info, level, err);
  if (o->policy == LC_LOD_FIXED) {
    *level = o->level;
    return LC_OK;
  }
  int tf_driven = o->policy != LC_LOD_VIEW, view_driven = o->policy != LC_LOD_TF;
  if ((tf_driven && info->tf_class == LC_TF_TRANSPARENT) || (view_driven && !info->in_view)) {
    *level = -1;
    return LC_OK;
  }
  if (tf_driven && info->tf_class == LC_TF_HOMOGENEOUS) {
    *level = coarsest;
    return LC_OK;
  }
  int k = coarsest;
  while (k > 0 && level_error(c, info, k) > o->threshold) k--;
  *level = k;
  return LC_OK;
}

/* ---- fitting to the budget: a binary heap of one-level moves by error per byte ---- */

typedef struct Move {
  double score;   /* coarsening: error added per byte saved (smallest first);
                     refining: error removed per byte spent, negated (so smallest first too) */
  uint32_t block;
} Move;

typedef struct Heap {
  Move *items;
  size_t count;
} Heap;

static void heap_push(Heap *h, Move m)
{
  size_t i = h->count++;
  while (i > 0 && h->items[(i - 1) / 2].score > m.score) {
    h->items[i] = h->items[(i - 1) / 2];
    i = (i - 1) / 2;
  }
  h->items[i] = m;
}

static Move heap_pop(Heap *h)
{
  Move top = h->items[0], last = h->items[--h->count];
  size_t i = 0;
  for (;;) {
    size_t child = 2 * i + 1;
    if (child >= h->count) break;
    if (child + 1 < h->count && h->items[child + 1].score < h->items[child].score) child++;
    if (h->items[child].score >= last.score) break;
    h->items[i] = h->items[child];
    i = child;
  }
  if (h->count > 0) h->items[i] = last;
  return top;
}

static uint64_t level_bytes(const Context *c, int k) { return lc_level_cells(c->b->h.block, k) * c->elem; }

static double move_score(const Context *c, const lc_BlockInfo *info, int from, int to)
{
  double de = level_error(c, info, to) - level_error(c, info, from);
  double db = (double)level_bytes(c, from) - (double)level_bytes(c, to);
  return to > from ? de / db : de / (-db); /* refining: de < 0, db < 0: -(gain per byte) */
}

static int fit_budget(const Context *c, const lc_BlockInfo *infos, uint8_t *levels, uint64_t *bytes,
                      uint64_t budget, lc_Err *err)
{
  const lc_BrickHeader *h = &c->b->h;
  const int coarsest = (int)h->levels - 1;
  Heap heap = {malloc(sizeof(Move) * (h->nblocks + 1)), 0};
  if (!heap.items) return lc_fail(err, LC_E_NOMEM, "out of memory fitting the budget");
  int coarsen = *bytes > budget;
  for (uint32_t i = 0; i < h->nblocks; i++) {
    int k = levels[i];
    if (k == (int)LC_LEVEL_CULLED || (coarsen ? k == coarsest : k == 0)) continue;
    heap_push(&heap, (Move){move_score(c, &infos[i], k, coarsen ? k + 1 : k - 1), i});
  }
  while (heap.count > 0 && (coarsen ? *bytes > budget : 1)) {
    Move m = heap_pop(&heap);
    int k = levels[m.block], to = coarsen ? k + 1 : k - 1;
    uint64_t before = level_bytes(c, k), after = level_bytes(c, to);
    if (!coarsen && *bytes - before + after > budget) continue; /* does not fit: try smaller gains */
    levels[m.block] = (uint8_t)to;
    *bytes = *bytes - before + after;
    if (coarsen ? to < coarsest : to > 0)
      heap_push(&heap, (Move){move_score(c, &infos[m.block], to, coarsen ? to + 1 : to - 1), m.block});
  }
  free(heap.items);
  if (*bytes > budget)
    return lc_fail(err, LC_E_RANGE, "budget %.3f MB is below the coarsest selection, %.3f MB",
                   budget / 1048576.0, *bytes / 1048576.0);
  return LC_OK;
}

static int setup_context(Context *c, const lc_Brick *b, const lc_LodOptions *opt, lc_Err *err)
{
  const lc_BrickHeader *h = &b->h;
  memset(c, 0, sizeof *c);
  c->b = b;
  c->opt = opt;
  c->elem = lc_voxel_size(h->stored_type);
  c->range = (double)h->stored_max - h->stored_min;
  if (!opt->tf) return lc_fail(err, LC_E_USAGE, "level-of-detail selection needs a transfer function");
  if (opt->width < 1 || opt->height < 1) return lc_fail(err, LC_E_USAGE, "selection needs the image size");
  if (opt->policy == LC_LOD_FIXED && (opt->level < 0 || (uint32_t)opt->level >= h->levels))
    return lc_fail(err, LC_E_RANGE, "fixed level %d is outside 0..%u", opt->level, h->levels - 1);
  if (!(opt->threshold >= 0) || !isfinite(opt->threshold))
    return lc_fail(err, LC_E_USAGE, "threshold must be a finite number >= 0, got %g", opt->threshold);
  if (opt->policy == LC_LOD_CALLBACK && !opt->callback) return lc_fail(err, LC_E_USAGE, "no policy function");
  int rc = lc_camera_basis(&opt->camera, &c->cam, err);
  if (rc != LC_OK) return rc;
  frustum_planes(c);
  c->voxel_diameter = sqrt(h->spacing[0] * h->spacing[0] + h->spacing[1] * h->spacing[1] + h->spacing[2] * h->spacing[2]);
  c->pixels_per_radian = c->cam.ortho ? opt->height / (2 * c->cam.half_height) : opt->height / (2 * c->cam.tan_half_fov);
  /* Bins are the same for every block: the TF opacity at their centres once. */
  double width = ((double)h->stored_max - h->stored_min + 1) / h->bins;
  for (uint32_t i = 0; i < h->bins; i++) {
    double rgba[4], centre = h->stored_min + (i + 0.5) * width - 0.5;
    lc_tf_eval(opt->tf, normalised(c, centre), h->value_min, h->value_max, rgba);
    c->bin_alpha[i] = rgba[3];
  }
  return LC_OK;
}

int lc_lod_select(const lc_Brick *b, const lc_LodOptions *opt, lc_Selection *out, lc_Err *err)
{
  double t0 = lc_now();
  const lc_BrickHeader *h = &b->h;
  memset(out, 0, sizeof *out);
  Context c;
  int rc = setup_context(&c, b, opt, err);
  if (rc != LC_OK) return rc;
  uint8_t *levels = malloc(h->nblocks);
  lc_BlockInfo *infos = malloc(sizeof *infos * h->nblocks);
  if (!levels || !infos) {
    rc = lc_fail(err, LC_E_NOMEM, "out of memory selecting %u blocks", h->nblocks);
    goto done;
  }
  uint64_t bytes = 0;
  for (uint32_t i = 0; i < h->nblocks && rc == LC_OK; i++) {
    int level;
    describe_block(&c, i, &infos[i]);
    if ((rc = choose_level(&c, &infos[i], &level, err)) != LC_OK) break;
    if (level < -1 || level >= (int)h->levels) {
      rc = lc_fail(err, LC_E_RANGE, "block %u: level %d is outside 0..%u (or -1 to cull)", i, level, h->levels - 1);
      break;
    }
    levels[i] = level < 0 ? (uint8_t)LC_LEVEL_CULLED : (uint8_t)level;
    if (level >= 0) bytes += level_bytes(&c, level);
  }
  if (rc == LC_OK && opt->budget_mb > 0)
    rc = fit_budget(&c, infos, levels, &bytes, (uint64_t)(opt->budget_mb * 1048576.0), err);
  if (rc != LC_OK) goto done;
  out->levels = levels;
  levels = NULL;
  out->nblocks = h->nblocks;
  out->bytes = bytes;
  out->full_bytes = (uint64_t)h->nblocks * level_bytes(&c, 0);
  for (uint32_t i = 0; i < h->nblocks; i++) {
    if (out->levels[i] == LC_LEVEL_CULLED) out->culled++;
    else out->blocks_per_level[out->levels[i]]++;
  }
  out->data_reduction = bytes ? (double)out->full_bytes / (double)bytes : INFINITY;
  out->ms = 1000.0 * (lc_now() - t0);
done:
  free(levels);
  free(infos);
  return rc;
}
