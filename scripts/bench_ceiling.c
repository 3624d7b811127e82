/* The ceiling lodcast's ray caster is measured against (what `make
 * bench-ceiling` runs beside it): one frame of kernels/raycast.cl at L0 with NB
 * sampling, written as a plain C loop on the CPU's threads.
 *
 *   build/bench/bench_ceiling [--threads=2] FILE.lcv --tf=V,R,G,B,A[,V,R,G,B,A...]
 *       --eye=X,Y,Z --target=X,Y,Z [--up=0,0,1] [--fov=30 | --ortho=H] [--size=512]
 *       [--png=OUT.png]
 *
 * Same data, same samples: the volume's L0 is decoded into one flat array laid
 * out as the blocks tile it (grid * B voxels per axis, edge blocks padded as
 * their bricks are), so each sample clamps into its own block as NB does in the
 * atlas; the TF is baked by lodcast's own code with lodcast's defaults (step
 * 0.5, the table size lc_render_tf_size gives, ERT 0.99). Empty space is skipped by cells as lodcast
 * does (a quarter block per axis, cell c = cx + 4 cy + 16 cz): each cell's value
 * range over its block's L0 brick with a one-voxel apron clamped into the
 * brick (src/resident.c's brick_cell_ranges), widened by the cells across from
 * it of the neighbours at the faces it lies on (cell_reach), and the cell
 * skipped when no TF entry that range reaches, one entry of slack each side,
 * is visible (src/raycast.c's classify_cells); a block whose 64 cells all go is
 * skipped whole, and a ray's walk kept to the box around the blocks not skipped
 * whole (lc_render_visible_box). The rays, the walk through blocks and cells
 * with its jumps to the first sample past skipped ones (next_run), the sample
 * positions (sample k at p_first + k p_step, in the brick's coordinates
 * first + k step, clamped into [0, B - 1]), the inner loop's bound k_end and
 * the compositing are the kernel's, in float.
 * What differs is how the loop is compiled and run (PoCL's OpenCL against gcc
 * and pthreads), which is what the benchmark measures: the Makefile builds it
 * with -O3 -march=native -ffast-math, the licence the kernel has from
 * -cl-fast-relaxed-math. Image rows are dealt to the threads in turn.
 *
 * Prints {"samples": N, "ms_render": T}: T is the ray loop's time (threads
 * started and joined), taken on the second of two runs as lodcast's side does
 * (the first pays page faults). u8 volumes only (both bundled datasets). */
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "brickfile.h"
#include "camera.h"
#include "clock.h"
#include "lodcast.h"
#include "render.h"
#include "space.h"
#include "tf.h"

/* LC_CELL_AXIS and LC_CELLS (kernels/lc_shared.h): the cells a block is cut
   into for empty-space skipping, a quarter block per axis. */
enum { MAX_THREADS = 64, AXIS = 4, CELLS = AXIS * AXIS * AXIS };

typedef struct Vec3 {
  float x, y, z;
} Vec3;

static Vec3 v3(float x, float y, float z) { return (Vec3){x, y, z}; }
static Vec3 add(Vec3 a, Vec3 b) { return v3(a.x + b.x, a.y + b.y, a.z + b.z); }
static Vec3 scale(Vec3 a, float s) { return v3(a.x * s, a.y * s, a.z * s); }
static Vec3 mul(Vec3 a, Vec3 b) { return v3(a.x * b.x, a.y * b.y, a.z * b.z); }
static float clampf(float v, float lo, float hi) { return v < lo ? lo : v > hi ? hi : v; }
static int clampi(int v, int lo, int hi) { return v < lo ? lo : v > hi ? hi : v; }
static float mixf(float a, float b, float t) { return a + (b - a) * t; }

/* Everything a ray needs: lc_FrameParams's fields that L0 NB uses, plus the
   flat volume. */
typedef struct Frame {
  const uint8_t *voxels;       /* grid * B per axis, x fastest */
  uint32_t row, slice;         /* strides of voxels */
  const uint64_t *skip;        /* per row-major block: bit c set when cell c is skipped */
  const float *tf;             /* tf_size RGBA entries */
  uint32_t tf_size;
  int grid[3], block;
  Vec3 eye, forward, right, up, inv_spacing, box;
  Vec3 visible_lo, visible_hi; /* lc_render_visible_box, world units */
  float tan_half_fov, half_height, aspect, step, ert, value_scale, value_bias;
  int ortho;
  uint32_t width, height;
  uint8_t *rgba;               /* the image */
} Frame;

typedef struct Args {
  const char *file, *png;
  lc_TF tf;
  lc_Camera camera;
  uint32_t size;
  int threads;
} Args;

