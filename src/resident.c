#include "resident.h"

#include <stdlib.h>
#include <string.h>

#include "../kernels/lc_shared.h"
#include "atlas.h"

_Static_assert(sizeof(lc_BrickRef) == 16, "lc_BrickRef layout: four u32 as the kernel reads them");

struct lc_Resident {
  const lc_CLContext *cl;
  uint64_t brick_id;            /* the volume resident; 0 when empty */
  lc_BrickHeader h;
  uint8_t *levels;              /* per block: the level in the atlas */
  lc_BrickRef *refs;            /* host copy of the device table */
  uint32_t *lo, *hi;            /* per block: value range over its 27-neighbourhood */
  uint8_t *dirty;               /* per block: table entry to rewrite (scratch) */
  lc_Atlas *atlas;
  cl_mem atlas_buf, table_buf;
  uint64_t atlas_bytes;
  uint8_t *staging;             /* bricks on their way to the device */
  size_t staging_bytes;
  lc_BrickReader *reader;
};

lc_Resident *lc_resident_new(const lc_CLContext *cl)
{
  lc_Resident *res = calloc(1, sizeof *res);
  if (res && !(res->reader = lc_brick_reader_new())) {
    free(res);
    return NULL;
  }
  if (res) res->cl = cl;
  return res;
}

/* Back to empty, keeping the reader and the staging buffer. */
static void clear(lc_Resident *res)
{
  if (res->atlas_buf) clReleaseMemObject(res->atlas_buf);
  if (res->table_buf) clReleaseMemObject(res->table_buf);
  lc_atlas_free(res->atlas);
  free(res->levels);
  free(res->refs);
  free(res->lo);
  free(res->hi);
  free(res->dirty);
  res->atlas_buf = res->table_buf = NULL;
  res->atlas = NULL;
  res->levels = NULL, res->refs = NULL, res->lo = NULL, res->hi = NULL, res->dirty = NULL;
  res->brick_id = 0;
  res->atlas_bytes = 0;
}

void lc_resident_free(lc_Resident *res)
{
  if (!res) return;
  clear(res);
  free(res->staging);
  lc_brick_reader_free(res->reader);
  free(res);
}

cl_mem lc_resident_atlas(const lc_Resident *res) { return res->atlas_buf; }
cl_mem lc_resident_table(const lc_Resident *res) { return res->table_buf; }

void lc_resident_value_ranges(const lc_Resident *res, const uint32_t **lo, const uint32_t **hi)
{
  *lo = res->lo;
  *hi = res->hi;
}

static int reserve_staging(lc_Resident *res, size_t bytes, lc_Err *err)
{
  if (bytes <= res->staging_bytes) return LC_OK;
  uint8_t *grown = realloc(res->staging, bytes);
  if (!grown) return lc_fail(err, LC_E_NOMEM, "out of memory for %zu bytes of bricks", bytes);
  res->staging = grown;
  res->staging_bytes = bytes;
  return LC_OK;
}

/* One pass over the 27-neighbourhood of block (x, y, z) gives both what II needs
   (the smallest and largest brick edge around, so the kernel knows where all 8
   blocks matter and where plain trilinear suffices) and what empty-space
   skipping needs (the value range reconstruction can mix there). */
