/* Preprocessing: streams a source slab by slab (B z-slices at a time), cuts
   each slab into B^3 blocks, builds every block's pyramid and metadata and
   compresses each level on worker threads, and writes each slab's frames at
   their final place as soon as it is done (the block table in Z-order), under
   a temporary name renamed into place at the end. Memory grows with Nx*Ny*B,
   never with Nz. */
#define _GNU_SOURCE /* sync_file_range, where there is one */
#include "lodcast.h"

#include <errno.h>
#include <fcntl.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/uio.h>
#include <unistd.h>
#include <zlib.h>
#define ZSTD_STATIC_LINKING_ONLY /* ZSTD_c_literalCompressionMode (zstd >= 1.5.1) */
#include <zstd.h>

#include "atomic_file.h"
#include "brickfile.h"
#include "clock.h"
#include "pool.h"
#include "progress.h"
#include "pyramid.h"
#include "quantize.h"
#include "source.h"
#include "space.h"
#include "zorder.h"

enum {
  /* Frames of at most this many bytes (levels 1.. of 16^3 blocks) keep their
     literals raw: on frames this small zstd's Huffman tables take half the
     frame's time (1 KiB frames of 512^3 u16: 5.0 -> 2.3 us each) and save
     little (those frames 20 % larger, the file 2.6 %). */
  RAW_LITERALS_BYTES = 2048,
  TABLE_RUN = 2048, /* table entries read back at once for its CRC */
  ENTRY_RUN = 64,   /* at most this many entries of a slab written at once */
  IOV_BATCH = 256,  /* blocks' frames gathered into one write */
  RUN_BLOCKS = 8,   /* a worker claims room for this many blocks' frames at a time */
  HUGE_PAGE = 2 << 20
};

/* A buffer of the slabs (MiBs, touched once by the workers): in huge pages
   where the system grants them, since each first touch of a page costs a
   fault (some 10 us on virtual machines), and 2 MiB pages take 512 times
   fewer. NULL when out of memory; free() frees it. */
static void *slab_alloc(size_t bytes)
{
#ifdef MADV_HUGEPAGE
  if (bytes >= HUGE_PAGE) {
    void *p = NULL;
    if (posix_memalign(&p, HUGE_PAGE, bytes) != 0) return NULL;
    madvise(p, bytes, MADV_HUGEPAGE); /* only advice: without it, small pages */
    return p;
  }
#endif
  return malloc(bytes);
}

/* What one block of a slab contributes: metadata, and where its frames are. */
typedef struct BlockOutput {
  size_t at;                     /* its frames' offset in the slab's frames */
  uint64_t offset;               /* and in the file's data, once placed (place_slab_frames) */
  uint32_t csize[LC_MAX_LEVELS];
  lc_BlockStats stats;
} BlockOutput;

typedef struct Prep Prep;

/* One slab in flight: its voxels as read and its blocks' compressed pyramids.
   Each worker compresses straight into its run of the slab's frames, block
   after block (each block's levels together), so only the memory they fill
   is touched; they are gathered into Z-order as they are written. */
typedef struct Slab {
  Prep *prep;
  void *voxels;                  /* B slices (fewer for the last slab) as read */
  uint32_t z;                    /* its first slice */
  uint8_t *frames;               /* capacity: frames_room(blocks, nworkers) runs */
  atomic_size_t used;            /* runs claimed so far, in bytes */
  BlockOutput *blocks;           /* grid[0] * grid[1], row-major */
  uint32_t *hists;               /* the blocks' histograms, bins each */
} Slab;

typedef struct WorkerScratch {
  lc_PyramidScratch *pyramid;
  /* One context per level: each sees one frame size, so it keeps its
     parameters and tables from block to block instead of rebuilding them. */
  ZSTD_CCtx *cctx[LC_MAX_LEVELS];
  void *levels[LC_MAX_LEVELS];
  /* The worker's run of a slab's frames: its next block's go at run_at. */
  const Slab *run_slab;
  uint32_t run_z;                /* the slab's first slice, since slabs[] hold every other slab */
  uint8_t *run_at, *run_end;
  void *converted;               /* unless identity: the block in the stored type, B^3 */
  /* The frames of the last block of one value (such as the air around a
     scan): blocks of the same value have the same frames, so they skip zstd. */
  int has_constant;
  uint32_t constant_value;
  uint8_t *constant_frames;
  uint32_t constant_csize[LC_MAX_LEVELS];
} WorkerScratch;

