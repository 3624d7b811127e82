#include "lod.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "brickfile.h"
#include "camera.h"
#include "clock.h"
#include "grid.h"
#include "render.h"
#include "space.h"
#include "tf.h"

static const struct {
  const char *name;
  lc_LodPolicy policy;
} policy_names[] = {{"fixed", LC_LOD_FIXED}, {"tf", LC_LOD_TF}, {"view", LC_LOD_VIEW}, {"hybrid", LC_LOD_HYBRID}};

int lc_lod_policy_parse(const char *name, lc_LodPolicy *out)
{
  for (size_t i = 0; i < sizeof policy_names / sizeof policy_names[0]; i++)
    if (strcmp(name, policy_names[i].name) == 0) {
      *out = policy_names[i].policy;
      return 0;
    }
  return -1;
}

const char *lc_lod_policy_name(lc_LodPolicy policy)
{
  for (size_t i = 0; i < sizeof policy_names / sizeof policy_names[0]; i++)
    if (policy_names[i].policy == policy) return policy_names[i].name;
  return "function";
}

/* These give a few-to-one data reduction on the bundled CT (docs/TRADEOFF.md). */
double lc_lod_default_threshold(lc_LodPolicy policy)
{
  switch (policy) {
  case LC_LOD_TF: return 1e-4;
  case LC_LOD_VIEW: return 1.0;
  case LC_LOD_HYBRID: return 1e-3;
  default: return 0.0;
  }
}

/* Eq. 3.7 summed over bins first..last of `bins`. Empty bins add exactly zero, so
   when every voxel lies in first..last this is the sum over all bins, bit for bit. */
static double zeta_over(const uint32_t *hist, uint32_t first, uint32_t last, uint32_t bins, const double *bin_alpha,
                        double mean_alpha)
{
  double total = 0, sum = 0;
  for (uint32_t i = first; i <= last; i++) {
    double d = bin_alpha[i] - mean_alpha;
    total += hist[i];
    sum += d * d * hist[i];
  }
  return total > 0 ? sqrt(sum / total / bins) : 0;
}

