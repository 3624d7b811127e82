#include "resident.h"

#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include "../kernels/lc_shared.h"
#include "atlas.h"
#include "cache.h"
#include "stream.h"

_Static_assert(sizeof(lc_BrickRef) == 48, "lc_BrickRef layout: twelve u32 as the kernel reads them");
_Static_assert(offsetof(lc_BrickRef, offset) == 0 && offsetof(lc_BrickRef, level) == 4,
               "lc_BrickRef: the packet kernel reads offset and level as one 8-byte word");

/* Uploads go through a staging buffer of STAGE_BYTES: bricks that lie one
   after the other in the atlas are copied in a row and written with one
   non-blocking clEnqueueWriteBuffer, so a frame that moves tens of thousands
   of small bricks pays for a few writes, not one each (about 10 us apiece on
   PoCL, several times that when each one blocks); the queue is finished only
   when the stage is full. A brick's cache hold ends once it is copied. No
   brick is larger than the stage (B <= 64, 4-byte voxels: 1 MiB). */
enum { STAGE_BYTES = 8 << 20 };

/* The largest brick edge: lc_block_size_valid's largest block, at L0. */
enum { MAX_BRICK = 64 };

/* A block to move and how urgent it is. */
typedef struct Pending {
  double priority;
  uint32_t block;
} Pending;

struct lc_Resident {
  const lc_CLContext *cl;
  uint64_t brick_id;            /* the volume resident; 0 when empty */
  lc_BrickHeader h;
  uint8_t *levels;              /* per block: the level in the atlas */
  lc_BrickRef *refs;            /* host copy of the device table */
  uint8_t *culled;              /* per block: 1 when it is not drawn (its brick is a stand-in) */
  lc_CellRanges *cells;         /* per block: its brick's value range per cell, apron included */
  lc_CellRanges *reach;         /* per block: per cell, the range that reconstruction there mixes */
  struct RowRanges *rows;       /* brick_cell_ranges's scratch */
  uint8_t *dirty;               /* per block: table entry to rewrite (scratch) */
  uint8_t *placed;              /* per block: the level this update places (scratch) */
  uint32_t *changed;            /* blocks this update moves, highest priority first (scratch) */
  Pending *pending;      /* the same with their priorities, for sorting (scratch) */
  lc_StreamRequest *requests;   /* what this update asks the workers for: up to every block's
                                   placed and wanted levels and nblocks of prefetch (scratch) */
  uint8_t *stage;               /* STAGE_BYTES of bricks on their way to the device */
  const void **probed;          /* per block: the cached level progressive mode chose, held from
                                   the choice to its upload so no eviction comes between */
  lc_AtlasMove *moves;          /* a compaction's bricks (scratch) */
  lc_Atlas *atlas;
  cl_mem atlas_buf, table_buf;
  uint64_t atlas_bytes;
};

lc_Resident *lc_resident_new(const lc_CLContext *cl)
{
  lc_Resident *res = calloc(1, sizeof *res);
  if (res) res->cl = cl;
  return res;
}

/* Back to empty. */
static void clear(lc_Resident *res)
{
  if (res->atlas_buf) clReleaseMemObject(res->atlas_buf);
  if (res->table_buf) clReleaseMemObject(res->table_buf);
  lc_atlas_free(res->atlas);
  free(res->levels);
  free(res->refs);
  free(res->culled);
  free(res->cells);
  free(res->reach);
  free(res->rows);
  free(res->dirty);
  free(res->placed);
  free(res->changed);
  free(res->pending);
  free(res->requests);
  free(res->stage);
  free(res->probed);
  free(res->moves);
  const lc_CLContext *cl = res->cl;
  memset(res, 0, sizeof *res);
  res->cl = cl;
}

void lc_resident_free(lc_Resident *res)
{
  if (!res) return;
  clear(res);
  free(res);
}

cl_mem lc_resident_atlas(const lc_Resident *res) { return res->atlas_buf; }
cl_mem lc_resident_table(const lc_Resident *res) { return res->table_buf; }

const lc_CellRanges *lc_resident_cell_reach(const lc_Resident *res) { return res->reach; }

/* The voxels along one axis of an n-voxel brick that NB sampling in slab c
   (of LC_CELL_AXIS) reads: sample positions there, less half a voxel and
   clamped into the brick, mix the voxels on either side, so one voxel of
   apron each way. */
static void slab_voxels(int n, uint32_t c, int *lo, int *hi)
{
  const double first = (double)c * n / LC_CELL_AXIS - 0.5, last = (double)(c + 1) * n / LC_CELL_AXIS - 0.5;
  *lo = (int)floor(first) < 0 ? 0 : (int)floor(first);
  *hi = (int)ceil(last) > n - 1 ? n - 1 : (int)ceil(last);
}