struct Prep {
  const lc_PrepOptions *opt;
  lc_Source *src;
  const lc_Quant *q;
  lc_BrickHeader h;
  int bytes;                     /* stored voxel width */
  int identity;                  /* stored voxels are the input's own: no conversion pass */
  size_t frames_capacity;        /* per block: sum of compressBound over levels */
  size_t run_bytes;              /* RUN_BLOCKS * frames_capacity */
  /* Slab s is slabs[s % 2]: the workers go on from slab s to slab s + 1
     while this thread writes slab s and reads slab s + 2. */
  Slab slabs[2];
  size_t slab_bytes;             /* of each slab's voxels */
  WorkerScratch *scratch;
  int nworkers;
  atomic_int compress_failed;
  uint32_t *zindex;              /* row-major block index -> its place in Z-order */
  uint32_t *slab_order;          /* one slab's row-major block indices in Z-order */
  uint8_t *entries;              /* ENTRY_RUN encoded table entries */
  struct iovec *iov;             /* IOV_BATCH pieces of one slab's frames */
  lc_AtomicFile *file;           /* the brick file, under OUT.tmp.XXXXXX until committed; then NULL */
  const char *tmp_path;          /* OUT.tmp.XXXXXX, for messages */
  int out;                       /* file's descriptor: table and frames go by pwrite at their offsets */
  uint64_t data_bytes;           /* frames written so far */
};

lc_PrepOptions lc_prep_defaults(void)
{
  /* zstd level 2: on frames of 8 KiB and less, level 3 spends about 40 % more
     time for files about 0.5 % smaller (measured on 512^3 u16 and bonsai u8). */
  return (lc_PrepOptions){.block = 16, .bins = 32, .zstd_level = 2, .threads = 0, .progress = 1};
}

int lc_prep_check_options(const lc_PrepOptions *opt, lc_Err *err)
{
  if (!lc_block_size_valid(opt->block))
    return lc_fail(err, LC_E_USAGE, "--block %u: must be 8, 16, 32 or 64", opt->block);
  if (opt->bins < LC_MIN_BINS || opt->bins > LC_MAX_BINS)
    return lc_fail(err, LC_E_USAGE, "--bins %u: must be in %d..%d", opt->bins, LC_MIN_BINS, LC_MAX_BINS);
  if (opt->zstd_level < 1 || opt->zstd_level > 19)
    return lc_fail(err, LC_E_USAGE, "--zstd %d: must be in 1..19", opt->zstd_level);
  if (opt->threads > 256) return lc_fail(err, LC_E_USAGE, "--threads %d: at most 256", opt->threads);
  return lc_quant_check_range(&opt->range, err);
}

int lc_prep_parse_range(const char *spec, lc_PrepRange *out, lc_Err *err)
{
  return lc_quant_parse_range(spec, out, err);
}

/* Bytes of a block's frames, all levels together. */
static size_t frames_bytes(const lc_BrickHeader *h, const uint32_t csize[])
{
  size_t total = 0;
  for (uint32_t k = 0; k < h->levels; k++) total += csize[k];
  return total;
}

/* Compresses every level of the block the worker just built into dst
   (frames_capacity), their sizes into out->csize; -1 when zstd fails. */
static int compress_levels(Prep *p, WorkerScratch *w, uint8_t *dst, BlockOutput *out)
{
  const lc_BrickHeader *h = &p->h;
  size_t at = 0;
  for (uint32_t k = 0; k < h->levels; k++) {
    size_t n = (size_t)lc_brick_level_bytes(h, (int)k);
    if (p->bytes == 2 && lc_host_big_endian()) lc_swap_bytes(w->levels[k], 2, n / 2);
    size_t c = ZSTD_compress2(w->cctx[k], dst + at, p->frames_capacity - at, w->levels[k], n);
    if (ZSTD_isError(c)) return -1;
    out->csize[k] = (uint32_t)c;
    at += c;
  }
  return 0;
}