/* ---- the ray loop: kernels/raycast.cl's raycast() at L0 with NB sampling ---- */

/* brick_fetch(): trilinear inside the block at `base`; q is the position in
   its voxels less half a voxel (voxel i's centre at q = i), clamped into
   [0, B - 1] per axis. */
static float block_fetch(const Frame *fr, uint32_t base, Vec3 q)
{
  const float hi = (float)(fr->block - 1);
  float qx = clampf(q.x, 0.0f, hi), qy = clampf(q.y, 0.0f, hi), qz = clampf(q.z, 0.0f, hi);
  int ix = (int)qx, iy = (int)qy, iz = (int)qz;
  ix = ix < fr->block - 2 ? ix : fr->block - 2;
  iy = iy < fr->block - 2 ? iy : fr->block - 2;
  iz = iz < fr->block - 2 ? iz : fr->block - 2;
  float tx = qx - (float)ix, ty = qy - (float)iy, tz = qz - (float)iz;
  const uint32_t row = fr->row, slice = fr->slice;
  const uint8_t *p = fr->voxels + base + (uint32_t)ix + row * (uint32_t)iy + slice * (uint32_t)iz;
  float c00 = mixf(p[0], p[1], tx), c10 = mixf(p[row], p[row + 1], tx);
  float c01 = mixf(p[slice], p[slice + 1], tx), c11 = mixf(p[slice + row], p[slice + row + 1], tx);
  return mixf(mixf(c00, c10, ty), mixf(c01, c11, ty), tz);
}

static void tf_lookup(const Frame *fr, float v, float c[4])
{
  float x = clampf(v, 0.0f, 1.0f) * (float)(fr->tf_size - 1);
  uint32_t i = (uint32_t)x < fr->tf_size - 2 ? (uint32_t)x : fr->tf_size - 2;
  const float *a = fr->tf + 4 * i;
  const float t = x - (float)i;
  for (int k = 0; k < 4; k++) c[k] = mixf(a[k], a[k + 4], t);
}

/* face_exits(): where po + t pd (inv = 1 / pd) leaves the cube [lo, lo + size]
   across each axis, infinite along an axis it runs parallel to. */
static void face_exits(const float po[3], const float pd[3], const float inv[3], const float lo[3], float size,
                       float out[3])
{
  for (int a = 0; a < 3; a++) out[a] = pd[a] != 0.0f ? ((pd[a] > 0.0f ? lo[a] + size : lo[a]) - po[a]) * inv[a] : INFINITY;
}

/* BoxWalk, box_walk() and box_walk_step(): the 3D DDA through a grid of cubes
   of edge w whose cube 0 starts at origin (for the blocks skipped whole). */
typedef struct Walk {
  float next[3], delta[3];
  int box[3], ahead[3];
} Walk;

static Walk walk_from(const float po[3], const float pd[3], const float inv[3], const float origin[3], float w,
                      const int box[3])
{
  Walk d;
  float lo[3];
  for (int a = 0; a < 3; a++) {
    lo[a] = origin[a] + (float)box[a] * w;
    d.delta[a] = w * fabsf(inv[a]);
    d.box[a] = box[a];
    d.ahead[a] = pd[a] > 0.0f ? 1 : -1;
  }
  face_exits(po, pd, inv, lo, w, d.next);
  return d;
}

static float walk_step_box(Walk *d)
{
  const int a = d->next[0] <= d->next[1] && d->next[0] <= d->next[2] ? 0 : d->next[1] <= d->next[2] ? 1 : 2;
  const float t = d->next[a];
  d->next[a] += d->delta[a];
  d->box[a] += d->ahead[a];
  return t;
}

static int inside(const int box[3], const int hi[3])
{
  return box[0] >= 0 && box[1] >= 0 && box[2] >= 0 && box[0] <= hi[0] && box[1] <= hi[1] && box[2] <= hi[2];
}

static uint32_t block_at(const Frame *fr, const int b[3])
{
  return (uint32_t)b[0] + (uint32_t)fr->grid[0] * ((uint32_t)b[1] + (uint32_t)fr->grid[1] * (uint32_t)b[2]);
}

/* CellWalk, walk_enter(), walk_step() and walk_past_skipped(): the ray's walk
   through the grid of cells, kept from one run to the next. */
typedef struct CellWalk {
  float next[3], delta[3], t_in;
  int cell[3], ahead[3], inside;
  uint32_t block;
  uint64_t mask;
} CellWalk;

