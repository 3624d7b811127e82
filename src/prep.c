#include "prep.h"

#include <errno.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <zlib.h>
#include <zstd.h>

#include "brickfile.h"
#include "pool.h"
#include "progress.h"
#include "pyramid.h"
#include "zorder.h"

/* The compressed pyramid of one block of the slab being processed. */
typedef struct BlockOutput {
  uint8_t *frames;               /* levels' zstd frames back to back */
  size_t csize[LC_MAX_LEVELS];
  lc_BlockStats stats;
  uint32_t hist[LC_MAX_BINS];
} BlockOutput;

typedef struct WorkerScratch {
  lc_PyramidScratch *pyramid;
  ZSTD_CCtx *cctx;
  void *levels[LC_MAX_LEVELS];
} WorkerScratch;

typedef struct Prep {
  const lc_PrepOptions *opt;
  lc_Source *src;
  lc_BrickHeader h;
  int bytes;                     /* stored voxel width */
  size_t frames_capacity;        /* per block: sum of compressBound over levels */
  void *native[2];               /* slabs as read, double-buffered */
  void *stored;                  /* the slab being processed, in the stored type */
  uint32_t slab_z, slab_nz;      /* its first slice and slice count */
  BlockOutput *outputs;          /* grid[0] * grid[1] */
  WorkerScratch *scratch;
  int nworkers;
  atomic_int compress_failed;
  uint32_t *zindex;              /* row-major block index -> its place in Z-order */
  uint8_t *entry;                /* one encoded table entry */
  FILE *out;                     /* the brick file under its temporary name */
  FILE *data;                    /* frames in slab order, before they are put in Z-order */
  uint64_t data_bytes;
} Prep;

lc_PrepOptions lc_prep_defaults(void)
{
  return (lc_PrepOptions){.block = 16, .bins = 32, .zstd_level = 3, .threads = 0, .progress = 1};
}

int lc_prep_check_options(const lc_PrepOptions *opt, lc_Err *err)
{
  uint32_t b = opt->block;
  if (b != 8 && b != 16 && b != 32 && b != 64)
    return lc_fail(err, LC_E_USAGE, "--block %u: must be 8, 16, 32 or 64", b);
  if (opt->bins < LC_MIN_BINS || opt->bins > LC_MAX_BINS)
    return lc_fail(err, LC_E_USAGE, "--bins %u: must be in %d..%d", opt->bins, LC_MIN_BINS, LC_MAX_BINS);
  if (opt->zstd_level < 1 || opt->zstd_level > 19)
    return lc_fail(err, LC_E_USAGE, "--zstd %d: must be in 1..19", opt->zstd_level);
  if (opt->threads > 256) return lc_fail(err, LC_E_USAGE, "--threads %d: at most 256", opt->threads);
  return LC_OK;
}

static void compress_block(void *ctx, int worker, size_t index)
{
  Prep *p = ctx;
  const lc_BrickHeader *h = &p->h;
  WorkerScratch *w = &p->scratch[worker];
  BlockOutput *out = &p->outputs[index];
  uint32_t bx = (uint32_t)(index % h->grid[0]), by = (uint32_t)(index / h->grid[0]);
  uint32_t pos[3] = {bx, by, p->slab_z / h->block}, ext[3];
  lc_brick_block_extent(h, pos, ext);
  const size_t pitch = h->dims[0], slice_pitch = (size_t)h->dims[0] * h->dims[1];
  const uint8_t *l0 = (const uint8_t *)p->stored + ((size_t)by * h->block * pitch + (size_t)bx * h->block) * p->bytes;
  lc_pyramid_build(w->pyramid, l0, pitch, slice_pitch, ext, p->bytes, h->stored_min, h->stored_max,
                   h->bins, w->levels, &out->stats, out->hist);
  size_t at = 0;
  for (uint32_t k = 0; k < h->levels; k++) {
    size_t n = (size_t)lc_brick_level_bytes(h, (int)k);
    if (p->bytes == 2 && lc_host_big_endian()) lc_swap_bytes(w->levels[k], 2, n / 2);
    size_t c = ZSTD_compress2(w->cctx, out->frames + at, p->frames_capacity - at, w->levels[k], n);
    if (ZSTD_isError(c)) {
      atomic_store(&p->compress_failed, 1);
      return;
    }
    out->csize[k] = c;
    at += c;
  }
}

/* Appends the slab's frames to the data file and writes each block's table
   entry at its Z-order place, with offsets into the data file for now. */