/* Compresses the block just built into dst (frames_capacity), or for a block
   of one value seen last time copies the cached frames; -1 when zstd fails. */
static int block_frames(Prep *p, WorkerScratch *w, uint8_t *dst, BlockOutput *out)
{
  const int constant = out->stats.min == out->stats.max;
  if (constant && w->has_constant && w->constant_value == out->stats.min) {
    memcpy(out->csize, w->constant_csize, sizeof out->csize);
    memcpy(dst, w->constant_frames, frames_bytes(&p->h, out->csize));
    return 0;
  }
  if (compress_levels(p, w, dst, out) != 0) return -1;
  if (constant) {
    memcpy(w->constant_frames, dst, frames_bytes(&p->h, out->csize));
    memcpy(w->constant_csize, out->csize, sizeof out->csize);
    w->has_constant = 1;
    w->constant_value = out->stats.min;
  }
  return 0;
}

/* Runs a slab's frames may need: a worker claims a new run when the rest of
   its run could not hold a block's frames, so every run it leaves behind
   holds more than (RUN_BLOCKS - 1) * frames_capacity bytes of the slab's at
   most blocks * frames_capacity; add one run open per worker, and no slab
   needs more runs than it has blocks. */
static size_t frames_room(size_t blocks, int nworkers)
{
  const size_t runs = blocks / (RUN_BLOCKS - 1) + (size_t)nworkers;
  return runs < blocks ? runs : blocks;
}

/* Where the worker's next block of slab goes: on in its run, or at the start
   of a new run of the slab's frames. */
static uint8_t *frames_at(const Prep *p, Slab *slab, WorkerScratch *w)
{
  if (w->run_slab != slab || w->run_z != slab->z || (size_t)(w->run_end - w->run_at) < p->frames_capacity) {
    w->run_slab = slab;
    w->run_z = slab->z;
    w->run_at = slab->frames + atomic_fetch_add(&slab->used, p->run_bytes);
    w->run_end = w->run_at + p->run_bytes;
  }
  return w->run_at;
}

/* The real voxels of the block whose first voxel is `first` in the slab, in
   the stored type, with their row and slice pitches: in the slab itself, or
   converted into the worker's block (so conversion runs in parallel too). */
static const uint8_t *stored_block(const Prep *p, const Slab *slab, WorkerScratch *w, size_t first,
                                   const uint32_t ext[3], size_t *pitch, size_t *slice_pitch)
{
  const lc_SourceInfo *in = &p->src->info;
  *pitch = in->dims[0];
  *slice_pitch = (size_t)in->dims[0] * in->dims[1];
  if (p->identity) return (const uint8_t *)slab->voxels + first * (size_t)p->bytes;
  const size_t B = p->h.block, in_bytes = lc_voxel_size(in->type);
  for (uint32_t z = 0; z < ext[2]; z++)
    for (uint32_t y = 0; y < ext[1]; y++) {
      size_t at = first + z * *slice_pitch + y * *pitch;
      lc_quant_apply(p->q, in, (const uint8_t *)slab->voxels + at * in_bytes, ext[0],
                     (uint8_t *)w->converted + (z * B + y) * B * (size_t)p->bytes);
    }
  *pitch = B;
  *slice_pitch = B * B;
  return w->converted;
}

/* Job: builds and compresses block `index` of slab `ctx` into the worker's
   run of the slab's frames. */
static void compress_block(void *ctx, int worker, size_t index)
{
  Slab *slab = ctx;
  Prep *p = slab->prep;
  const lc_BrickHeader *h = &p->h;
  WorkerScratch *w = &p->scratch[worker];
  BlockOutput *out = &slab->blocks[index];
  uint32_t bx = (uint32_t)(index % h->grid[0]), by = (uint32_t)(index / h->grid[0]);
  uint32_t pos[3] = {bx, by, slab->z / h->block}, ext[3];
  lc_brick_block_extent(h, pos, ext);
  size_t pitch, slice_pitch;
  const size_t first = (size_t)by * h->block * h->dims[0] + (size_t)bx * h->block;
  const uint8_t *l0 = stored_block(p, slab, w, first, ext, &pitch, &slice_pitch);
  lc_pyramid_build(w->pyramid, l0, pitch, slice_pitch, ext, p->bytes, h->stored_min, h->stored_max,
                   h->bins, w->levels, &out->stats, slab->hists + index * h->bins);
  uint8_t *frames = frames_at(p, slab, w);
  if (block_frames(p, w, frames, out) != 0) {
    atomic_store(&p->compress_failed, 1);
    return;
  }
  out->at = (size_t)(frames - slab->frames);
  w->run_at = frames + frames_bytes(h, out->csize);
}