static void walk_enter(const Frame *fr, const float po[3], const float pd[3], const float inv[3], CellWalk *w,
                       const int b[3], float t)
{
  const float B = (float)fr->block, width = B / AXIS;
  float lo[3];
  for (int a = 0; a < 3; a++) {
    const float base = (float)b[a] * B;
    const int c = clampi((int)((po[a] + t * pd[a] - base) * (1.0f / width)), 0, AXIS - 1);
    lo[a] = base + (float)c * width;
    w->cell[a] = b[a] * AXIS + c;
    w->delta[a] = width * fabsf(inv[a]);
    w->ahead[a] = pd[a] > 0.0f ? 1 : -1;
  }
  face_exits(po, pd, inv, lo, width, w->next);
  w->t_in = t;
  w->block = block_at(fr, b);
  w->inside = 1;
  w->mask = fr->skip[w->block];
}

static float walk_exit(const CellWalk *w) { return fminf(fminf(w->next[0], w->next[1]), w->next[2]); }

static int walk_skipped(const CellWalk *w)
{
  const int c = (w->cell[0] & (AXIS - 1)) + AXIS * ((w->cell[1] & (AXIS - 1)) + AXIS * (w->cell[2] & (AXIS - 1)));
  return (int)((w->mask >> c) & 1u);
}

static int walk_step(const Frame *fr, CellWalk *w)
{
  const int a = w->next[0] <= w->next[1] && w->next[0] <= w->next[2] ? 0 : w->next[1] <= w->next[2] ? 1 : 2;
  w->t_in = w->next[a];
  w->next[a] += w->delta[a];
  const int c = w->cell[a] += w->ahead[a];
  if ((c & (AXIS - 1)) != (w->ahead[a] > 0 ? 0 : AXIS - 1)) return 1;
  if (c < 0 || c >= AXIS * fr->grid[a]) return w->inside = 0;
  const int b[3] = {w->cell[0] / AXIS, w->cell[1] / AXIS, w->cell[2] / AXIS};
  w->block = block_at(fr, b);
  w->mask = fr->skip[w->block];
  return 1;
}

static int walk_past_skipped(const Frame *fr, const float po[3], const float pd[3], const float inv[3], float t_end,
                             CellWalk *w)
{
  const int gmax[3] = {fr->grid[0] - 1, fr->grid[1] - 1, fr->grid[2] - 1};
  const float zero[3] = {0, 0, 0};
  while (walk_skipped(w)) {
    if (w->mask == UINT64_MAX) {
      const int b[3] = {w->cell[0] / AXIS, w->cell[1] / AXIS, w->cell[2] / AXIS};
      Walk d = walk_from(po, pd, inv, zero, (float)fr->block, b);
      float exit;
      do exit = walk_step_box(&d);
      while (exit < t_end && inside(d.box, gmax) && fr->skip[block_at(fr, d.box)] == UINT64_MAX);
      if (exit >= t_end || !inside(d.box, gmax)) return w->inside = 0;
      walk_enter(fr, po, pd, inv, w, d.box, exit);
    } else if (!walk_step(fr, w) || w->t_in >= t_end) {
      return w->inside = 0;
    }
  }
  return 1;
}

/* first_sample_past(): the first k whose sample t0 + (k + 1/2) step is at or
   past t. */
static uint32_t first_sample_past(float t, float t0, float inv_step)
{
  return (uint32_t)fmaxf(ceilf((t - t0) * inv_step - 0.5f), 0.0f);
}

/* Entry and exit of o + t d (t >= 0) with the box [box_lo, box_hi]; 0 when it misses. */
static int ray_box(Vec3 o, Vec3 d, Vec3 box_lo, Vec3 box_hi, float *t0, float *t1)
{
  float lo = 0.0f, hi = INFINITY;
  const float oa[3] = {o.x, o.y, o.z}, da[3] = {d.x, d.y, d.z};
  const float la[3] = {box_lo.x, box_lo.y, box_lo.z}, ha[3] = {box_hi.x, box_hi.y, box_hi.z};
  for (int a = 0; a < 3; a++) {
    if (fabsf(da[a]) < 1e-12f) {
      if (oa[a] < la[a] || oa[a] > ha[a]) return 0;
      continue;
    }
    float inv = 1.0f / da[a];
    float ta = (la[a] - oa[a]) * inv, tb = (ha[a] - oa[a]) * inv;
    lo = fmaxf(lo, fminf(ta, tb));
    hi = fminf(hi, fmaxf(ta, tb));
  }
  *t0 = lo;
  *t1 = hi;
  return hi > lo;
}

/* next_run(): from sample k on, the next run of samples in one block: the
   walk goes on to the cell sample k lies in, past the cells skipped from there
   (k jumping to the first sample past them), and through the block's cells
   after it that are not skipped; sets *k, the run's block (bx) and *k_end;
   returns 0 when the ray leaves the box first (t1), or its walk the visible
   box (t_end, PixelRay's). */