static int write_slab_outputs(Prep *p, lc_Err *err, const char *tmp_path, const char *data_path)
{
  const lc_BrickHeader *h = &p->h;
  const uint64_t entry_bytes = lc_brick_entry_bytes(h->levels, h->bins);
  size_t row = (size_t)h->grid[0] * h->grid[1];
  size_t first = (size_t)(p->slab_z / h->block) * row;
  for (size_t i = 0; i < row; i++) {
    const BlockOutput *out = &p->outputs[i];
    lc_BlockMeta m = {.pos = {(uint32_t)(i % h->grid[0]), (uint32_t)(i / h->grid[0]), p->slab_z / h->block},
                      .min = out->stats.min, .max = out->stats.max, .mean = (float)out->stats.mean};
    size_t total = 0;
    for (uint32_t k = 0; k < h->levels; k++) {
      m.rms[k] = (float)out->stats.rms[k];
      m.offset[k] = p->data_bytes + total;
      m.csize[k] = (uint32_t)out->csize[k];
      total += out->csize[k];
    }
    if (fwrite(out->frames, 1, total, p->data) != total)
      return lc_fail(err, LC_E_IO, "%s: write failed: %s", data_path, strerror(errno));
    p->data_bytes += total;
    lc_brick_encode_entry(h, &m, out->hist, p->entry);
    off_t at = (off_t)(LC_BRICK_HEADER_BYTES + entry_bytes * p->zindex[first + i]);
    if (pwrite(fileno(p->out), p->entry, (size_t)entry_bytes, at) != (ssize_t)entry_bytes)
      return lc_fail(err, LC_E_IO, "%s: write failed: %s", tmp_path, strerror(errno));
  }
  return LC_OK;
}

/* zindex[row-major index] = place in Z-order. */
static int zorder_index(const lc_BrickHeader *h, uint32_t *zindex)
{
  uint32_t *order = malloc(sizeof *order * h->nblocks);
  if (!order || lc_zorder(h->grid, order) != 0) {
    free(order);
    return -1;
  }
  for (uint32_t i = 0; i < h->nblocks; i++) zindex[order[i]] = i;
  free(order);
  return 0;
}

static int setup(Prep *p, const lc_Quant *q, lc_Err *err)
{
  const lc_SourceInfo *in = &p->src->info;
  lc_BrickHeader *h = &p->h;
  const uint32_t B = p->opt->block;
  for (int a = 0; a < 3; a++) {
    h->dims[a] = in->dims[a];
    h->spacing[a] = in->spacing[a];
    h->grid[a] = (in->dims[a] + B - 1) / B;
  }
  h->input_type = in->type;
  h->stored_type = q->stored;
  h->value_min = q->min;
  h->value_max = q->max;
  h->quant_offset = q->offset;
  h->quant_scale = q->scale;
  h->stored_min = q->stored_min;
  h->stored_max = q->stored_max;
  h->block = B;
  h->levels = (uint32_t)lc_levels_for_block(B);
  h->bins = p->opt->bins;
  uint64_t nblocks;
  if (lc_mul3_checked(h->grid[0], h->grid[1], h->grid[2], UINT32_MAX, &nblocks) != 0)
    return lc_fail(err, LC_E_RANGE, "%s: too many blocks for block size %u", in->name, B);
  h->nblocks = (uint32_t)nblocks;
  h->input_bytes = (uint64_t)lc_source_slice_bytes(in) * in->dims[2];
  p->bytes = (int)lc_voxel_size(q->stored);
  for (uint32_t k = 0; k < h->levels; k++)
    p->frames_capacity += ZSTD_compressBound((size_t)lc_brick_level_bytes(h, (int)k));

  size_t row = (size_t)h->grid[0] * h->grid[1];
  size_t slab_voxels = (size_t)in->dims[0] * in->dims[1] * B;
  p->native[0] = malloc(slab_voxels * lc_voxel_size(in->type));
  p->native[1] = malloc(slab_voxels * lc_voxel_size(in->type));
  p->stored = malloc(slab_voxels * (size_t)p->bytes);
  p->outputs = calloc(row, sizeof *p->outputs);
  p->zindex = malloc(sizeof *p->zindex * h->nblocks);
  p->entry = malloc((size_t)lc_brick_entry_bytes(h->levels, h->bins));
  p->nworkers = p->opt->threads > 0 ? p->opt->threads : lc_cpu_count();
  p->scratch = calloc((size_t)p->nworkers, sizeof *p->scratch);
  if (!p->native[0] || !p->native[1] || !p->stored || !p->outputs || !p->zindex || !p->entry ||
      !p->scratch || zorder_index(h, p->zindex) != 0)
    return lc_fail(err, LC_E_NOMEM, "%s: out of memory for a %ux%u slab", in->name, in->dims[0], in->dims[1]);
  for (size_t i = 0; i < row; i++)
    if (!(p->outputs[i].frames = malloc(p->frames_capacity)))
      return lc_fail(err, LC_E_NOMEM, "%s: out of memory for compressed blocks", in->name);
  for (int w = 0; w < p->nworkers; w++) {
    WorkerScratch *s = &p->scratch[w];
    s->pyramid = lc_pyramid_scratch_new(B);
    s->cctx = ZSTD_createCCtx();
    if (!s->pyramid || !s->cctx) return lc_fail(err, LC_E_NOMEM, "out of memory for worker scratch");
    ZSTD_CCtx_setParameter(s->cctx, ZSTD_c_compressionLevel, p->opt->zstd_level);
    ZSTD_CCtx_setParameter(s->cctx, ZSTD_c_checksumFlag, 1);
    for (uint32_t k = 0; k < h->levels; k++)
      if (!(s->levels[k] = malloc((size_t)lc_brick_level_bytes(h, (int)k))))
        return lc_fail(err, LC_E_NOMEM, "out of memory for worker scratch");
  }
  return LC_OK;
}