static uint32_t voxel_at(const void *data, lc_VoxelType stored, size_t v)
{
  return stored == LC_U8 ? ((const uint8_t *)data)[v] : ((const uint16_t *)data)[v];
}

/* Scratch for brick_cell_ranges: per voxel row of a brick, the range over
   each x slab. */
typedef struct RowRanges {
  uint16_t lo[MAX_BRICK * MAX_BRICK][LC_CELL_AXIS], hi[MAX_BRICK * MAX_BRICK][LC_CELL_AXIS];
} RowRanges;

/* The stored values of each cell of an n^3 brick, apron included: all that
   NB sampling there reads. Separable: per voxel row the range over each x
   slab, then over y slabs of those, then over z slabs. */
static void brick_cell_ranges(const void *data, int n, lc_VoxelType stored, RowRanges *rows, lc_CellRanges *out)
{
  enum { C = LC_CELL_AXIS };
  int lo[C], hi[C];
  for (uint32_t c = 0; c < C; c++) slab_voxels(n, c, &lo[c], &hi[c]);
  uint16_t (*row_lo)[C] = rows->lo, (*row_hi)[C] = rows->hi;
  uint16_t plane_lo[MAX_BRICK][C][C], plane_hi[MAX_BRICK][C][C];
  for (int r = 0; r < n * n; r++)
    for (uint32_t cx = 0; cx < C; cx++) {
      uint32_t vmin = UINT32_MAX, vmax = 0;
      for (int x = lo[cx]; x <= hi[cx]; x++) {
        const uint32_t v = voxel_at(data, stored, (size_t)r * (size_t)n + (size_t)x);
        vmin = v < vmin ? v : vmin;
        vmax = v > vmax ? v : vmax;
      }
      row_lo[r][cx] = (uint16_t)vmin;
      row_hi[r][cx] = (uint16_t)vmax;
    }
  for (int z = 0; z < n; z++)
    for (uint32_t cy = 0; cy < C; cy++)
      for (uint32_t cx = 0; cx < C; cx++) {
        uint16_t vmin = UINT16_MAX, vmax = 0;
        for (int y = lo[cy]; y <= hi[cy]; y++) {
          const int r = z * n + y;
          vmin = row_lo[r][cx] < vmin ? row_lo[r][cx] : vmin;
          vmax = row_hi[r][cx] > vmax ? row_hi[r][cx] : vmax;
        }
        plane_lo[z][cy][cx] = vmin;
        plane_hi[z][cy][cx] = vmax;
      }
  for (uint32_t c = 0; c < LC_CELLS; c++) {
    const uint32_t cx = c % C, cy = c / C % C, cz = c / (C * C);
    uint16_t vmin = UINT16_MAX, vmax = 0;
    for (int z = lo[cz]; z <= hi[cz]; z++) {
      vmin = plane_lo[z][cy][cx] < vmin ? plane_lo[z][cy][cx] : vmin;
      vmax = plane_hi[z][cy][cx] > vmax ? plane_hi[z][cy][cx] : vmax;
    }
    out->lo[c] = vmin;
    out->hi[c] = vmax;
  }
}

/* The II margins of a block from its neighbourhood's levels lv[dz][dy][dx]
   (offsets -1..1 stored at 0..2; -1 outside the volume, where II clamps to the
   inner block anyway). DESIGN's weights give the block weight 1 and the other
   seven 0 where, along each axis, the sample lies more than a margin inside
   it; with the axes taken in some order (p, q, r), margins of half a voxel of
   these levels suffice: along p the coarsest of the 9 blocks sharing the
   block's index along p, along q the coarsest of the block and its two
   neighbours along r, along r the block's own. (Each of the seven other
   weights has a factor that is 0 once one of those holds: e_ij = 0 where rho
   <= -delta_i, delta_i of the block on this side of the face.) A neighbour
   across p never counts, so the order that leaves the coarsest neighbours
   (culled 1-voxel stand-ins above all) across p is chosen: the least margin
   in all. Writes the three margins' levels per axis. */
static void ii_margins(const int lv[3][3][3], int out[3])
{
  int best = -1;
  for (int a = 0; a < 3; a++) out[a] = lv[1][1][1];
  for (int p = 0; p < 3; p++)
    for (int q = 0; q < 3; q++) {
      if (q == p) continue;
      int m[3] = {lv[1][1][1], lv[1][1][1], lv[1][1][1]};
      for (int k = 0; k < 27; k++) {
        const int d[3] = {k % 3, k / 3 % 3, k / 9}, l = lv[d[2]][d[1]][d[0]];
        if (d[p] == 1 && l > m[p]) m[p] = l;
        if (d[p] == 1 && d[q] == 1 && l > m[q]) m[q] = l;
      }
      const int cost = (1 << m[0]) + (1 << m[1]) + (1 << m[2]);
      if (best < 0 || cost < best) {
        best = cost;
        for (int a = 0; a < 3; a++) out[a] = m[a];
      }
    }
}