static int next_run(const Frame *fr, const float po[3], const float pd[3], const float inv[3], float t0, float t1,
                    float t_end, CellWalk *w, uint32_t *k, int bx[3], uint32_t *k_end)
{
  const float step = fr->step, inv_step = 1.0f / step;
  for (;;) {
    const float t = t0 + ((float)*k + 0.5f) * step;
    if (!w->inside || t >= t_end) return 0;
    if (walk_exit(w) <= t) { /* sample k lies further on */
      walk_step(fr, w);
      continue;
    }
    if (walk_skipped(w)) {
      if (!walk_past_skipped(fr, po, pd, inv, t_end, w)) return 0;
      const uint32_t past = first_sample_past(w->t_in, t0, inv_step);
      *k = past > *k ? past : *k;
      continue;
    }
    const uint32_t block = w->block;
    for (int a = 0; a < 3; a++) bx[a] = w->cell[a] / AXIS;
    float end;
    do end = walk_exit(w);
    while (end < t1 && walk_step(fr, w) && w->block == block && !walk_skipped(w));
    *k_end = first_sample_past(fminf(end, t1), t0, inv_step);
    return 1;
  }
}

/* One pixel: the block and cell walk of the kernel, its runs of samples and
   their compositing. Returns the samples taken. */
static uint32_t cast_ray(const Frame *fr, uint32_t x, uint32_t y)
{
  float sx = 2.0f * ((float)x + 0.5f) / (float)fr->width - 1.0f;
  float sy = 1.0f - 2.0f * ((float)y + 0.5f) / (float)fr->height;
  Vec3 o = fr->eye, d;
  if (fr->ortho) {
    o = add(o, add(scale(fr->right, sx * fr->half_height * fr->aspect), scale(fr->up, sy * fr->half_height)));
    d = fr->forward;
  } else {
    d = add(add(fr->forward, scale(fr->right, sx * fr->tan_half_fov * fr->aspect)), scale(fr->up, sy * fr->tan_half_fov));
    d = scale(d, 1.0f / sqrtf(d.x * d.x + d.y * d.y + d.z * d.z));
  }
  const Vec3 pov = mul(o, fr->inv_spacing), pdv = mul(d, fr->inv_spacing);
  const float po[3] = {pov.x, pov.y, pov.z}, pd[3] = {pdv.x, pdv.y, pdv.z};
  const float inv[3] = {1.0f / pd[0], 1.0f / pd[1], 1.0f / pd[2]};
  const float step = fr->step;
  float color[3] = {0, 0, 0}, alpha = 0.0f, t0, t1;
  uint32_t samples = 0;
  float v0, v1;
  if (ray_box(o, d, v3(0, 0, 0), fr->box, &t0, &t1) && ray_box(o, d, fr->visible_lo, fr->visible_hi, &v0, &v1)) {
    /* Sample k lies at t0 + (k + 1/2) step; the walk runs over the visible box, a step wider. */
    const Vec3 p_first = add(pov, scale(pdv, t0 + 0.5f * step)), p_step = scale(pdv, step);
    const float t_start = fmaxf(t0, v0 - step), t_end = fminf(t1, v1 + step);
    uint32_t k = first_sample_past(t_start, t0, 1.0f / step), k_end;
    int opaque = 0, b[3];
    const int gmax[3] = {fr->grid[0] - 1, fr->grid[1] - 1, fr->grid[2] - 1};
    CellWalk walk; /* walk_start() */
    for (int a = 0; a < 3; a++) b[a] = clampi((int)((po[a] + t_start * pd[a]) * (1.0f / (float)fr->block)), 0, gmax[a]);
    walk_enter(fr, po, pd, inv, &walk, b, t_start);
    while (!opaque && next_run(fr, po, pd, inv, t0, t1, t_end, &walk, &k, b, &k_end)) {
      /* brick_ray() at L0 (inv_scale 1): sample k at first + k p_step in the
         block's brick coordinates. */
      const float B = (float)fr->block;
      const Vec3 first = v3(p_first.x - (float)b[0] * B - 0.5f, p_first.y - (float)b[1] * B - 0.5f,
                            p_first.z - (float)b[2] * B - 0.5f);
      uint32_t base = (uint32_t)fr->block * ((uint32_t)b[0] + fr->row * (uint32_t)b[1] + fr->slice * (uint32_t)b[2]);
      do { /* at least one sample, so rounding at a face cannot stall the ray */
        float c[4];
        tf_lookup(fr, block_fetch(fr, base, add(first, scale(p_step, (float)k))) * fr->value_scale + fr->value_bias, c);
        samples++;
        for (int i = 0; i < 3; i++) color[i] += (1.0f - alpha) * c[3] * c[i];
        alpha += (1.0f - alpha) * c[3];
        opaque = alpha >= fr->ert;
        k++;
      } while (!opaque && k < k_end);
    }
  }
  uint8_t *px = fr->rgba + 4 * ((size_t)y * fr->width + x);
  for (int i = 0; i < 3; i++) px[i] = (uint8_t)lrintf(clampf(color[i], 0.0f, 1.0f) * 255.0f); /* black background */
  px[3] = 255;
  return samples;
}