/* Encodes the table entry of block i of a slab, pointing at its placed frames. */
static void encode_slab_entry(const Prep *p, const Slab *slab, size_t i, uint8_t *buf)
{
  const lc_BrickHeader *h = &p->h;
  const BlockOutput *out = &slab->blocks[i];
  lc_BlockMeta m = {.pos = {(uint32_t)(i % h->grid[0]), (uint32_t)(i / h->grid[0]), slab->z / h->block},
                    .min = out->stats.min, .max = out->stats.max, .mean = (float)out->stats.mean};
  uint64_t at = out->offset;
  for (uint32_t k = 0; k < h->levels; k++) {
    m.rms[k] = (float)out->stats.rms[k];
    m.offset[k] = at;
    m.csize[k] = out->csize[k];
    at += out->csize[k];
  }
  lc_brick_encode_entry(h, &m, slab->hists + i * h->bins, buf);
}

/* Writes n encoded entries at table places place.. */
static int write_entries(const Prep *p, uint32_t place, size_t n, lc_Err *err)
{
  const uint64_t entry_bytes = lc_brick_entry_bytes(p->h.levels, p->h.bins);
  const size_t bytes = (size_t)entry_bytes * n;
  const off_t at = (off_t)(LC_BRICK_HEADER_BYTES + entry_bytes * place);
  if (pwrite(p->out, p->entries, bytes, at) != (ssize_t)bytes)
    return lc_fail(err, LC_E_IO, "%s: write failed: %s", p->tmp_path, strerror(errno));
  return LC_OK;
}

/* 0 when a read or write moved all `want` bytes, else an errno value. */
static int io_status(ssize_t done, size_t want)
{
  return done == (ssize_t)want ? 0 : done < 0 ? errno : EIO;
}

/* Writes the first n pieces, `bytes` in all, at data offset `at`; 0 or an errno value. */
static int write_pieces(const Prep *p, int n, size_t bytes, uint64_t at)
{
  return io_status(pwritev(p->out, p->iov, n, (off_t)(p->h.data_offset + at)), bytes);
}

/* Writes a slab's frames after those of the slabs before it, its blocks in
   Z-order whichever worker finished first (so the file does not depend on the
   thread count), and records where each block's frames went. */
static int place_slab_frames(Prep *p, Slab *slab, lc_Err *err)
{
  const lc_BrickHeader *h = &p->h;
  const size_t row = (size_t)h->grid[0] * h->grid[1];
  const uint64_t start = p->data_bytes;
  uint64_t at = start, batch_at = start;
  int n = 0, e = 0;
  for (size_t j = 0; j < row && !e; j++) {
    BlockOutput *out = &slab->blocks[p->slab_order[j]];
    const size_t size = frames_bytes(h, out->csize);
    uint8_t *frames = slab->frames + out->at;
    out->offset = at;
    at += size;
    if (n > 0 && (uint8_t *)p->iov[n - 1].iov_base + p->iov[n - 1].iov_len == frames) {
      p->iov[n - 1].iov_len += size; /* blocks that finished one after the other: one piece */
      continue;
    }
    if (n == IOV_BATCH) {
      e = write_pieces(p, n, (size_t)(out->offset - batch_at), batch_at);
      n = 0;
      batch_at = out->offset;
    }
    p->iov[n++] = (struct iovec){.iov_base = frames, .iov_len = size};
  }
  if (!e) e = write_pieces(p, n, (size_t)(at - batch_at), batch_at);
  if (e) return lc_fail(err, LC_E_IO, "%s: write failed: %s", p->tmp_path, strerror(e));
#ifdef SYNC_FILE_RANGE_WRITE
  /* Start writing the slab's frames to disk, and wait for all the frames
     before them to be there while the workers compress, so that the final
     fsync has little left to wait for. */
  sync_file_range(p->out, (off_t)(h->data_offset + start), (off_t)(at - start), SYNC_FILE_RANGE_WRITE);
  if (start > 0) /* a length of 0 would mean up to the end of the file */
    sync_file_range(p->out, (off_t)h->data_offset, (off_t)start,
                    SYNC_FILE_RANGE_WAIT_BEFORE | SYNC_FILE_RANGE_WRITE | SYNC_FILE_RANGE_WAIT_AFTER);
#endif
  p->data_bytes = at;
  return LC_OK;
}