static void teardown(Prep *p)
{
  if (p->outputs)
    for (size_t i = 0; i < (size_t)p->h.grid[0] * p->h.grid[1]; i++) free(p->outputs[i].frames);
  if (p->scratch)
    for (int w = 0; w < p->nworkers; w++) {
      lc_pyramid_scratch_free(p->scratch[w].pyramid);
      ZSTD_freeCCtx(p->scratch[w].cctx);
      for (int k = 0; k < LC_MAX_LEVELS; k++) free(p->scratch[w].levels[k]);
    }
  free(p->scratch);
  free(p->outputs);
  free(p->native[0]);
  free(p->native[1]);
  free(p->stored);
  free(p->zindex);
  free(p->entry);
  if (p->data) fclose(p->data);
  if (p->out) fclose(p->out);
}

/* The slab pass: slab s+1 is read while the workers compress slab s. */
static int process_slabs(Prep *p, lc_Pool *pool, const lc_Quant *q, const char *tmp_path,
                         const char *data_path, lc_Err *err)
{
  const lc_SourceInfo *in = &p->src->info;
  const uint32_t B = p->h.block, nz = in->dims[2];
  const size_t row = (size_t)p->h.grid[0] * p->h.grid[1];
  const size_t slice_voxels = (size_t)in->dims[0] * in->dims[1];
  lc_Progress bar;
  lc_progress_begin(&bar, "prep", p->opt->progress);
  int cur = 0, rc = lc_source_read(p->src, p->native[0], nz < B ? nz : B, err);
  for (uint32_t z = 0; rc == LC_OK && z < nz; z += B, cur ^= 1) {
    p->slab_z = z;
    p->slab_nz = nz - z < B ? nz - z : B;
    lc_quant_apply(q, in, p->native[cur], slice_voxels * p->slab_nz, p->stored);
    lc_pool_start(pool, compress_block, p, row);
    uint32_t next = z + B;
    if (next < nz) rc = lc_source_read(p->src, p->native[cur ^ 1], nz - next < B ? nz - next : B, err);
    lc_pool_wait(pool);
    if (rc == LC_OK && atomic_load(&p->compress_failed))
      rc = lc_fail(err, LC_E_NOMEM, "%s: zstd compression failed", in->name);
    if (rc == LC_OK) rc = write_slab_outputs(p, err, tmp_path, data_path);
    lc_progress_update(&bar, (uint64_t)(z + p->slab_nz) * lc_source_slice_bytes(in), p->h.input_bytes);
  }
  lc_progress_end(&bar, p->h.input_bytes);
  if (rc == LC_OK && fflush(p->data) != 0)
    rc = lc_fail(err, LC_E_IO, "%s: write failed: %s", data_path, strerror(errno));
  return rc;
}

/* Copies size bytes at offset of the data file to the end of the output. */
static int copy_frames(Prep *p, uint64_t offset, size_t size, uint8_t *buf, lc_Err *err,
                       const char *tmp_path, const char *data_path)
{
  if (fseeko(p->data, (off_t)offset, SEEK_SET) != 0 || fread(buf, 1, size, p->data) != size)
    return lc_fail(err, LC_E_IO, "%s: read back failed", data_path);
  if (fwrite(buf, 1, size, p->out) != size)
    return lc_fail(err, LC_E_IO, "%s: write failed: %s", tmp_path, strerror(errno));
  return LC_OK;
}

/* Walks the table in Z-order: appends each block's frames after the table,
   points its entry at them, and finally writes the header (until then the file
   has no magic and does not open). */