typedef struct Worker {
  pthread_t thread;
  const Frame *frame;
  uint32_t first, stride;
  uint64_t samples;
} Worker;

static void *render_rows(void *arg)
{
  Worker *w = arg;
  uint64_t samples = 0;
  for (uint32_t y = w->first; y < w->frame->height; y += w->stride)
    for (uint32_t x = 0; x < w->frame->width; x++) samples += cast_ray(w->frame, x, y);
  w->samples = samples;
  return NULL;
}

/* Renders the frame on nthreads threads: LC_OK with the samples and the time. */
static int render(const Frame *fr, int nthreads, uint64_t *samples, double *ms, lc_Err *err)
{
  Worker w[MAX_THREADS];
  int started = 0, rc = LC_OK;
  double t = lc_now();
  for (; started < nthreads; started++) {
    w[started] = (Worker){.frame = fr, .first = (uint32_t)started, .stride = (uint32_t)nthreads};
    if (pthread_create(&w[started].thread, NULL, render_rows, &w[started]) != 0) {
      rc = lc_fail(err, LC_E_NOMEM, "cannot start thread %d", started + 1);
      break;
    }
  }
  *samples = 0;
  for (int i = 0; i < started; i++) {
    pthread_join(w[i].thread, NULL);
    *samples += w[i].samples;
  }
  *ms = 1000.0 * (lc_now() - t);
  return rc;
}

/* ---- the frame's inputs ---- */

/* L0 of every block, copied whole (padding included) to where it tiles the
   flat volume. *out is the caller's to free. */
static int load_voxels(const lc_Brick *b, uint8_t **out, lc_Err *err)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  const uint64_t B = h->block, X = h->grid[0] * B, Y = h->grid[1] * B, Z = h->grid[2] * B;
  *out = NULL;
  if (h->stored_type != LC_U8)
    return lc_fail(err, LC_E_UNSUPPORTED, "%s: stored as %s; the ceiling loop reads u8 only", lc_brick_path(b),
                   lc_voxel_name(h->stored_type));
  if (X * Y * Z > UINT32_MAX) return lc_fail(err, LC_E_RANGE, "%s: too large for 32-bit offsets", lc_brick_path(b));
  uint8_t *voxels = malloc(X * Y * Z), *brick = malloc(B * B * B);
  lc_BrickReader *rd = lc_brick_reader_new();
  int rc = voxels && brick && rd ? LC_OK : lc_fail(err, LC_E_NOMEM, "out of memory");
  for (uint32_t e = 0; e < h->nblocks && rc == LC_OK; e++) {
    const uint32_t *pos = lc_brick_block(b, e)->pos;
    if ((rc = lc_brick_read_level(b, rd, e, 0, brick, err)) != LC_OK) break;
    for (uint64_t z = 0; z < B; z++)
      for (uint64_t y = 0; y < B; y++)
        memcpy(voxels + pos[0] * B + X * (pos[1] * B + y + Y * (pos[2] * B + z)), brick + B * (y + B * z), B);
  }
  free(brick);
  lc_brick_reader_free(rd);
  if (rc != LC_OK) free(voxels);
  else *out = voxels;
  return rc;
}

/* Per block, its L0 brick's stored value range per cell with a one-voxel
   apron clamped into the brick (resident.c's brick_cell_ranges, on the flat
   volume), then the range each cell can mix (cell_reach at L0, where II
   weighs a neighbour only within half a voxel of a face): its own and, per
   axis where the cell lies at the block's face, the neighbour across it (and
   across the edges and corners those make), the neighbour's cell across from
   it. Fills reach[CELLS * i + c] for row-major block i. */