/* lc_BrickRef.group_blend of the block at pos from its neighbourhood's blend
   levels lv[dz][dy][dx] (as ii_margins's): around the corner of octant o,
   block m lies at offset (m >> a & 1) - 1 + (o >> a & 1) along axis a, where
   the kernel clamps it into the grid (an offset out of it becomes 0). */
static void ii_groups(const int lv[3][3][3], const int g[3], const int pos[3], lc_u32 out[8])
{
  for (int o = 0; o < 8; o++) {
    out[o] = 0;
    for (int m = 0; m < 8; m++) {
      int d[3];
      for (int a = 0; a < 3; a++) {
        d[a] = (m >> a & 1) - 1 + (o >> a & 1);
        if (pos[a] + d[a] < 0 || pos[a] + d[a] >= g[a]) d[a] = 0;
      }
      out[o] |= (lc_u32)lv[d[2] + 1][d[1] + 1][d[0] + 1] << (4 * m);
    }
  }
}

/* Per cell of block i at (x, y, z), the value range of what a sample there can
   mix. NB reads its own brick; II also weighs the neighbours across a face,
   edge or corner, but only within half a voxel of the block's own blend level
   of that face (DESIGN: e_ij = 0 where rho <= -delta_i), and samples each
   neighbour clamped to its face there: the neighbour's cell across from this
   one (apron included). So a cell takes in, per axis, the neighbour on a side
   it comes that close to (none for the inner cells of a fine block), and all
   combinations of those. Plain trilinear across faces reads no further.
   Neighbours outside the volume are clamped to blocks already in the set. */
static void cell_reach(lc_Resident *res, const int g[3], int x, int y, int z, int blend, lc_CellRanges *out)
{
  enum { C = LC_CELL_AXIS };
  const int pos[3] = {x, y, z};
  const double B = res->h.block, width = B / C, reach = 0.5 * (double)(1u << blend); /* L0 voxels */
  for (uint32_t c = 0; c < LC_CELLS; c++) {
    const int cell[3] = {(int)(c % C), (int)(c / C % C), (int)(c / (C * C))};
    int sides[3][3], nsides[3]; /* per axis: 0 (this block), and -1 or +1 where a neighbour weighs in */
    for (int a = 0; a < 3; a++) {
      nsides[a] = 0;
      sides[a][nsides[a]++] = 0;
      if (cell[a] * width < reach) sides[a][nsides[a]++] = -1;
      if ((cell[a] + 1) * width > B - reach) sides[a][nsides[a]++] = 1;
    }
    uint32_t lo = UINT32_MAX, hi = 0;
    for (int i = 0; i < nsides[0]; i++)
      for (int j = 0; j < nsides[1]; j++)
        for (int k = 0; k < nsides[2]; k++) {
          const int d[3] = {sides[0][i], sides[1][j], sides[2][k]};
          int q[3], nc[3], inside = 1;
          for (int a = 0; a < 3; a++) {
            q[a] = pos[a] + d[a];
            inside &= q[a] >= 0 && q[a] < g[a];
            nc[a] = d[a] < 0 ? C - 1 : d[a] > 0 ? 0 : cell[a];
          }
          if (!inside) continue;
          const lc_CellRanges *r = &res->cells[(uint32_t)q[0] + (uint32_t)g[0] * ((uint32_t)q[1] + (uint32_t)g[1] * (uint32_t)q[2])];
          const uint32_t n = (uint32_t)(nc[0] + C * (nc[1] + C * nc[2]));
          lo = r->lo[n] < lo ? r->lo[n] : lo;
          hi = r->hi[n] > hi ? r->hi[n] : hi;
        }
    out->lo[c] = (uint16_t)lo;
    out->hi[c] = (uint16_t)hi;
  }
}

/* The level whose half voxel DESIGN's II weights take for block n. */
static int blend_level(const lc_Resident *res, uint32_t n) { return res->culled[n] ? 0 : res->levels[n]; }

/* One pass over the 27-neighbourhood of block (x, y, z) gives what II needs (its
   margins, and whether all 27 share one level and blend as that level, where
   II is plain trilinear); then the cells' reach for empty-space skipping. */
