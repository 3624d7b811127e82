/* A cache of level-of-detail selections: an unchanged frame, or a frame whose
   changes the policy does not read (a new camera under the tf policy), gets
   the selection made before instead of walking every block again; a new
   camera under the hybrid policy gets a new selection, but the blocks' TF
   classes and zetas of the last TF. Inputs are compared bit for bit, so any
   change of what a policy reads makes a new selection. */
#include <stdlib.h>
#include <string.h>

#include "brickfile.h"
#include "clock.h"
#include "lod.h"
#include "tf.h"

/* What a selection was made from: only the inputs its policy reads. */
typedef struct Key {
  uint64_t brick;
  lc_LodPolicy policy;
  double threshold, budget_mb;
  int budget_no_fill;
  int level;
  int reads_tf, reads_view;
  lc_TF tf;                  /* when reads_tf */
  lc_Camera camera;          /* when reads_view, and width and height */
  uint32_t width, height;
} Key;

typedef struct Entry {
  Key key;
  lc_Selection sel;          /* its levels are the entry's own; NULL: an empty entry */
  uint64_t used;             /* the look-up that last used it */
} Entry;

struct lc_LodCache {
  Entry entries[LC_LOD_CACHE_ENTRIES];
  uint64_t clock;
  /* each block's class and zeta under part_tf in brick part_brick (0: none):
     a new camera under the hybrid policy needs a new selection, not these */
  uint64_t part_brick;
  lc_TF part_tf;
  lc_LodTfPart part;
};

lc_LodCache *lc_lod_cache_new(void) { return calloc(1, sizeof(lc_LodCache)); }

static void free_part(lc_LodCache *c)
{
  free(c->part.tf_class);
  free(c->part.zeta);
  c->part = (lc_LodTfPart){NULL, NULL};
  c->part_brick = 0;
}

void lc_lod_cache_free(lc_LodCache *c)
{
  if (!c) return;
  for (int i = 0; i < LC_LOD_CACHE_ENTRIES; i++) lc_selection_free(&c->entries[i].sel);
  free_part(c);
  free(c);
}

/* The TF part for b and tf, made when either changed; NULL when out of memory. */
static const lc_LodTfPart *tf_part(lc_LodCache *c, const lc_Brick *b, const lc_TF *tf)
{
  if (c->part_brick == lc_brick_id(b) && lc_tf_same(&c->part_tf, tf)) return &c->part;
  free_part(c);
  uint32_t n = lc_brick_header(b)->nblocks;
  c->part.tf_class = malloc(n ? n : 1);
  c->part.zeta = malloc(sizeof *c->part.zeta * (n ? n : 1));
  if (!c->part.tf_class || !c->part.zeta) {
    free_part(c);
    return NULL;
  }
  lc_lod_tf_part(b, tf, &c->part);
  c->part_brick = lc_brick_id(b);
  c->part_tf = *tf;
  return &c->part;
}

static Key key_of(const lc_Brick *b, const lc_LodOptions *o)
{
  Key k = {.brick = lc_brick_id(b), .policy = o->policy, .threshold = o->threshold, .budget_mb = o->budget_mb,
           .budget_no_fill = o->budget_no_fill, .level = o->level};
  /* as lod.c reads them: a fixed level reads the data error only to fit a budget */
  k.reads_tf = o->policy == LC_LOD_TF || o->policy == LC_LOD_HYBRID || (o->policy == LC_LOD_FIXED && o->budget_mb > 0);
  k.reads_view = o->policy == LC_LOD_VIEW || o->policy == LC_LOD_HYBRID;
  if (k.reads_tf) k.tf = *o->tf;
  if (k.reads_view) {
    k.camera = o->camera;
    k.width = o->width;
    k.height = o->height;
  }
  return k;
}

static int same(const void *a, const void *b, size_t n) { return memcmp(a, b, n) == 0; }

/* Bit for bit, field by field: struct padding holds anything. */
static int same_camera(const lc_Camera *a, const lc_Camera *b)
{
  return a->ortho == b->ortho && same(a->eye, b->eye, sizeof a->eye) && same(a->target, b->target, sizeof a->target) &&
         same(a->up, b->up, sizeof a->up) && same(&a->fov, &b->fov, sizeof a->fov) &&
         same(&a->ortho_height, &b->ortho_height, sizeof a->ortho_height);
}

static int same_key(const Key *a, const Key *b)
{
  return a->brick == b->brick && a->policy == b->policy && same(&a->threshold, &b->threshold, sizeof a->threshold) &&
         same(&a->budget_mb, &b->budget_mb, sizeof a->budget_mb) && a->budget_no_fill == b->budget_no_fill &&
         a->level == b->level &&
         a->reads_tf == b->reads_tf && a->reads_view == b->reads_view && (!a->reads_tf || lc_tf_same(&a->tf, &b->tf)) &&
         (!a->reads_view || (same_camera(&a->camera, &b->camera) && a->width == b->width && a->height == b->height));
}

/* A copy of s with levels of its own; levels NULL when out of memory. */
static lc_Selection copy_selection(const lc_Selection *s)
{
  lc_Selection out = *s;
  out.levels = malloc(s->nblocks ? s->nblocks : 1);
  if (out.levels) memcpy(out.levels, s->levels, s->nblocks);
  return out;
}

/* Keeps a copy of sel under k in the entry used longest ago (an empty one
   first). Out of memory only loses the copy. */
static void remember(lc_LodCache *c, const Key *k, const lc_Selection *sel)
{
  Entry *victim = &c->entries[0];
  for (int i = 0; i < LC_LOD_CACHE_ENTRIES; i++)
    if (c->entries[i].used < victim->used) victim = &c->entries[i];
  lc_selection_free(&victim->sel);
  victim->sel = copy_selection(sel);
  victim->key = *k;
  victim->used = victim->sel.levels ? c->clock : 0;
}

int lc_lod_select_cached(lc_LodCache *c, const lc_Brick *b, const lc_LodOptions *opt, lc_Selection *out,
                         lc_Err *err)
{
  if (!c || opt->policy == LC_LOD_CALLBACK) return lc_lod_select(b, opt, out, err);
  double t0 = lc_now();
  memset(out, 0, sizeof *out);
  /* an earlier success does not make these options valid: a tf-policy key has no camera */
  int rc = lc_lod_check_options(b, opt, err);
  if (rc != LC_OK) return rc;
  Key k = key_of(b, opt);
  c->clock++;
  for (int i = 0; i < LC_LOD_CACHE_ENTRIES; i++) {
    Entry *e = &c->entries[i];
    if (!e->sel.levels || !same_key(&e->key, &k)) continue;
    *out = copy_selection(&e->sel);
    if (!out->levels) return lc_fail(err, LC_E_NOMEM, "out of memory selecting %u blocks", e->sel.nblocks);
    e->used = c->clock;
    out->cached = 1;
    out->ms = 1000.0 * (lc_now() - t0);
    return LC_OK;
  }
  if ((rc = lc_lod_select_part(b, opt, k.reads_tf ? tf_part(c, b, opt->tf) : NULL, out, err)) != LC_OK) return rc;
  out->ms = 1000.0 * (lc_now() - t0); /* with the TF part, when it was made */
  remember(c, &k, out);
  return LC_OK;
}