/* Writes a slab's frames, then each block's table entry at its Z-order place,
   entries that are neighbours there in one piece. */
static int write_slab_outputs(Prep *p, Slab *slab, lc_Err *err)
{
  const lc_BrickHeader *h = &p->h;
  const size_t entry_bytes = (size_t)lc_brick_entry_bytes(h->levels, h->bins);
  const size_t row = (size_t)h->grid[0] * h->grid[1], first = (size_t)(slab->z / h->block) * row;
  if (place_slab_frames(p, slab, err) != LC_OK) return LC_E_IO;
  uint32_t place = 0;
  size_t pending = 0; /* entries encoded for places place.. */
  int rc = LC_OK;
  for (size_t j = 0; j < row && rc == LC_OK; j++) {
    const size_t i = p->slab_order[j];
    const uint32_t at = p->zindex[first + i];
    if (pending > 0 && (at != place + pending || pending == ENTRY_RUN)) {
      rc = write_entries(p, place, pending, err);
      pending = 0;
    }
    if (pending == 0) place = at;
    encode_slab_entry(p, slab, i, p->entries + pending++ * entry_bytes);
  }
  if (rc == LC_OK) rc = write_entries(p, place, pending, err);
  atomic_store(&slab->used, 0);
  return rc;
}

/* zindex[row-major index] = place in Z-order; slab_order = the blocks of one
   slab in Z-order (the same for every slab, since Morton codes of one z
   differ only in their x and y bits). */
static int zorder_index(const lc_BrickHeader *h, uint32_t *zindex, uint32_t *slab_order)
{
  const uint32_t row = h->grid[0] * h->grid[1];
  uint32_t *order = malloc(sizeof *order * h->nblocks);
  if (!order || lc_zorder(h->grid, order) != 0) {
    free(order);
    return -1;
  }
  uint32_t n = 0;
  for (uint32_t i = 0; i < h->nblocks; i++) {
    zindex[order[i]] = i;
    if (order[i] < row) slab_order[n++] = order[i];
  }
  free(order);
  return 0;
}

static void fill_header(Prep *p)
{
  const lc_SourceInfo *in = &p->src->info;
  const lc_Quant *q = p->q;
  lc_BrickHeader *h = &p->h;
  const uint32_t B = p->opt->block;
  for (int a = 0; a < 3; a++) {
    h->dims[a] = in->dims[a];
    h->spacing[a] = in->spacing[a];
    h->grid[a] = (in->dims[a] + B - 1) / B;
  }
  if (in->oriented) {
    memcpy(h->affine, in->affine, sizeof h->affine);
    memcpy(h->origin, in->origin, sizeof h->origin);
    lc_space_column_norms(h->affine, h->spacing); /* exactly what lc_brick_open compares */
  } else {
    lc_space_default(h->spacing, h->affine, h->origin);
  }
  h->space = in->oriented ? in->space : LC_SPACE_UNKNOWN;
  h->version = LC_BRICK_VERSION;
  h->input_type = in->type;
  h->stored_type = q->stored;
  h->value_min = q->min;
  h->value_max = q->max;
  h->quant_offset = q->offset;
  h->quant_scale = q->scale;
  h->stored_min = q->stored_min;
  h->stored_max = q->stored_max;
  h->range = q->range;
  h->clamp_lo = q->clamp_lo;
  h->clamp_hi = q->clamp_hi;
  h->input_min = q->input_min;
  h->input_max = q->input_max;
  h->clamped_below = q->clamped_below;
  h->clamped_above = q->clamped_above;
  h->block = B;
  h->levels = (uint32_t)lc_levels_for_block(B);
  h->bins = p->opt->bins;
  h->input_bytes = (uint64_t)lc_source_slice_bytes(in) * in->dims[2];
}