static void refresh_neighbourhood(lc_Resident *res, int x, int y, int z)
{
  const lc_BrickHeader *h = &res->h;
  const int g[3] = {(int)h->grid[0], (int)h->grid[1], (int)h->grid[2]};
  int coarsest = 0, finest = LC_MAX_LEVELS, lv[3][3][3];
  for (int nz = z - 1; nz <= z + 1; nz++)
    for (int ny = y - 1; ny <= y + 1; ny++)
      for (int nx = x - 1; nx <= x + 1; nx++) {
        int *l = &lv[nz - z + 1][ny - y + 1][nx - x + 1];
        *l = -1;
        if (nx < 0 || ny < 0 || nz < 0 || nx >= g[0] || ny >= g[1] || nz >= g[2]) continue;
        uint32_t n = (uint32_t)(nx + g[0] * (ny + g[1] * nz));
        *l = blend_level(res, n);
        const int both[2] = {*l, res->levels[n]};
        for (int k = 0; k < 2; k++) {
          coarsest = both[k] > coarsest ? both[k] : coarsest;
          finest = both[k] < finest ? both[k] : finest;
        }
      }
  int margin[3];
  ii_margins(lv, margin);
  uint32_t i = (uint32_t)(x + g[0] * (y + g[1] * z));
  res->refs[i].level = (lc_u32)res->levels[i] | (lc_u32)blend_level(res, i) << 8;
  res->refs[i].margin_levels = (lc_u32)margin[0] | (lc_u32)margin[1] << 8 | (lc_u32)margin[2] << 16;
  res->refs[i].uniform = coarsest == finest;
  ii_groups(lv, g, (const int[3]){x, y, z}, res->refs[i].group_blend);
  cell_reach(res, g, x, y, z, blend_level(res, i), &res->reach[i]);
}

/* Marks block i and its 26 neighbours for a table rewrite. */
static void mark_neighbourhood(lc_Resident *res, uint32_t i)
{
  const uint32_t *g = res->h.grid;
  const int x = (int)(i % g[0]), y = (int)(i / g[0] % g[1]), z = (int)(i / g[0] / g[1]);
  for (int nz = z - 1; nz <= z + 1; nz++)
    for (int ny = y - 1; ny <= y + 1; ny++)
      for (int nx = x - 1; nx <= x + 1; nx++)
        if (nx >= 0 && ny >= 0 && nz >= 0 && nx < (int)g[0] && ny < (int)g[1] && nz < (int)g[2])
          res->dirty[(uint32_t)nx + g[0] * ((uint32_t)ny + g[1] * (uint32_t)nz)] = 1;
}

static int check_device_room(const lc_Resident *res, uint64_t bytes, lc_Err *err)
{
  const lc_CLContext *cl = res->cl;
  if (bytes <= cl->max_alloc && bytes <= cl->global_mem) return LC_OK;
  return lc_fail(err, LC_E_NOMEM, "the selection needs an atlas of %llu bytes; the device %s allows %llu "
                 "per buffer (%llu in all)", (unsigned long long)bytes, cl->device_name,
                 (unsigned long long)cl->max_alloc, (unsigned long long)cl->global_mem);
}

/* The per-block state for a volume of b's shape, every block at no level yet
   (LC_LEVEL_CULLED marks "nothing placed"). */
static int allocate_tables(lc_Resident *res, const lc_Brick *b, lc_Err *err)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  res->h = *h;
  res->levels = malloc(h->nblocks);
  res->refs = calloc(h->nblocks, sizeof *res->refs);
  res->culled = calloc(h->nblocks, 1);
  res->cells = malloc(sizeof *res->cells * h->nblocks);
  res->reach = malloc(sizeof *res->reach * h->nblocks);
  res->rows = malloc(sizeof *res->rows);
  res->dirty = calloc(h->nblocks, 1);
  res->placed = malloc(h->nblocks);
  res->changed = malloc(sizeof *res->changed * h->nblocks);
  res->pending = malloc(sizeof *res->pending * h->nblocks);
  res->requests = malloc(sizeof *res->requests * 3 * (size_t)h->nblocks);
  res->stage = malloc(STAGE_BYTES);
  res->probed = calloc(h->nblocks, sizeof *res->probed);
  res->moves = malloc(sizeof *res->moves * h->nblocks);
  if (!res->levels || !res->refs || !res->culled || !res->cells || !res->reach || !res->rows || !res->dirty || !res->placed || !res->changed ||
      !res->pending || !res->requests || !res->stage || !res->probed || !res->moves)
    return lc_fail(err, LC_E_NOMEM, "out of memory for the tables of %u blocks", h->nblocks);
  memset(res->levels, LC_LEVEL_CULLED, h->nblocks);
  return LC_OK;
}