static int assemble(Prep *p, const char *tmp_path, const char *data_path, lc_Err *err)
{
  lc_BrickHeader *h = &p->h;
  const uint64_t entry_bytes = lc_brick_entry_bytes(h->levels, h->bins);
  uint8_t *frames = malloc(p->frames_capacity);
  uint32_t hist[LC_MAX_BINS];
  uint8_t head[LC_BRICK_HEADER_BYTES] = {0};
  const int fd = fileno(p->out);
  int rc = LC_OK;
  if (!frames) return lc_fail(err, LC_E_NOMEM, "out of memory writing %s", tmp_path);
  h->table_offset = LC_BRICK_HEADER_BYTES;
  h->table_bytes = entry_bytes * h->nblocks;
  h->data_offset = h->table_offset + h->table_bytes;
  h->data_bytes = p->data_bytes;
  if (fseeko(p->out, (off_t)h->data_offset, SEEK_SET) != 0) goto write_error;
  uint64_t at = 0;
  uint32_t crc = (uint32_t)crc32(0, NULL, 0);
  for (uint32_t i = 0; i < h->nblocks && rc == LC_OK; i++) {
    off_t entry_at = (off_t)(h->table_offset + entry_bytes * i);
    lc_BlockMeta m;
    if (pread(fd, p->entry, (size_t)entry_bytes, entry_at) != (ssize_t)entry_bytes) goto write_error;
    lc_brick_decode_entry(h, p->entry, &m, hist);
    uint64_t from = m.offset[0];
    size_t size = 0;
    for (uint32_t k = 0; k < h->levels; k++) {
      m.offset[k] = at + size;
      size += m.csize[k];
    }
    rc = copy_frames(p, from, size, frames, err, tmp_path, data_path);
    at += size;
    lc_brick_encode_entry(h, &m, hist, p->entry);
    crc = (uint32_t)crc32(crc, p->entry, (uInt)entry_bytes);
    if (rc == LC_OK && (fflush(p->out) != 0 ||
                        pwrite(fd, p->entry, (size_t)entry_bytes, entry_at) != (ssize_t)entry_bytes))
      goto write_error;
  }
  if (rc != LC_OK) goto done;
  lc_brick_encode_header(h, crc, head);
  if (fflush(p->out) != 0 || pwrite(fd, head, sizeof head, 0) != (ssize_t)sizeof head || fsync(fd) != 0)
    goto write_error;
  goto done;
write_error:
  rc = lc_fail(err, LC_E_IO, "%s: write failed: %s", tmp_path, strerror(errno));
done:
  free(frames);
  return rc;
}

int lc_prep(lc_Source *src, const char *out_path, const lc_PrepOptions *opt, lc_PrepStats *stats,
            lc_Err *err)
{
  char tmp_path[1100], data_path[1100];
  Prep p = {.opt = opt, .src = src};
  lc_Pool *pool = NULL;
  lc_Quant q;
  int rc = lc_prep_check_options(opt, err);
  if (rc != LC_OK) return rc;
  snprintf(tmp_path, sizeof tmp_path, "%s.tmp", out_path);
  snprintf(data_path, sizeof data_path, "%s.tmp.data", out_path);
  double t0 = lc_now();

  lc_Progress bar;
  lc_progress_begin(&bar, "scan", opt->progress);
  rc = lc_quant_scan(src, &q, lc_progress_callback, &bar, err);
  lc_progress_end(&bar, (uint64_t)lc_source_slice_bytes(&src->info) * src->info.dims[2]);
  if (rc != LC_OK) return rc;
  double t_scan = lc_now() - t0;

  if ((rc = setup(&p, &q, err)) != LC_OK) goto done;
  if (!(pool = lc_pool_new(p.nworkers))) {
    rc = lc_fail(err, LC_E_NOMEM, "cannot start %d worker threads", p.nworkers);
    goto done;
  }
  p.out = fopen(tmp_path, "w+b");
  p.data = fopen(data_path, "w+b");
  if (!p.out || !p.data) {
    rc = lc_fail(err, LC_E_IO, "%s: cannot create: %s", p.out ? data_path : tmp_path, strerror(errno));
    goto done;
  }
  if ((rc = process_slabs(&p, pool, &q, tmp_path, data_path, err)) != LC_OK) goto done;
  if ((rc = assemble(&p, tmp_path, data_path, err)) != LC_OK) goto done;
  if (fclose(p.out) != 0) {
    p.out = NULL;
    rc = lc_fail(err, LC_E_IO, "%s: write failed: %s", tmp_path, strerror(errno));
    goto done;
  }
  p.out = NULL;
  if (rename(tmp_path, out_path) != 0) {
    rc = lc_fail(err, LC_E_IO, "%s: cannot rename into place: %s", out_path, strerror(errno));
    goto done;
  }
  if (stats) {
    stats->seconds = lc_now() - t0;
    stats->scan_seconds = t_scan;
    stats->input_bytes = p.h.input_bytes;
    stats->file_bytes = p.h.data_offset + p.h.data_bytes;
    stats->nblocks = p.h.nblocks;
    stats->quant = q;
  }
done:
  lc_pool_free(pool);
  teardown(&p);
  remove(data_path);
  if (rc != LC_OK) remove(tmp_path);
  return rc;
}