static int setup_workers(Prep *p, lc_Err *err)
{
  const lc_BrickHeader *h = &p->h;
  p->scratch = calloc((size_t)p->nworkers, sizeof *p->scratch);
  if (!p->scratch) return lc_fail(err, LC_E_NOMEM, "out of memory for worker scratch");
  for (int w = 0; w < p->nworkers; w++) {
    WorkerScratch *s = &p->scratch[w];
    s->pyramid = lc_pyramid_scratch_new(h->block);
    s->constant_frames = malloc(p->frames_capacity);
    s->converted = p->identity ? NULL : malloc(lc_level_cells(h->block, 0) * (size_t)p->bytes);
    if (!s->pyramid || !s->constant_frames || (!p->identity && !s->converted))
      return lc_fail(err, LC_E_NOMEM, "out of memory for worker scratch");
    for (uint32_t k = 0; k < h->levels; k++) {
      s->cctx[k] = ZSTD_createCCtx();
      s->levels[k] = malloc((size_t)lc_brick_level_bytes(h, (int)k));
      if (!s->cctx[k] || !s->levels[k]) return lc_fail(err, LC_E_NOMEM, "out of memory for worker scratch");
      ZSTD_CCtx_setParameter(s->cctx[k], ZSTD_c_compressionLevel, p->opt->zstd_level);
      ZSTD_CCtx_setParameter(s->cctx[k], ZSTD_c_checksumFlag, 1);
      if (lc_brick_level_bytes(h, (int)k) <= RAW_LITERALS_BYTES)
        ZSTD_CCtx_setParameter(s->cctx[k], ZSTD_c_literalCompressionMode, ZSTD_ps_disable);
    }
  }
  return LC_OK;
}

/* The buffers slabs are read into, which the scan does not need: the workers
   map their pages while it runs (job touch_slab_buffer). */
static int setup_slab_buffers(Prep *p, lc_Err *err)
{
  const lc_SourceInfo *in = &p->src->info;
  p->slab_bytes = (size_t)in->dims[0] * in->dims[1] * p->opt->block * lc_voxel_size(in->type);
  for (int b = 0; b < 2; b++) {
    p->slabs[b].prep = p;
    p->slabs[b].voxels = slab_alloc(p->slab_bytes);
  }
  if (!p->slabs[0].voxels || !p->slabs[1].voxels)
    return lc_fail(err, LC_E_NOMEM, "%s: out of memory for a %ux%u slab", in->name, in->dims[0], in->dims[1]);
  p->nworkers = p->opt->threads > 0 ? p->opt->threads : lc_cpu_count();
  return LC_OK;
}

/* Job: touches slab buffer `index`, since first touches of memory are slow
   (very slow on some virtual machines) and the workers are idle during the scan. */
static void touch_slab_buffer(void *ctx, int worker, size_t index)
{
  Prep *p = ctx;
  (void)worker;
  memset(p->slabs[index].voxels, 0, p->slab_bytes);
}