/* Bytes of one L0 slot of the atlas. */
static uint64_t slot_bytes_of(const lc_BrickHeader *h)
{
  return lc_level_cells(h->block, 0) * lc_voxel_size(h->stored_type);
}

/* The fewest atlas slots that hold a brick of `levels` per block. */
static uint32_t slots_for(const lc_BrickHeader *h, const uint8_t *levels)
{
  uint32_t count[LC_MAX_LEVELS] = {0};
  for (uint32_t i = 0; i < h->nblocks; i++) count[levels[i]]++;
  return lc_atlas_slots_for(count, h->block, (int)h->levels);
}

/* A new, empty atlas with room for `levels` (one per block) and a quarter
   more, so the next frames' refinements fit without making it anew (no more
   than cap bytes unless the levels alone need it: then exactly them; the
   exact size too when the device has no room for more), and a device table; the
   old atlas is released first, so at most one is ever held. */
static int new_atlas(lc_Resident *res, const uint8_t *levels, uint64_t cap, lc_Err *err)
{
  const lc_BrickHeader *h = &res->h;
  const uint64_t slot_bytes = slot_bytes_of(h);
  uint32_t slots = slots_for(h, levels);
  /* A quarter more for the next frames' refinements, but under a cap only
     what its whole slots leave: the LOD budget fit keeps the selection's slots
     within budget_mb, and the atlas never goes a byte beyond it. With no room
     left a change is compacted first, else the atlas is made anew; that one
     always fits, since bricks placed finest first pack exactly. */
  uint64_t roomy = (uint64_t)slots + slots / 4 + 1;
  if (cap > 0 && roomy * slot_bytes > cap) roomy = cap / slot_bytes > slots ? cap / slot_bytes : slots;
  /* Atlas offsets are 32-bit voxel counts (lc_BrickRef). */
  if (check_device_room(res, roomy * slot_bytes, NULL) == LC_OK && roomy * lc_level_cells(h->block, 0) <= UINT32_MAX)
    slots = (uint32_t)roomy;
  uint64_t bytes = (uint64_t)slots * slot_bytes;
  int rc = check_device_room(res, bytes, err);
  if (rc != LC_OK) return rc;
  if (res->atlas_buf) clReleaseMemObject(res->atlas_buf);
  if (res->table_buf) clReleaseMemObject(res->table_buf);
  lc_atlas_free(res->atlas);
  res->atlas_buf = res->table_buf = NULL;
  memset(res->levels, LC_LEVEL_CULLED, h->nblocks);
  if (!(res->atlas = lc_atlas_new(slots, h->block, (int)h->levels)))
    return lc_fail(err, LC_E_NOMEM, "out of memory for an atlas of %llu bytes", (unsigned long long)bytes);
  cl_int status;
  res->atlas_buf = clCreateBuffer(res->cl->context, CL_MEM_READ_ONLY, (size_t)bytes, NULL, &status);
  if ((rc = lc_cl_check(status, "atlas buffer", err)) != LC_OK) return rc;
  res->table_buf = clCreateBuffer(res->cl->context, CL_MEM_READ_ONLY, sizeof *res->refs * h->nblocks, NULL, &status);
  if ((rc = lc_cl_check(status, "brick table buffer", err)) != LC_OK) return rc;
  res->atlas_bytes = bytes;
  return LC_OK;
}

/* The level to place for block i: the wanted one in complete mode; in
   progressive mode the finest cached level at or above it (the pinned levels,
   never evicted, make sure there is one), held in res->probed[i] until its
   upload when the block changes. Only the wanted level counts a hit or a miss. */
static int level_to_place(lc_Resident *res, lc_Stream *stream, const lc_Brick *b, uint32_t i, int wanted,
                          int progressive)
{
  if (!progressive) return wanted;
  const uint32_t entry = lc_brick_entry_of(b, i);
  const int pinned = lc_stream_pinned_level(stream);
  for (int k = wanted; k < pinned; k++) {
    const lc_BrickKey key = {entry, (uint32_t)k};
    const void *data = lc_stream_acquire(stream, key, k != wanted);
    if (!data) continue;
    if (k == res->levels[i]) lc_stream_release(stream, key);
    else res->probed[i] = data;
    return k;
  }
  return wanted > pinned ? wanted : pinned;
}

/* Lets go of the progressive choices no upload took (after a failure). */
static void release_probed(lc_Resident *res, const lc_Brick *b, lc_Stream *stream)
{
  for (uint32_t i = 0; i < res->h.nblocks; i++)
    if (res->probed[i]) {
      lc_stream_release(stream, (lc_BrickKey){lc_brick_entry_of(b, i), res->placed[i]});
      res->probed[i] = NULL;
    }
}