double lc_lod_zeta(const uint32_t *hist, uint32_t bins, const double *bin_alpha, double mean_alpha)
{
  return bins ? zeta_over(hist, 0, bins - 1, bins, bin_alpha, mean_alpha) : 0;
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
  lc_Space space;           /* index -> world, for the blocks' places */
  double bin_alpha[LC_MAX_BINS];
  const lc_LodTfPart *part;  /* each block's class and zeta under opt->tf, made before; NULL: computed here */
  size_t elem;
  int needs_view, needs_data; /* what the policy's choice and error read of a block */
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

/* Where the block is and how large its voxels look: centre, distance, in_view, screen_size. */
static void describe_view(const Context *c, const lc_BlockMeta *m, lc_BlockInfo *info)
{
  const lc_BrickHeader *h = lc_brick_header(c->b);
  uint32_t ext[3];
  double cell_lo[3], cell_hi[3], cell_mid[3], lo[3], hi[3], d2 = 0;
  lc_brick_block_extent(h, m->pos, ext);
  for (int a = 0; a < 3; a++) {
    cell_lo[a] = (double)m->pos[a] * h->block;
    cell_hi[a] = cell_lo[a] + ext[a];
    cell_mid[a] = 0.5 * (cell_lo[a] + cell_hi[a]);
  }
  /* world: the block's centre, and the box around it for the frustum test */
  lc_space_to_world(&c->space, cell_mid, info->centre);
  lc_space_box_bounds(&c->space, cell_lo, cell_hi, lo, hi);
  for (int a = 0; a < 3; a++) d2 += (info->centre[a] - c->cam.eye[a]) * (info->centre[a] - c->cam.eye[a]);
  info->distance = sqrt(d2);
  info->in_view = box_in_frustum(c, lo, hi);
  info->screen_size = c->cam.ortho ? c->voxel_diameter * c->pixels_per_radian
                                   : c->voxel_diameter / fmax(info->distance, c->voxel_diameter) * c->pixels_per_radian;
}

/* Block m's class under tf and, when varying, its zeta (else 0). */
static void classify(const lc_BrickHeader *h, const lc_TF *tf, const double *bin_alpha, const lc_BlockMeta *m,
                     const uint32_t *hist, lc_TfClass *tf_class, double *zeta)
{
  double min = lc_brick_normalise(h, m->min), max = lc_brick_normalise(h, m->max), rgba[4];
  *zeta = 0;
  if (lc_tf_transparent_over(tf, h->value_min, h->value_max, min, max)) {
    *tf_class = LC_TF_TRANSPARENT;
  } else if (lc_tf_constant_over(tf, h->value_min, h->value_max, min, max)) {
    *tf_class = LC_TF_HOMOGENEOUS;
  } else {
    lc_tf_eval(tf, lc_brick_normalise(h, m->mean), h->value_min, h->value_max, rgba);
    *tf_class = LC_TF_VARYING;
    /* a block's voxels, so its histogram, lie between the bins of its min and max */
    uint32_t first = lc_hist_bin(m->min, h->stored_min, h->stored_max, h->bins);
    uint32_t last = lc_hist_bin(m->max, h->stored_min, h->stored_max, h->bins);
    *zeta = zeta_over(hist, first, last, h->bins, bin_alpha, rgba[3]);
  }
}

/* What block t holds under the TF: min, max, mean, rms, tf_class, zeta. */
static void describe_data(const Context *c, uint32_t t, const lc_BlockMeta *m, lc_BlockInfo *info)
{
  const lc_BrickHeader *h = lc_brick_header(c->b);
  info->min = lc_brick_normalise(h, m->min);
  info->max = lc_brick_normalise(h, m->max);
  info->mean = lc_brick_normalise(h, m->mean);
  for (int k = 0; k < LC_MAX_LEVELS; k++) info->rms[k] = k < info->levels ? lc_brick_normalise_delta(h, m->rms[k]) : 0;
  if (c->part) {
    info->tf_class = (lc_TfClass)c->part->tf_class[t];
    info->zeta = c->part->zeta[t];
  } else {
    classify(h, c->opt->tf, c->bin_alpha, m, info->hist, &info->tf_class, &info->zeta);
  }
}

/* Block `index` (row-major) is table entry t. Only the halves the policy uses are
   filled (a callback gets both); the rest stay zero, in view and varying. This is
   what keeps a selection near 0.0001 ms per block (make bench-lod). */
static void describe_block(const Context *c, uint32_t index, uint32_t t, lc_BlockInfo *info)
{
  const lc_BrickHeader *h = lc_brick_header(c->b);
  const lc_BlockMeta *m = lc_brick_block(c->b, t);
  memset(info, 0, sizeof *info);
  info->index = index;
  for (int a = 0; a < 3; a++) info->pos[a] = m->pos[a];
  info->hist = lc_brick_histogram(c->b, t);
  info->bins = h->bins;
  info->levels = (int)h->levels;
  info->in_view = 1;
  info->tf_class = LC_TF_VARYING;
  if (c->needs_view) describe_view(c, m, info);
  /* hybrid culls a block out of view whatever its data */
  if (c->needs_data && (info->in_view || c->opt->policy != LC_LOD_HYBRID)) describe_data(c, t, m, info);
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

static uint64_t level_bytes(const Context *c, int k) { return lc_level_cells(lc_brick_header(c->b)->block, k) * c->elem; }

/* The budget fit sees each block only through its error at every level,
   errors[i * levels + k], as level_error gives it. */

/* Error added per byte saved by coarsening from level k to k + 1. */
static double coarsen_score(const Context *c, const double *e, int k)
{
  return (e[k + 1] - e[k]) / ((double)level_bytes(c, k) - (double)level_bytes(c, k + 1));
}

/* The level a refinement of level k goes to: the nearest finer one whose error is
   lower (an equal error buys nothing, but a finer level past it may); -1 when
   no finer level lowers the error, so no byte is spent on the block. */
static int refine_target(const double *e, int k)
{
  for (int j = k - 1; j >= 0; j--)
    if (e[j] < e[k]) return j;
  return -1;
}

/* Error removed per byte spent refining from k to `to`, negated so that the
   heap's smallest score is the best gain. */
static double refine_score(const Context *c, const double *e, int k, int to)
{
  return -(e[k] - e[to]) / ((double)level_bytes(c, to) - (double)level_bytes(c, k));
}

/* Pushes block i's next move from level k, if it has one. */
static void push_move(const Context *c, Heap *heap, const double *errors, uint32_t i, int k, int coarsen)
{
  const int levels = (int)lc_brick_header(c->b)->levels;
  const double *e = errors + (size_t)i * levels;
  if (coarsen) {
    if (k < levels - 1) heap_push(heap, (Move){coarsen_score(c, e, k), i});
    return;
  }
  int to = refine_target(e, k);
  if (to >= 0) heap_push(heap, (Move){refine_score(c, e, k, to), i});
}

/* Moves blocks a level at a time until the selection's bytes are within
   `budget` (coarsening) or, when the options fill the budget, no further
   refinement fits in it. Returns LC_OK even when the all-coarsest selection
   is still over: the caller checks. */
static int fit_budget(const Context *c, const double *errors, uint8_t *levels, uint64_t *bytes, uint64_t budget,
                      lc_Err *err)
{
  const lc_BrickHeader *h = lc_brick_header(c->b);
  int coarsen = *bytes > budget;
  if (!coarsen && c->opt->budget_no_fill) return LC_OK; /* a cap: the policy's choice fits as it is */
  Heap heap = {malloc(sizeof(Move) * (h->nblocks + 1)), 0};
  if (!heap.items) return lc_fail(err, LC_E_NOMEM, "out of memory fitting the budget");
  for (uint32_t i = 0; i < h->nblocks; i++)
    if (levels[i] != LC_LEVEL_CULLED) push_move(c, &heap, errors, i, levels[i], coarsen);
  while (heap.count > 0 && (coarsen ? *bytes > budget : 1)) {
    Move m = heap_pop(&heap);
    int k = levels[m.block], to = coarsen ? k + 1 : refine_target(errors + (size_t)m.block * h->levels, k);
    uint64_t before = level_bytes(c, k), after = level_bytes(c, to);
    if (!coarsen && *bytes - before + after > budget) continue; /* does not fit: try smaller gains */
    levels[m.block] = (uint8_t)to;
    *bytes = *bytes - before + after;
    push_move(c, &heap, errors, m.block, to, coarsen);
  }
  free(heap.items);
  return LC_OK;
}

/* The atlas bytes of a selection of `bytes` with `culled` blocks: the renderer
   allocates whole L0 slots (lc_atlas_slots_for: the bricks pack exactly) and
   keeps each culled block's coarsest level there as II's stand-in. */
static uint64_t atlas_bytes_of(const Context *c, uint64_t bytes, uint32_t culled)
{
  const uint64_t slot = level_bytes(c, 0);
  const uint64_t voxels = bytes + (uint64_t)culled * level_bytes(c, (int)lc_brick_header(c->b)->levels - 1);
  return (voxels + slot - 1) / slot * slot;
}

/* Fits the selection so that its atlas (atlas_bytes_of) is within `budget`
   bytes: the brick bytes may take the budget's whole slots less the culled
   blocks' stand-ins. LC_E_RANGE naming both sizes when even the coarsest
   selection's atlas is larger. */
static int fit_atlas_budget(const Context *c, const double *errors, uint8_t *levels, uint64_t *bytes,
                            uint64_t budget, lc_Err *err)
{
  const lc_BrickHeader *h = lc_brick_header(c->b);
  uint32_t culled = 0;
  for (uint32_t i = 0; i < h->nblocks; i++) culled += levels[i] == LC_LEVEL_CULLED;
  const uint64_t whole = budget / level_bytes(c, 0) * level_bytes(c, 0);
  const uint64_t stand_ins = (uint64_t)culled * level_bytes(c, (int)h->levels - 1);
  int rc = fit_budget(c, errors, levels, bytes, whole > stand_ins ? whole - stand_ins : 0, err);
  if (rc != LC_OK) return rc;
  const uint64_t atlas = atlas_bytes_of(c, *bytes, culled);
  if (atlas > budget)
    return lc_fail(err, LC_E_RANGE,
                   "budget %.3f MB (%llu bytes) is below the coarsest selection's atlas, %.3f MB (%llu bytes: "
                   "%llu bytes of bricks in slots of %llu)",
                   budget / 1048576.0, (unsigned long long)budget, atlas / 1048576.0, (unsigned long long)atlas,
                   (unsigned long long)(*bytes + stand_ins), (unsigned long long)level_bytes(c, 0));
  return LC_OK;
}

/* Bins are the same for every block: the TF opacity at their centres once. */
static void bin_alphas(const lc_BrickHeader *h, const lc_TF *tf, double *bin_alpha)
{
  double width = ((double)h->stored_max - h->stored_min + 1) / h->bins;
  for (uint32_t i = 0; i < h->bins; i++) {
    double rgba[4], centre = h->stored_min + (i + 0.5) * width - 0.5;
    lc_tf_eval(tf, lc_brick_normalise(h, centre), h->value_min, h->value_max, rgba);
    bin_alpha[i] = rgba[3];
  }
}

void lc_lod_tf_part(const lc_Brick *b, const lc_TF *tf, lc_LodTfPart *part)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  double bin_alpha[LC_MAX_BINS];
  bin_alphas(h, tf, bin_alpha);
  for (uint32_t t = 0; t < h->nblocks; t++) {
    lc_TfClass tf_class;
    classify(h, tf, bin_alpha, lc_brick_block(b, t), lc_brick_histogram(b, t), &tf_class, &part->zeta[t]);
    part->tf_class[t] = (uint8_t)tf_class;
  }
}

int lc_lod_check_options(const lc_Brick *b, const lc_LodOptions *opt, lc_Err *err)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  if (!opt->tf) return lc_fail(err, LC_E_USAGE, "level-of-detail selection needs a transfer function");
  if (opt->width < 1 || opt->height < 1) return lc_fail(err, LC_E_USAGE, "selection needs the image size");
  if (opt->policy == LC_LOD_FIXED && (opt->level < 0 || (uint32_t)opt->level >= h->levels))
    return lc_fail(err, LC_E_RANGE, "fixed level %d is outside 0..%u", opt->level, h->levels - 1);
  if (!(opt->threshold >= 0) || !isfinite(opt->threshold))
    return lc_fail(err, LC_E_USAGE, "threshold must be a finite number >= 0, got %g", opt->threshold);
  if (!isfinite(opt->budget_mb))
    return lc_fail(err, LC_E_USAGE, "budget_mb must be a finite number (<= 0 for none), got %g", opt->budget_mb);
  if (opt->policy == LC_LOD_CALLBACK && !opt->callback) return lc_fail(err, LC_E_USAGE, "no policy function");
  return lc_camera_check(&opt->camera, err);
}