static int cell_reach(const lc_BrickHeader *h, const uint8_t *voxels, uint8_t (*reach)[2], lc_Err *err)
{
  const int g[3] = {(int)h->grid[0], (int)h->grid[1], (int)h->grid[2]}, n = (int)h->block;
  const uint32_t row = h->grid[0] * h->block, slice = row * h->grid[1] * h->block;
  int slab_lo[AXIS], slab_hi[AXIS]; /* resident.c's slab_voxels */
  for (int c = 0; c < AXIS; c++) {
    slab_lo[c] = clampi((int)floor((double)c * n / AXIS - 0.5), 0, n - 1);
    slab_hi[c] = clampi((int)ceil((double)(c + 1) * n / AXIS - 0.5), 0, n - 1);
  }
  uint8_t (*own)[2] = malloc(sizeof *own * CELLS * h->nblocks);
  if (!own) return lc_fail(err, LC_E_NOMEM, "out of memory");
  for (int z = 0, i = 0; z < g[2]; z++)
    for (int y = 0; y < g[1]; y++)
      for (int x = 0; x < g[0]; x++, i++) {
        const uint8_t *brick = voxels + (uint32_t)n * ((uint32_t)x + row * (uint32_t)y + slice * (uint32_t)z);
        for (int c = 0; c < CELLS; c++) {
          const int cx = c % AXIS, cy = c / AXIS % AXIS, cz = c / (AXIS * AXIS);
          uint8_t vmin = UINT8_MAX, vmax = 0;
          for (int vz = slab_lo[cz]; vz <= slab_hi[cz]; vz++)
            for (int vy = slab_lo[cy]; vy <= slab_hi[cy]; vy++)
              for (int vx = slab_lo[cx]; vx <= slab_hi[cx]; vx++) {
                const uint8_t v = brick[(uint32_t)vx + row * (uint32_t)vy + slice * (uint32_t)vz];
                vmin = v < vmin ? v : vmin;
                vmax = v > vmax ? v : vmax;
              }
          own[CELLS * i + c][0] = vmin;
          own[CELLS * i + c][1] = vmax;
        }
      }
  for (int z = 0, i = 0; z < g[2]; z++)
    for (int y = 0; y < g[1]; y++)
      for (int x = 0; x < g[0]; x++, i++) {
        const int pos[3] = {x, y, z};
        for (int c = 0; c < CELLS; c++) {
          const int cell[3] = {c % AXIS, c / AXIS % AXIS, c / (AXIS * AXIS)};
          uint8_t vmin = UINT8_MAX, vmax = 0;
          for (int m = 0; m < 27; m++) { /* m: the offset (-1, 0, 1 per axis) of a block weighing in */
            const int off[3] = {m % 3 - 1, m / 3 % 3 - 1, m / 9 - 1};
            int q[3], nc[3], in = 1;
            for (int a = 0; a < 3; a++) {
              q[a] = pos[a] + off[a];
              in &= q[a] >= 0 && q[a] < g[a] && (off[a] == 0 || cell[a] == (off[a] < 0 ? 0 : AXIS - 1));
              nc[a] = off[a] < 0 ? AXIS - 1 : off[a] > 0 ? 0 : cell[a];
            }
            if (!in) continue;
            const uint8_t *r = own[CELLS * (q[0] + g[0] * (q[1] + g[1] * q[2])) + nc[0] + AXIS * (nc[1] + AXIS * nc[2])];
            vmin = r[0] < vmin ? r[0] : vmin;
            vmax = r[1] > vmax ? r[1] : vmax;
          }
          reach[CELLS * i + c][0] = vmin;
          reach[CELLS * i + c][1] = vmax;
        }
      }
  free(own);
  return LC_OK;
}

/* raycast.c's classify_cells: bit c of skip[i] is set when every table entry
   the reach of cell c of block i covers (one entry of slack each side for the
   interpolation) has zero opacity. */
static int mark_cells(const lc_BrickHeader *h, const uint8_t *voxels, const float *table, uint32_t size,
                      uint64_t *skip, lc_Err *err)
{
  uint8_t (*reach)[2] = malloc(sizeof *reach * CELLS * h->nblocks);
  int rc = reach ? cell_reach(h, voxels, reach, err) : lc_fail(err, LC_E_NOMEM, "out of memory");
  for (uint32_t i = 0; i < h->nblocks && rc == LC_OK; i++) {
    uint64_t mask = 0;
    for (uint32_t c = 0; c < CELLS; c++) {
      int first = (int)floor(lc_brick_normalise(h, reach[CELLS * i + c][0]) * (size - 1)) - 1;
      int last = (int)ceil(lc_brick_normalise(h, reach[CELLS * i + c][1]) * (size - 1)) + 1;
      first = first < 0 ? 0 : first;
      last = last > (int)size - 1 ? (int)size - 1 : last;
      int clear = 1;
      for (int e = first; e <= last && clear; e++) clear = table[4 * e + 3] == 0.0f;
      mask |= (uint64_t)clear << c;
    }
    skip[i] = mask;
  }
  free(reach);
  return rc;
}