/* Frees the changed blocks' bricks. */
static void unplace_changed(lc_Resident *res, uint32_t nchanged)
{
  for (uint32_t c = 0; c < nchanged; c++) {
    uint32_t i = res->changed[c];
    if (res->levels[i] != LC_LEVEL_CULLED) lc_atlas_release(res->atlas, res->refs[i].offset, res->levels[i]);
    res->levels[i] = LC_LEVEL_CULLED;
  }
}

/* Frees the changed blocks' bricks, then allocates their new levels finest
   first (a release may merge buddies, so coarser bricks fit into what finer
   ones left). Returns 0, or -1 when the atlas has no room, with the changed
   blocks' bricks all freed. */
static int place_bricks(lc_Resident *res, const uint8_t *placed, uint32_t nchanged)
{
  unplace_changed(res, nchanged);
  for (int k = 0; k < (int)res->h.levels; k++)
    for (uint32_t c = 0; c < nchanged; c++) {
      uint32_t i = res->changed[c];
      if (placed[i] != k) continue;
      int64_t offset = lc_atlas_alloc(res->atlas, k);
      if (offset < 0) {
        unplace_changed(res, nchanged);
        return -1;
      }
      res->refs[i].offset = (lc_u32)offset; /* the rest of the entry when the table is written */
      res->levels[i] = (uint8_t)k;
    }
  return 0;
}

/* Whether the changed blocks' placed levels fit the atlas's free voxels (with
   the changed blocks' bricks freed): then compaction may make room for them. */
static int fits_after_compaction(const lc_Resident *res, uint32_t nchanged)
{
  uint64_t need = 0;
  for (uint32_t c = 0; c < nchanged; c++) need += lc_level_cells(res->h.block, res->placed[res->changed[c]]);
  return lc_atlas_used(res->atlas) + need <= lc_atlas_capacity(res->atlas);
}

/* Slides every placed brick down the device atlas (one copy within the buffer
   each, in address order, so a copy never overwrites a brick still to move)
   and marks the moved blocks' table entries. Returns LC_OK; 1 when the plan
   failed and the atlas must be made anew; or a device error. */
static int compact(lc_Resident *res, lc_ResidentStats *st, lc_Err *err)
{
  uint32_t n = 0;
  for (uint32_t i = 0; i < res->h.nblocks; i++)
    if (res->levels[i] != LC_LEVEL_CULLED)
      res->moves[n++] = (lc_AtlasMove){.from = res->refs[i].offset, .level = res->levels[i], .id = i};
  if (lc_atlas_compact(res->atlas, res->moves, n) != 0) return 1;
  const size_t elem = lc_voxel_size(res->h.stored_type);
  cl_int status = CL_SUCCESS;
  for (uint32_t m = 0; m < n && status == CL_SUCCESS; m++) {
    const lc_AtlasMove *mv = &res->moves[m];
    if (mv->to == mv->from) continue;
    const size_t bytes = (size_t)lc_brick_level_bytes(&res->h, mv->level);
    status = clEnqueueCopyBuffer(res->cl->queue, res->atlas_buf, res->atlas_buf, (size_t)mv->from * elem,
                                 (size_t)mv->to * elem, bytes, 0, NULL, NULL);
    res->refs[mv->id].offset = mv->to;
    res->dirty[mv->id] = 1;
    st->bricks_moved++;
    st->bytes_moved += bytes;
  }
  cl_int done = clFinish(res->cl->queue);
  st->compacted = 1;
  return lc_cl_check(status != CL_SUCCESS ? status : done, "moving bricks down the atlas", err);
}

/* The stage: bytes [0, used) are in writes not finished yet, [used, used +
   run) the run of neighbours being gathered, bound for atlas byte `at`. */
typedef struct Stage {
  size_t used, run, at;
} Stage;

/* Queues the gathered run's write. */
static int write_run(lc_Resident *res, Stage *sg, lc_ResidentStats *st, lc_Err *err)
{
  if (sg->run == 0) return LC_OK;
  cl_int status = clEnqueueWriteBuffer(res->cl->queue, res->atlas_buf, CL_FALSE, sg->at, sg->run,
                                       res->stage + sg->used, 0, NULL, NULL);
  sg->used += sg->run;
  sg->run = 0;
  st->writes++;
  return lc_cl_check(status, "writing bricks", err);
}

/* Queues the run and waits for every write, so the stage can be filled anew. */
static int finish_stage(lc_Resident *res, Stage *sg, lc_ResidentStats *st, lc_Err *err)
{
  int rc = write_run(res, sg, st, err);
  cl_int done = clFinish(res->cl->queue);
  sg->used = 0;
  return rc != LC_OK ? rc : lc_cl_check(done, "writing bricks", err);
}