static int setup_context(Context *c, const lc_Brick *b, const lc_LodOptions *opt, lc_Err *err)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  memset(c, 0, sizeof *c);
  c->b = b;
  c->opt = opt;
  c->elem = lc_voxel_size(h->stored_type);
  int rc = lc_lod_check_options(b, opt, err);
  if (rc != LC_OK) return rc;
  c->needs_view = opt->policy == LC_LOD_VIEW || opt->policy == LC_LOD_HYBRID || opt->policy == LC_LOD_CALLBACK;
  /* a fixed level needs nothing, unless a budget fit weighs it by the data error */
  c->needs_data = opt->policy != LC_LOD_VIEW && (opt->policy != LC_LOD_FIXED || opt->budget_mb > 0);
  if ((rc = lc_camera_basis(&opt->camera, &c->cam, err)) != LC_OK) return rc;
  frustum_planes(c);
  lc_space_from_header(h, &c->space);
  c->voxel_diameter = sqrt(h->spacing[0] * h->spacing[0] + h->spacing[1] * h->spacing[1] + h->spacing[2] * h->spacing[2]);
  c->pixels_per_radian = c->cam.ortho ? opt->height / (2 * c->cam.half_height) : opt->height / (2 * c->cam.tan_half_fov);
  bin_alphas(h, opt->tf, c->bin_alpha);
  return LC_OK;
}