static void refresh_neighbourhood(lc_Resident *res, const lc_Brick *b, int x, int y, int z)
{
  const lc_BrickHeader *h = &res->h;
  const int g[3] = {(int)h->grid[0], (int)h->grid[1], (int)h->grid[2]};
  int coarsest = 0, finest = LC_MAX_LEVELS;
  uint32_t lo = UINT32_MAX, hi = 0;
  for (int nz = z - 1; nz <= z + 1; nz++)
    for (int ny = y - 1; ny <= y + 1; ny++)
      for (int nx = x - 1; nx <= x + 1; nx++) {
        if (nx < 0 || ny < 0 || nz < 0 || nx >= g[0] || ny >= g[1] || nz >= g[2]) continue;
        uint32_t n = (uint32_t)(nx + g[0] * (ny + g[1] * nz));
        int l = res->levels[n];
        coarsest = l > coarsest ? l : coarsest;
        finest = l < finest ? l : finest;
        const lc_BlockMeta *m = lc_brick_block(b, lc_brick_entry_of(b, n));
        lo = m->min < lo ? m->min : lo;
        hi = m->max > hi ? m->max : hi;
      }
  uint32_t i = (uint32_t)(x + g[0] * (y + g[1] * z));
  res->refs[i].coarsest_near = h->block >> coarsest;
  res->refs[i].finest_near = h->block >> finest;
  res->lo[i] = lo;
  res->hi[i] = hi;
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

/* Places every block's level in a new atlas sized for exactly this selection
   (largest bricks first, so they pack without gaps) and uploads it whole. */
static int rebuild(lc_Resident *res, const lc_Brick *b, const uint8_t *levels, lc_ResidentStats *st, lc_Err *err)
{
  clear(res);
  const lc_BrickHeader *h = lc_brick_header(b);
  const size_t elem = lc_voxel_size(h->stored_type);
  uint32_t count[LC_MAX_LEVELS] = {0};
  for (uint32_t i = 0; i < h->nblocks; i++) count[levels[i]]++;
  uint32_t slots = lc_atlas_slots_for(count, h->block, (int)h->levels);
  uint64_t bytes = (uint64_t)slots * lc_level_cells(h->block, 0) * elem;
  int rc = check_device_room(res, bytes, err);
  if (rc != LC_OK) return rc;
  res->h = *h;
  res->atlas = lc_atlas_new(slots, h->block, (int)h->levels);
  res->levels = malloc(h->nblocks);
  res->refs = malloc(sizeof *res->refs * h->nblocks);
  res->lo = malloc(sizeof *res->lo * h->nblocks);
  res->hi = malloc(sizeof *res->hi * h->nblocks);
  res->dirty = calloc(h->nblocks, 1);
  if (!res->atlas || !res->levels || !res->refs || !res->lo || !res->hi || !res->dirty ||
      reserve_staging(res, (size_t)bytes, err) != LC_OK) {
    rc = lc_fail(err, LC_E_NOMEM, "out of memory for an atlas of %llu bytes", (unsigned long long)bytes);
    goto fail;
  }
  memcpy(res->levels, levels, h->nblocks);
  for (int k = 0; k < (int)h->levels; k++)
    for (uint32_t i = 0; i < h->nblocks; i++) {
      if (levels[i] != k) continue;
      int64_t offset = lc_atlas_alloc(res->atlas, k);
      if (offset < 0) {
        rc = lc_fail(err, LC_E_NOMEM, "atlas allocation failed at block %u", i);
        goto fail;
      }
      res->refs[i] = (lc_BrickRef){.offset = (lc_u32)offset, .level = (lc_u32)k};
      rc = lc_brick_read_level(b, res->reader, lc_brick_entry_of(b, i), k, res->staging + (size_t)offset * elem, err);
      if (rc != LC_OK) goto fail;
    }
  for (uint32_t z = 0; z < h->grid[2]; z++)
    for (uint32_t y = 0; y < h->grid[1]; y++)
      for (uint32_t x = 0; x < h->grid[0]; x++) refresh_neighbourhood(res, b, (int)x, (int)y, (int)z);
  cl_int status;
  res->atlas_buf = clCreateBuffer(res->cl->context, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, (size_t)bytes,
                                  res->staging, &status);
  if ((rc = lc_cl_check(status, "atlas buffer", err)) != LC_OK) goto fail;
  res->table_buf = clCreateBuffer(res->cl->context, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR,
                                  sizeof *res->refs * h->nblocks, res->refs, &status);
  if ((rc = lc_cl_check(status, "brick table buffer", err)) != LC_OK) goto fail;
  res->brick_id = lc_brick_id(b);
  res->atlas_bytes = bytes;
  /* The whole-atlas staging copy is not needed again: later updates stage only
     the bricks that change. */
  free(res->staging);
  res->staging = NULL;
  res->staging_bytes = 0;
  *st = (lc_ResidentStats){.bricks_read = h->nblocks, .atlas_writes = 1, .table_writes = h->nblocks,
                           .rebuilt = 1, .atlas_bytes = bytes};
  return LC_OK;
fail:
  clear(res);
  return rc;
}

/* Frees the changed blocks' bricks, then places their new levels finest first
   (each release may merge buddies, so coarser bricks fit into what finer ones
   left). Returns 0, or -1 when the atlas has no room: the caller rebuilds. */
static int replace_bricks(lc_Resident *res, const uint8_t *levels, const uint32_t *changed, uint32_t nchanged)
{
  for (uint32_t c = 0; c < nchanged; c++) {
    uint32_t i = changed[c];
    lc_atlas_release(res->atlas, res->refs[i].offset, res->levels[i]);
  }
  for (int k = 0; k < (int)res->h.levels; k++)
    for (uint32_t c = 0; c < nchanged; c++) {
      uint32_t i = changed[c];
      if (levels[i] != k) continue;
      int64_t offset = lc_atlas_alloc(res->atlas, k);
      if (offset < 0) return -1;
      res->refs[i].offset = (lc_u32)offset;
      res->refs[i].level = (lc_u32)k;
      res->levels[i] = (uint8_t)k;
    }
  return 0;
}

/* Reads the changed bricks and writes each to its range of the device atlas. */
static int write_bricks(lc_Resident *res, const lc_Brick *b, const uint32_t *changed, uint32_t nchanged,
                        lc_ResidentStats *st, lc_Err *err)
{
  const size_t elem = lc_voxel_size(res->h.stored_type);
  size_t total = 0;
  for (uint32_t c = 0; c < nchanged; c++) total += (size_t)lc_brick_level_bytes(&res->h, res->levels[changed[c]]);
  int rc = reserve_staging(res, total, err);
  cl_int status = CL_SUCCESS;
  size_t at = 0;
  for (uint32_t c = 0; c < nchanged && rc == LC_OK; c++) {
    uint32_t i = changed[c];
    size_t n = (size_t)lc_brick_level_bytes(&res->h, res->levels[i]);
    rc = lc_brick_read_level(b, res->reader, lc_brick_entry_of(b, i), res->levels[i], res->staging + at, err);
    if (rc != LC_OK) break;
    status = clEnqueueWriteBuffer(res->cl->queue, res->atlas_buf, CL_FALSE, (size_t)res->refs[i].offset * elem, n,
                                  res->staging + at, 0, NULL, NULL);
    if ((rc = lc_cl_check(status, "writing a brick", err)) != LC_OK) break;
    st->bricks_read++;
    st->atlas_writes++;
    at += n;
  }
  /* The staging bytes must stay put until the non-blocking writes are done. */
  status = clFinish(res->cl->queue);
  return rc != LC_OK ? rc : lc_cl_check(status, "writing bricks", err);
}

/* Refreshes the marked table entries and writes each run of consecutive ones. */
static int write_table(lc_Resident *res, const lc_Brick *b, lc_ResidentStats *st, lc_Err *err)
{
  const lc_BrickHeader *h = &res->h;
  for (uint32_t i = 0; i < h->nblocks; i++)
    if (res->dirty[i])
      refresh_neighbourhood(res, b, (int)(i % h->grid[0]), (int)(i / h->grid[0] % h->grid[1]),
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

static int update_in_place(lc_Resident *res, const lc_Brick *b, const uint8_t *levels, lc_ResidentStats *st,
                           lc_Err *err)
{
  const uint32_t n = res->h.nblocks;
  uint32_t nchanged = 0;
  for (uint32_t i = 0; i < n; i++) nchanged += levels[i] != res->levels[i];
  if (nchanged == 0) return LC_OK;
  uint32_t *changed = malloc(sizeof *changed * nchanged);
  if (!changed) return lc_fail(err, LC_E_NOMEM, "out of memory");
  for (uint32_t i = 0, c = 0; i < n; i++)
    if (levels[i] != res->levels[i]) {
      changed[c++] = i;
      mark_neighbourhood(res, i);
    }
  int rc;
  if (replace_bricks(res, levels, changed, nchanged) != 0) rc = rebuild(res, b, levels, st, err);
  else if ((rc = write_bricks(res, b, changed, nchanged, st, err)) == LC_OK) rc = write_table(res, b, st, err);
  free(changed);
  return rc;
}

int lc_resident_update(lc_Resident *res, const lc_Brick *b, const uint8_t *levels, lc_ResidentStats *stats,
                       lc_Err *err)
{
  lc_ResidentStats st = {0};
  int rc = res->brick_id == lc_brick_id(b) ? update_in_place(res, b, levels, &st, err)
                                           : rebuild(res, b, levels, &st, err);
  if (rc != LC_OK) clear(res);
  st.atlas_bytes = res->atlas_bytes;
  if (stats) *stats = st;
  return rc;
}