/* Writes the changed blocks' bricks in atlas order, runs of neighbours
   through the stage in one write; a brick not cached yet is waited for (its
   request was queued by the caller, so the workers are on it already). */
static int write_bricks(lc_Resident *res, const lc_Brick *b, lc_Stream *stream, uint32_t nchanged,
                        lc_ResidentStats *st, lc_Err *err)
{
  const size_t elem = lc_voxel_size(res->h.stored_type);
  for (uint32_t c = 0; c < nchanged; c++)
    res->moves[c] = (lc_AtlasMove){.from = res->refs[res->changed[c]].offset, .id = res->changed[c]};
  lc_atlas_sort_moves(res->moves, nchanged);
  Stage sg = {0};
  int rc = LC_OK;
  for (uint32_t c = 0; c < nchanged && rc == LC_OK; c++) {
    const uint32_t i = res->moves[c].id;
    const lc_BrickKey key = {lc_brick_entry_of(b, i), res->levels[i]};
    const void *data = res->probed[i];
    res->probed[i] = NULL;
    if (!data) data = lc_stream_acquire(stream, key, 0);
    if (!data && (rc = lc_stream_wait(stream, key, &data, err)) != LC_OK) break;
    const size_t n = (size_t)lc_brick_level_bytes(&res->h, (int)key.level), to = (size_t)res->refs[i].offset * elem;
    if (sg.used + sg.run + n > STAGE_BYTES) rc = finish_stage(res, &sg, st, err);
    else if (sg.run > 0 && sg.at + sg.run != to) rc = write_run(res, &sg, st, err);
    if (sg.run == 0) sg.at = to;
    memcpy(res->stage + sg.used + sg.run, data, n);
    brick_cell_ranges(data, (int)(res->h.block >> key.level), res->h.stored_type, res->rows, &res->cells[i]);
    sg.run += n;
    lc_stream_release(stream, key);
    st->blocks_uploaded++;
    st->bytes_uploaded += n;
  }
  int done = finish_stage(res, &sg, st, err);
  return rc != LC_OK ? rc : done;
}

/* Refreshes the marked table entries and writes each run of consecutive ones. */
static int write_table(lc_Resident *res, lc_ResidentStats *st, lc_Err *err)
{
  const lc_BrickHeader *h = &res->h;
  for (uint32_t i = 0; i < h->nblocks; i++)
    if (res->dirty[i])
      refresh_neighbourhood(res, (int)(i % h->grid[0]), (int)(i / h->grid[0] % h->grid[1]),
                            (int)(i / h->grid[0] / h->grid[1]));
  cl_int status = CL_SUCCESS;
  for (uint32_t i = 0; i < h->nblocks && status == CL_SUCCESS;) {
    if (!res->dirty[i]) {
      i++;
      continue;
    }
    uint32_t end = i;
    while (end < h->nblocks && res->dirty[end]) res->dirty[end++] = 0;
    status = clEnqueueWriteBuffer(res->cl->queue, res->table_buf, CL_FALSE, sizeof *res->refs * i,
                                  sizeof *res->refs * (end - i), res->refs + i, 0, NULL, NULL);
    st->table_writes += end - i;
    i = end;
  }
  cl_int done = clFinish(res->cl->queue);
  return lc_cl_check(status != CL_SUCCESS ? status : done, "writing the brick table", err);
}

/* Highest priority first, then lower block index (a deterministic order). */
static int by_priority(const void *pa, const void *pb)
{
  const Pending *a = pa, *b = pb;
  if (a->priority != b->priority) return a->priority > b->priority ? -1 : 1;
  return a->block < b->block ? -1 : a->block > b->block;
}

/* The blocks whose placed level differs from what the atlas holds, highest
   priority first, into res->changed; returns their count. */
static uint32_t collect_changed(lc_Resident *res, const lc_ResidentFrame *f)
{
  uint32_t count = 0;
  for (uint32_t i = 0; i < res->h.nblocks; i++)
    if (res->placed[i] != res->levels[i]) res->pending[count++] = (Pending){f->priority[i], i};
  qsort(res->pending, count, sizeof *res->pending, by_priority);
  for (uint32_t c = 0; c < count; c++) res->changed[c] = res->pending[c].block;
  return count;
}

/* Asks the workers for what this update uploads (the changed blocks' placed
   levels: in complete mode the render thread waits for them) and for what it
   shows coarser for now (progressive mode's missing wanted levels), then for
   the frames to come (at most nblocks of them). Cached keys are refused there. */