int lc_lod_select(const lc_Brick *b, const lc_LodOptions *opt, lc_Selection *out, lc_Err *err)
{
  return lc_lod_select_part(b, opt, NULL, out, err);
}

int lc_lod_select_part(const lc_Brick *b, const lc_LodOptions *opt, const lc_LodTfPart *part, lc_Selection *out,
                       lc_Err *err)
{
  double t0 = lc_now();
  const lc_BrickHeader *h = lc_brick_header(b);
  memset(out, 0, sizeof *out);
  Context c;
  int rc = setup_context(&c, b, opt, err);
  if (rc != LC_OK) return rc;
  c.part = opt->policy == LC_LOD_CALLBACK ? NULL : part;
  const int budgeted = opt->budget_mb > 0;
  uint8_t *levels = malloc(h->nblocks);
  double *errors = budgeted ? malloc(sizeof *errors * h->nblocks * h->levels) : NULL;
  if (!levels || (budgeted && !errors)) {
    rc = lc_fail(err, LC_E_NOMEM, "out of memory selecting %u blocks", h->nblocks);
    goto done;
  }
  /* A callback sees the blocks in row-major order; built-in policies walk the
     table in file (Z-) order, so the metadata is read sequentially. */
  const int row_major = opt->policy == LC_LOD_CALLBACK;
  uint64_t bytes = 0;
  for (uint32_t n = 0; n < h->nblocks; n++) {
    uint32_t t = row_major ? lc_brick_entry_of(b, n) : n, i = n;
    if (!row_major) {
      const uint32_t *p = lc_brick_block(b, t)->pos;
      i = p[0] + h->grid[0] * (p[1] + h->grid[1] * p[2]);
    }
    lc_BlockInfo info;
    int level;
    describe_block(&c, i, t, &info);
    if ((rc = choose_level(&c, &info, &level, err)) != LC_OK) break;
    if (level < -1 || level >= (int)h->levels) {
      rc = lc_fail(err, LC_E_RANGE, "block %u: level %d is outside 0..%u (or -1 to cull)", i, level, h->levels - 1);
      break;
    }
    levels[i] = level < 0 ? (uint8_t)LC_LEVEL_CULLED : (uint8_t)level;
    if (level >= 0) bytes += level_bytes(&c, level);
    if (budgeted)
      for (int k = 0; k < (int)h->levels; k++) errors[(size_t)i * h->levels + k] = level_error(&c, &info, k);
  }
  if (rc == LC_OK && budgeted) {
    double budget = opt->budget_mb * 1048576.0; /* a budget past 2^64 bytes is no limit */
    rc = fit_atlas_budget(&c, errors, levels, &bytes, budget < 18446744073709551616.0 ? (uint64_t)budget : UINT64_MAX, err);
  }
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
  free(errors);
  return rc;
}