static int setup(Prep *p, lc_Err *err)
{
  const lc_SourceInfo *in = &p->src->info;
  lc_BrickHeader *h = &p->h;
  fill_header(p);
  uint64_t nblocks;
  if (lc_mul3_checked(h->grid[0], h->grid[1], h->grid[2], UINT32_MAX, &nblocks) != 0)
    return lc_fail(err, LC_E_RANGE, "%s: too many blocks for block size %u", in->name, h->block);
  h->nblocks = (uint32_t)nblocks;
  /* The table's size is known now, so frames can go straight to their place after it. */
  h->table_offset = LC_BRICK_HEADER_BYTES;
  h->table_bytes = lc_brick_entry_bytes(h->levels, h->bins) * h->nblocks;
  h->data_offset = h->table_offset + h->table_bytes;
  p->bytes = (int)lc_voxel_size(p->q->stored);
  p->identity = lc_quant_is_identity(p->q, in);
  for (uint32_t k = 0; k < h->levels; k++)
    p->frames_capacity += ZSTD_compressBound((size_t)lc_brick_level_bytes(h, (int)k));
  p->run_bytes = RUN_BLOCKS * p->frames_capacity;

  size_t row = (size_t)h->grid[0] * h->grid[1];
  int have_outputs = 1;
  for (int b = 0; b < 2; b++) {
    Slab *slab = &p->slabs[b];
    slab->blocks = calloc(row, sizeof *slab->blocks);
    slab->frames = slab_alloc(frames_room(row, p->nworkers) * p->run_bytes);
    slab->hists = malloc(row * h->bins * sizeof *slab->hists);
    have_outputs &= slab->blocks && slab->frames && slab->hists;
  }
  p->zindex = malloc(sizeof *p->zindex * h->nblocks);
  p->slab_order = malloc(sizeof *p->slab_order * row);
  p->entries = malloc((size_t)lc_brick_entry_bytes(h->levels, h->bins) * ENTRY_RUN);
  p->iov = malloc(sizeof *p->iov * IOV_BATCH);
  if (!have_outputs || !p->zindex || !p->slab_order || !p->entries ||
      !p->iov || zorder_index(h, p->zindex, p->slab_order) != 0)
    return lc_fail(err, LC_E_NOMEM, "%s: out of memory for a %ux%u slab", in->name, in->dims[0], in->dims[1]);
  return setup_workers(p, err);
}

static void teardown(Prep *p)
{
  for (int b = 0; b < 2; b++) {
    free(p->slabs[b].voxels);
    free(p->slabs[b].blocks);
    free(p->slabs[b].frames);
    free(p->slabs[b].hists);
  }
  if (p->scratch)
    for (int w = 0; w < p->nworkers; w++) {
      lc_pyramid_scratch_free(p->scratch[w].pyramid);
      free(p->scratch[w].constant_frames);
      free(p->scratch[w].converted);
      for (int k = 0; k < LC_MAX_LEVELS; k++) {
        ZSTD_freeCCtx(p->scratch[w].cctx[k]);
        free(p->scratch[w].levels[k]);
      }
    }
  free(p->scratch);
  free(p->zindex);
  free(p->slab_order);
  free(p->entries);
  free(p->iov);
  lc_atomic_abort(p->file);
}

/* Reads the slab of first slice z into slab. */
static int read_slab(Prep *p, Slab *slab, uint32_t z, lc_Err *err)
{
  const uint32_t nz = p->src->info.dims[2], B = p->h.block;
  slab->z = z;
  return lc_source_read(p->src, slab->voxels, nz - z < B ? nz - z : B, err);
}

/* The slab pass: this thread reads slab s + 1 and queues its blocks behind
   slab s's, so the workers go from one to the other without waiting; then it
   waits for slab s and writes it while they compress slab s + 1. */
static int process_slabs(Prep *p, lc_Pool *pool, lc_Err *err)
{
  const lc_SourceInfo *in = &p->src->info;
  const uint32_t B = p->h.block, nz = in->dims[2], nslabs = (nz + B - 1) / B;
  const size_t row = (size_t)p->h.grid[0] * p->h.grid[1];
  lc_Progress bar;
  lc_progress_begin(&bar, "prep", p->opt->progress);
  int rc = read_slab(p, &p->slabs[0], 0, err);
  if (rc == LC_OK) lc_pool_start(pool, compress_block, &p->slabs[0], row);
  for (uint32_t s = 0; rc == LC_OK && s < nslabs; s++) {
    Slab *slab = &p->slabs[s % 2], *next = &p->slabs[(s + 1) % 2];
    if (s + 1 < nslabs && (rc = read_slab(p, next, (s + 1) * B, err)) == LC_OK)
      lc_pool_start(pool, compress_block, next, row);
    lc_pool_wait(pool);
    if (rc == LC_OK && atomic_load(&p->compress_failed))
      rc = lc_fail(err, LC_E_NOMEM, "%s: zstd compression failed", in->name);
    if (rc == LC_OK) rc = write_slab_outputs(p, slab, err);
    /* Only the last slab left: flush what is written while the workers
       compress it (sync_file_range does not flush the disk's cache), so that
       the final fsync waits for one slab instead of the whole file. */
    if (rc == LC_OK && s + 2 == nslabs && fdatasync(p->out) != 0)
      rc = lc_fail(err, LC_E_IO, "%s: write failed: %s", p->tmp_path, strerror(errno));
    const uint32_t done = slab->z + B < nz ? slab->z + B : nz;
    lc_progress_update(&bar, (uint64_t)done * lc_source_slice_bytes(in), p->h.input_bytes);
  }
  lc_progress_end(&bar, p->h.input_bytes);
  return rc;
}

