/* The .lcv brick file: a versioned little-endian header, a block table in
   Z-order (per block: grid position, min/max/mean, RMS error per level, offset
   and size of each level's zstd frame, histogram), then the frames, all levels
   of a block together. Every frame carries zstd's checksum; header and table
   carry a CRC-32. Everything read from a file is validated before use. */
#ifndef LC_BRICKFILE_H
#define LC_BRICKFILE_H

#include <stdint.h>

#include "grid.h"
#include "lodcast.h"
#include "voxel.h"

#define LC_BRICK_MAGIC "LCVBRICK"
#define LC_BRICK_VERSION 2u          /* what lc_prep writes; version 1 files still open */
#define LC_BRICK_HEADER_BYTES 384u     /* of version 2 */
#define LC_BRICK_V1_HEADER_BYTES 256u


/* Bytes of one block-table entry for the given level and bin counts. */
uint64_t lc_brick_entry_bytes(uint32_t levels, uint32_t bins);

/* Serialises the header into buf (LC_BRICK_HEADER_BYTES), with table_crc, as
   version 2 (h->version is not read). */
void lc_brick_encode_header(const lc_BrickHeader *h, uint32_t table_crc, uint8_t *buf);

/* Serialises one table entry into buf (lc_brick_entry_bytes). */
void lc_brick_encode_entry(const lc_BrickHeader *h, const lc_BlockMeta *m, const uint32_t *hist,
                           uint8_t *buf);

/* Parses one table entry; hist receives h->bins counts. No validation. */
void lc_brick_decode_entry(const lc_BrickHeader *h, const uint8_t *buf, lc_BlockMeta *m, uint32_t *hist);



/* Takes one more reference to b, for a part that reads it beyond its opener's
   lc_brick_close (the streaming workers): each lc_brick_close drops one, and
   the last closes the file. Thread-safe. */
void lc_brick_retain(lc_Brick *b);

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