static void request_levels(lc_Resident *res, const lc_Brick *b, lc_Stream *stream, uint32_t nchanged,
                           const lc_ResidentFrame *f)
{
  uint32_t n = 0;
  for (uint32_t c = 0; c < nchanged; c++) {
    uint32_t i = res->changed[c];
    res->requests[n++] = (lc_StreamRequest){{lc_brick_entry_of(b, i), res->placed[i]}, f->priority[i]};
  }
  for (uint32_t i = 0; i < res->h.nblocks; i++)
    if (res->placed[i] != f->wanted[i])
      res->requests[n++] = (lc_StreamRequest){{lc_brick_entry_of(b, i), f->wanted[i]}, f->priority[i]};
  uint32_t extra = f->nprefetch < res->h.nblocks ? f->nprefetch : res->h.nblocks;
  if (extra) memcpy(res->requests + n, f->prefetch, sizeof *res->requests * extra);
  lc_stream_request(stream, res->requests, n + extra);
}

/* Places and uploads the changed blocks; when the atlas is too fragmented for
   them, compacts it once; when it has no room, or is larger than f's cap,
   makes a new one sized for the wanted selection and places every block. */
static int move_bricks(lc_Resident *res, const lc_Brick *b, lc_Stream *stream, const lc_ResidentFrame *f,
                       lc_ResidentStats *st, lc_Err *err)
{
  uint32_t nchanged = collect_changed(res, f);
  /* An atlas made under a larger cap (the budget was lowered) is made anew,
     unless the wanted selection alone is as large (no budget fitted it). */
  const int keep = res->atlas && (f->atlas_cap == 0 || res->atlas_bytes <= f->atlas_cap ||
                                  res->atlas_bytes <= slots_for(&res->h, f->wanted) * slot_bytes_of(&res->h));
  int placed = keep && place_bricks(res, res->placed, nchanged) == 0;
  if (!placed && keep && fits_after_compaction(res, nchanged)) {
    int rc = compact(res, st, err);
    if (rc < 0) return rc;
    placed = rc == LC_OK && place_bricks(res, res->placed, nchanged) == 0;
  }
  if (!placed) {
    int rc = new_atlas(res, f->wanted, f->atlas_cap, err);
    if (rc != LC_OK) return rc;
    st->rebuilt = 1;
    /* Every block moves now: hold a level for those whose choice was the level
       they had, and so was not held. */
    for (uint32_t i = 0; i < res->h.nblocks && f->progressive; i++)
      if (!res->probed[i]) res->placed[i] = (uint8_t)level_to_place(res, stream, b, i, f->wanted[i], 1);
    nchanged = collect_changed(res, f);
    if (place_bricks(res, res->placed, nchanged) != 0)
      return lc_fail(err, LC_E_NOMEM, "atlas allocation failed for %u blocks", nchanged);
  }
  request_levels(res, b, stream, nchanged, f);
  for (uint32_t c = 0; c < nchanged; c++) mark_neighbourhood(res, res->changed[c]);
  int rc = write_bricks(res, b, stream, nchanged, st, err);
  return rc == LC_OK ? write_table(res, st, err) : rc;
}

int lc_resident_update(lc_Resident *res, const lc_Brick *b, lc_Stream *stream, const lc_ResidentFrame *f,
                       lc_ResidentStats *stats, lc_Err *err)
{
  lc_ResidentStats st = {0};
  int rc = LC_OK;
  if (res->brick_id != lc_brick_id(b)) {
    clear(res);
    if ((rc = allocate_tables(res, b, err)) == LC_OK) res->brick_id = lc_brick_id(b);
  }
  const uint32_t n = res->h.nblocks;
  for (uint32_t i = 0; i < n && rc == LC_OK; i++) {
    const uint8_t culled = f->culled && f->culled[i];
    if (culled == res->culled[i]) continue;
    res->culled[i] = culled; /* the neighbours' II weights change */
    mark_neighbourhood(res, i);
  }
  if (rc == LC_OK) {
    for (uint32_t i = 0; i < n; i++)
      res->placed[i] = f->wanted[i] == res->levels[i]
                           ? f->wanted[i]
                           : (uint8_t)level_to_place(res, stream, b, i, f->wanted[i], f->progressive);
    rc = move_bricks(res, b, stream, f, &st, err);
  }
  if (rc != LC_OK) {
    if (res->probed) release_probed(res, b, stream);
    clear(res);
  } else {
    for (uint32_t i = 0; i < n; i++) st.at_wanted += res->levels[i] == f->wanted[i];
    st.atlas_bytes = res->atlas_bytes;
    st.atlas_used = lc_atlas_used(res->atlas) * lc_voxel_size(res->h.stored_type);
    st.fragmentation = lc_atlas_fragmentation(res->atlas);
  }
  if (stats) *stats = st;
  return rc;
}