/* raycast.c's fill_params, for the fields used here. */
static void frame_setup(Frame *fr, const lc_BrickHeader *h, const lc_RenderOptions *opt, const lc_CameraBasis *c)
{
  /* The camera in the volume's own frame (voxel units times spacing), where this loop
     works: world through the file's affine (space.c), as raycast.c's fill_rays maps it. */
  lc_Space space;
  lc_space_from_header(h, &space);
  double eye[3], f[3], r[3], u[3];
  lc_space_to_cell(&space, c->eye, eye);
  lc_space_vector_to_cell(&space, c->f, f);
  lc_space_vector_to_cell(&space, c->r, r);
  lc_space_vector_to_cell(&space, c->u, u);
  for (int a = 0; a < 3; a++) eye[a] *= h->spacing[a], f[a] *= h->spacing[a], r[a] *= h->spacing[a], u[a] *= h->spacing[a];
  fr->eye = v3((float)eye[0], (float)eye[1], (float)eye[2]);
  fr->forward = v3((float)f[0], (float)f[1], (float)f[2]);
  fr->right = v3((float)r[0], (float)r[1], (float)r[2]);
  fr->up = v3((float)u[0], (float)u[1], (float)u[2]);
  fr->inv_spacing = v3((float)(1.0 / h->spacing[0]), (float)(1.0 / h->spacing[1]), (float)(1.0 / h->spacing[2]));
  fr->box = v3((float)(h->dims[0] * h->spacing[0]), (float)(h->dims[1] * h->spacing[1]),
               (float)(h->dims[2] * h->spacing[2]));
  for (int a = 0; a < 3; a++) fr->grid[a] = (int)h->grid[a];
  fr->block = (int)h->block;
  fr->row = h->grid[0] * h->block;
  fr->slice = fr->row * h->grid[1] * h->block;
  fr->tan_half_fov = (float)c->tan_half_fov;
  fr->half_height = (float)c->half_height;
  fr->ortho = c->ortho;
  fr->aspect = (float)opt->width / (float)opt->height;
  fr->step = (float)lc_render_step_world(opt, h);
  fr->ert = (float)opt->ert;
  double s, bias;
  lc_brick_normalise_coeffs(h, &s, &bias);
  fr->value_scale = (float)s;
  fr->value_bias = (float)bias;
  fr->tf_size = opt->tf_size;
  fr->width = opt->width;
  fr->height = opt->height;
}

/* lc_render_visible_box, in world units. */
static void visible_box(const lc_BrickHeader *h, const uint64_t *skip, Frame *fr)
{
  float lo[3], hi[3];
  lc_render_visible_box(h, skip, lo, hi);
  fr->visible_lo = v3(lo[0] * (float)h->spacing[0], lo[1] * (float)h->spacing[1], lo[2] * (float)h->spacing[2]);
  fr->visible_hi = v3(hi[0] * (float)h->spacing[0], hi[1] * (float)h->spacing[1], hi[2] * (float)h->spacing[2]);
}

/* ---- command line ---- */

static int parse_numbers(const char *text, double *out, int max)
{
  int n = 0;
  for (const char *s = text; n < max; s++) {
    char *end;
    out[n++] = strtod(s, &end);
    if (end == s) return -1;
    if (*end == '\0') return n;
    if (*end != ',') return -1;
    s = end;
  }
  return -1;
}

static int parse_triple(const char *text, double v[3]) { return parse_numbers(text, v, 3) == 3 ? 0 : -1; }

/* The value of argument s when it is `name=VALUE`, else NULL. */
static const char *value_of(const char *s, const char *name)
{
  size_t n = strlen(name);
  return strncmp(s, name, n) == 0 && s[n] == '=' ? s + n + 1 : NULL;
}

/* One argument into *a (TF points into points, 5 a point): 0, or -1 when it is
   unknown or malformed. */
static int parse_arg(const char *s, Args *a, double *points, int *npoints)
{
  const char *v;
  if ((v = value_of(s, "--tf"))) {
    int n = parse_numbers(v, points, 5 * LC_TF_MAX_POINTS);
    *npoints = n / 5;
    return n > 0 && n % 5 == 0 ? 0 : -1;
  }
  if ((v = value_of(s, "--eye"))) return parse_triple(v, a->camera.eye);
  if ((v = value_of(s, "--target"))) return parse_triple(v, a->camera.target);
  if ((v = value_of(s, "--up"))) return parse_triple(v, a->camera.up);
  if ((v = value_of(s, "--fov"))) {
    a->camera.ortho = 0;
    return sscanf(v, "%lf", &a->camera.fov) == 1 ? 0 : -1;
  }
  if ((v = value_of(s, "--ortho"))) {
    a->camera.ortho = 1;
    return sscanf(v, "%lf", &a->camera.ortho_height) == 1 ? 0 : -1;
  }
  if ((v = value_of(s, "--size"))) return sscanf(v, "%u", &a->size) == 1 ? 0 : -1;
  if ((v = value_of(s, "--threads")))
    return sscanf(v, "%d", &a->threads) == 1 && a->threads >= 1 && a->threads <= MAX_THREADS ? 0 : -1;
  if ((v = value_of(s, "--png"))) {
    a->png = v;
    return 0;
  }
  return -1;
}