/* The header, last: until it is written the file has no magic and does not
   open. The table's CRC comes from reading it back, since its entries went to
   their places slab by slab. */
static int write_header(Prep *p, lc_Err *err)
{
  lc_BrickHeader *h = &p->h;
  const size_t entry_bytes = (size_t)lc_brick_entry_bytes(h->levels, h->bins);
  h->data_bytes = p->data_bytes;
  uint8_t *run = malloc(entry_bytes * TABLE_RUN), head[LC_BRICK_HEADER_BYTES];
  if (!run) return lc_fail(err, LC_E_NOMEM, "out of memory writing %s", p->tmp_path);
  uint32_t crc = (uint32_t)crc32(0, NULL, 0);
  int e = 0;
  for (uint32_t first = 0; first < h->nblocks && !e; first += TABLE_RUN) {
    const size_t bytes = entry_bytes * (h->nblocks - first < TABLE_RUN ? h->nblocks - first : TABLE_RUN);
    e = io_status(pread(p->out, run, bytes, (off_t)(h->table_offset + entry_bytes * first)), bytes);
    crc = (uint32_t)crc32(crc, run, (uInt)bytes);
  }
  free(run);
  if (e) return lc_fail(err, LC_E_IO, "%s: read back failed: %s", p->tmp_path, strerror(e));
  lc_brick_encode_header(h, crc, head);
  if ((e = io_status(pwrite(p->out, head, sizeof head, 0), sizeof head)))
    return lc_fail(err, LC_E_IO, "%s: write failed: %s", p->tmp_path, strerror(e));
  return LC_OK;
}

static int open_outputs(Prep *p, const char *out_path, lc_Err *err)
{
  int rc = lc_atomic_open(out_path, &p->file, err);
  if (rc != LC_OK) return rc;
  p->tmp_path = lc_atomic_temp_path(p->file);
  p->out = fileno(lc_atomic_stream(p->file));
  return LC_OK;
}

int lc_prep(lc_Source *src, const char *out_path, const lc_PrepOptions *opt, lc_PrepStats *stats,
            lc_Err *err)
{
  lc_Quant q;
  Prep p = {.opt = opt, .src = src, .q = &q};
  lc_Pool *pool = NULL;
  int rc = lc_prep_check_options(opt, err);
  if (rc == LC_OK && strcmp(src->info.format, "generator") != 0)
    rc = lc_atomic_check_not_input(out_path, src->info.name, err);
  if (rc != LC_OK) return rc;
  double t0 = lc_now(), t_scan = 0;
  if ((rc = setup_slab_buffers(&p, err)) != LC_OK) goto done;
  if (!(pool = lc_pool_new(p.nworkers))) {
    rc = lc_fail(err, LC_E_NOMEM, "cannot start %d worker threads", p.nworkers);
    goto done;
  }
  lc_pool_start(pool, touch_slab_buffer, &p, 2);
  lc_Progress bar;
  lc_progress_begin(&bar, "scan", opt->progress);
  rc = lc_quant_scan(src, &opt->range, &q, lc_progress_callback, &bar, err);
  lc_progress_end(&bar, (uint64_t)lc_source_slice_bytes(&src->info) * src->info.dims[2]);
  t_scan = lc_now() - t0;
  lc_pool_wait(pool);
  if (rc != LC_OK) goto done;

  if ((rc = setup(&p, err)) != LC_OK) goto done;
  if ((rc = open_outputs(&p, out_path, err)) != LC_OK) goto done;
  if ((rc = process_slabs(&p, pool, err)) != LC_OK) goto done;
  if ((rc = write_header(&p, err)) != LC_OK) goto done;
  rc = lc_atomic_commit(p.file, err);
  p.file = NULL;
  if (rc != LC_OK) goto done;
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
  return rc;
}
