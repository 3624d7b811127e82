/* The .lcv brick file: a versioned little-endian header, a block table in
   Z-order (per block: grid position, min/max/mean, RMS error per level, offset
   and size of each level's zstd frame, histogram), then the frames, all levels
   of a block together. Every frame carries zstd's checksum; header and table
   carry a CRC-32. Everything read from a file is validated before use. */
#ifndef LC_BRICKFILE_H
#define LC_BRICKFILE_H

#include <stdint.h>
#include <stdio.h>

#include "error.h"
#include "pyramid.h"
#include "voxel.h"

#define LC_BRICK_MAGIC "LCVBRICK"
#define LC_BRICK_VERSION 1u
#define LC_BRICK_HEADER_BYTES 256u

typedef struct lc_BrickHeader {
  uint32_t dims[3];
  double spacing[3];
  lc_VoxelType input_type, stored_type;
  double value_min, value_max;     /* input units */
  double quant_offset, quant_scale; /* input value = offset + scale * stored */
  uint32_t stored_min, stored_max;  /* histogram range, stored units */
  uint32_t block, levels, bins;
  uint32_t grid[3];
  uint32_t nblocks;
  uint64_t table_offset, table_bytes, data_offset, data_bytes;
  uint64_t input_bytes;             /* dims product times the input voxel size */
} lc_BrickHeader;

typedef struct lc_BlockMeta {
  uint32_t pos[3];                  /* grid position */
  uint32_t min, max;                /* stored units, over the block's real voxels */
  float mean;
  float rms[LC_MAX_LEVELS];         /* stored units */
  uint64_t offset[LC_MAX_LEVELS];   /* frame offset from data_offset */
  uint32_t csize[LC_MAX_LEVELS];    /* frame bytes */
} lc_BlockMeta;

typedef struct lc_Brick {
  lc_BrickHeader h;
  lc_BlockMeta *blocks;             /* nblocks, in file (Z-) order */
  uint32_t *hist;                   /* nblocks * bins counts */
  uint32_t *index_of;               /* row-major grid index -> table index */
  uint64_t id;                      /* unique per open file in this process: renderers key caches on it */
  char path[1024];
  FILE *file;
  void *dctx;                       /* ZSTD_DCtx */
} lc_Brick;

/* Bytes of one block-table entry for the given level and bin counts. */
uint64_t lc_brick_entry_bytes(uint32_t levels, uint32_t bins);

/* Serialises the header into buf (LC_BRICK_HEADER_BYTES), with table_crc. */
void lc_brick_encode_header(const lc_BrickHeader *h, uint32_t table_crc, uint8_t *buf);

/* Serialises one table entry into buf (lc_brick_entry_bytes). */
void lc_brick_encode_entry(const lc_BrickHeader *h, const lc_BlockMeta *m, const uint32_t *hist,
                           uint8_t *buf);

/* Parses one table entry; hist receives h->bins counts. No validation. */
void lc_brick_decode_entry(const lc_BrickHeader *h, const uint8_t *buf, lc_BlockMeta *m, uint32_t *hist);

/* Opens and validates a brick file: magic, version, header CRC, every size
   against overflow and the file's real size, the table's CRC, Z-order and
   frame bounds. Returns NULL with err naming the file and the problem. */
lc_Brick *lc_brick_open(const char *path, lc_Err *err);

/* Closes b; NULL is fine. */
void lc_brick_close(lc_Brick *b);

/* Bytes of one decoded level of a block: (B >> level)^3 stored voxels. */
uint64_t lc_brick_level_bytes(const lc_BrickHeader *h, int level);

/* Decodes level `level` of table entry `block` into dst (lc_brick_level_bytes),
   verifying the frame's checksum and size; voxels in host byte order. On error dst
   is undefined. */
int lc_brick_read_level(lc_Brick *b, uint32_t block, int level, void *dst, lc_Err *err);

/* Real voxel extent of block at grid position pos (B, or less at the far edges). */
void lc_brick_block_extent(const lc_BrickHeader *h, const uint32_t pos[3], uint32_t ext[3]);

#endif
