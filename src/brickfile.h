/* The .lcv brick file: a versioned little-endian header, a block table in
   Z-order (per block: grid position, min/max/mean, RMS error per level, offset
   and size of each level's zstd frame, histogram), then the frames, all levels
   of a block together. Every frame carries zstd's checksum; header and table
   carry a CRC-32. Everything read from a file is validated before use. */
#ifndef LC_BRICKFILE_H
#define LC_BRICKFILE_H

#include <stdint.h>

#include "error.h"
#include "grid.h"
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

/* An open brick file: its header, block table and histograms in memory, and a
   descriptor for the frames. Read-only once open, so any number of threads may
   read levels from one handle at once (each with its own lc_BrickReader). */
typedef struct lc_Brick lc_Brick;

/* Per-thread state for decoding frames: a zstd decoder and a frame buffer that
   grows to the largest frame read. Not shared between threads at once. */
typedef struct lc_BrickReader lc_BrickReader;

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

/* Closes b; NULL is fine. Readers stay usable with other files. */
void lc_brick_close(lc_Brick *b);

/* The validated header; valid while b is open. */
const lc_BrickHeader *lc_brick_header(const lc_Brick *b);

/* The path b was opened with. */
const char *lc_brick_path(const lc_Brick *b);

/* A number unique to this open file within the process (never 0): renderers key
   what they keep across frames on it. */
uint64_t lc_brick_id(const lc_Brick *b);

/* Metadata of table entry `entry` (Z-order, 0..nblocks-1; not checked). */
const lc_BlockMeta *lc_brick_block(const lc_Brick *b, uint32_t entry);

/* The `bins` histogram counts of table entry `entry` (not checked). */
const uint32_t *lc_brick_histogram(const lc_Brick *b, uint32_t entry);

/* Table entry of the block at row-major grid index `index` (not checked). */
uint32_t lc_brick_entry_of(const lc_Brick *b, uint32_t index);

/* A reader for one thread at a time; NULL when out of memory. */
lc_BrickReader *lc_brick_reader_new(void);

/* Frees rd; NULL is fine. */
void lc_brick_reader_free(lc_BrickReader *rd);

/* Bytes of one decoded level of a block: (B >> level)^3 stored voxels. */
uint64_t lc_brick_level_bytes(const lc_BrickHeader *h, int level);

/* Decodes level `level` of table entry `entry` into the caller's dst
   (lc_brick_level_bytes), verifying the frame's checksum and size; voxels in host
   byte order. Thread-safe on one b: the frame is read with pread and decoded with
   rd, which must not be in use by another thread (NULL: a reader is made for this
   call alone, which costs a decoder's set-up). On error dst is undefined and err
   names the file, block and level. */
int lc_brick_read_level(const lc_Brick *b, lc_BrickReader *rd, uint32_t entry, int level, void *dst,
                        lc_Err *err);

/* Real voxel extent of block at grid position pos (B, or less at the far edges). */
void lc_brick_block_extent(const lc_BrickHeader *h, const uint32_t pos[3], uint32_t ext[3]);

/* Voxels per axis of the whole volume at level `level`: ceil(dims / 2^level). */
void lc_brick_level_dims(const lc_BrickHeader *h, int level, uint32_t out[3]);

/* The normalised scale that TFs, LOD policies and the renderers work on: stored
   value s maps to (s - stored_min) / (stored_max - stored_min), so the volume's
   range becomes [0, 1]; a constant volume (stored_max == stored_min) maps every
   value to 0. */
double lc_brick_normalise(const lc_BrickHeader *h, double stored);

/* A difference of stored values (an RMS error) on the normalised scale:
   delta / (stored_max - stored_min), 0 for a constant volume. */
double lc_brick_normalise_delta(const lc_BrickHeader *h, double delta);

/* The same map as normalised = stored * scale + bias, for code that maps every
   sample (the kernels, the CPU reference); both 0 for a constant volume. */
void lc_brick_normalise_coeffs(const lc_BrickHeader *h, double *scale, double *bias);

#endif