/* Fills *a from argv: 0, or -1 after a message. */
static int parse_args(int argc, char **argv, Args *a)
{
  static double points[LC_TF_MAX_POINTS][5];
  int npoints = 0, ok = 1;
  lc_Err err = {0};
  *a = (Args){.camera = {.eye = {NAN}, .target = {NAN}, .up = {0, 0, 1}, .fov = 30}, .size = 512, .threads = 2};
  for (int i = 1; i < argc && ok; i++) {
    if (strncmp(argv[i], "--", 2) != 0 && !a->file) a->file = argv[i];
    else if (parse_arg(argv[i], a, &points[0][0], &npoints) != 0) {
      fprintf(stderr, "bench_ceiling: bad argument %s\n", argv[i]);
      ok = 0;
    }
  }
  if (ok && (!a->file || !npoints || isnan(a->camera.eye[0]) || isnan(a->camera.target[0]))) {
    fprintf(stderr, "bench_ceiling: FILE.lcv, --tf, --eye and --target are required\n");
    ok = 0;
  }
  if (ok && lc_tf_init(&a->tf, (const double (*)[5])points, npoints, 0, &err) != LC_OK) {
    fprintf(stderr, "bench_ceiling: %s\n", err.msg);
    ok = 0;
  }
  if (!ok)
    fprintf(stderr, "usage: bench_ceiling [--threads=N] FILE.lcv --tf=V,R,G,B,A[,...] --eye=X,Y,Z --target=X,Y,Z "
                    "[--up=X,Y,Z] [--fov=DEG | --ortho=H] [--size=N] [--png=OUT.png]\n");
  return ok ? 0 : -1;
}

int main(int argc, char **argv)
{
  Args a;
  if (parse_args(argc, argv, &a) != 0) return 2;
  lc_Err err = {0};
  lc_RenderOptions opt = lc_render_defaults();
  opt.width = opt.height = a.size;
  opt.camera = a.camera;
  opt.tf = &a.tf;
  opt.sampling = LC_NB;
  Frame fr = {0};
  lc_CameraBasis cam;
  uint8_t *voxels = NULL;
  uint64_t *skip = NULL;
  float *table = NULL;
  lc_Image *img = NULL;
  lc_Brick *b = NULL;
  uint64_t samples = 0;
  double ms = 0;
  int rc = lc_render_check_options(&opt, &err);
  if (rc == LC_OK) rc = lc_camera_basis(&opt.camera, &cam, &err);
  if (rc == LC_OK && !(b = lc_brick_open(a.file, &err))) rc = err.code;
  if (rc == LC_OK) rc = load_voxels(b, &voxels, &err);
  if (rc != LC_OK) goto done;
  const lc_BrickHeader *h = lc_brick_header(b);
  opt.tf_size = lc_render_tf_size(&opt, h); /* the kernel's table for this volume */
  table = malloc(sizeof *table * 4 * opt.tf_size);
  skip = malloc(sizeof *skip * h->nblocks);
  if (!table || !skip) {
    rc = lc_fail(&err, LC_E_NOMEM, "out of memory");
    goto done;
  }
  if (!(img = lc_image_new(opt.width, opt.height, &err))) {
    rc = err.code;
    goto done;
  }
  lc_tf_bake(opt.tf, h->value_min, h->value_max, opt.step, opt.tf_size, table);
  if ((rc = mark_cells(h, voxels, table, opt.tf_size, skip, &err)) != LC_OK) goto done;
  frame_setup(&fr, h, &opt, &cam);
  visible_box(h, skip, &fr);
  fr.voxels = voxels;
  fr.skip = skip;
  fr.tf = table;
  fr.rgba = img->rgba;
  for (int run = 0; run < 2 && rc == LC_OK; run++) rc = render(&fr, a.threads, &samples, &ms, &err);
  if (rc == LC_OK && a.png) rc = lc_image_save_png(img, a.png, &err);
  if (rc == LC_OK) printf("{\"samples\": %llu, \"ms_render\": %.3f}\n", (unsigned long long)samples, ms);
done:
  if (rc != LC_OK) fprintf(stderr, "bench_ceiling: %s\n", err.msg);
  lc_image_free(img);
  free(table);
  free(skip);
  free(voxels);
  lc_brick_close(b);
  return rc == LC_OK ? 0 : 1;
}
