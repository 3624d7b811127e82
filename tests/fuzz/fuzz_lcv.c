/* Brick files (.lcv: header, block table, frames) through lc_brick_open and
   every level's read. A mutated file almost never keeps its CRCs, which
   would stop it at the first check, so each input is also tried with both
   CRCs made to match: the header's (its last 4 bytes, over the bytes before
   them) and the table's (at byte 168, over table_bytes at table_offset,
   bytes 128 and 136; docs/FORMAT.md). With another layout the fixed copy is
   just one more mutation. */
#include <zlib.h>

#include "fuzz_common.h"

static uint32_t get_u32(const uint8_t *p) { return p[0] | p[1] << 8 | p[2] << 16 | (uint32_t)p[3] << 24; }
static uint64_t get_u64(const uint8_t *p) { return get_u32(p) | (uint64_t)get_u32(p + 4) << 32; }
static void put_u32(uint8_t *p, uint32_t v)
{
  for (int i = 0; i < 4; i++) p[i] = (uint8_t)(v >> 8 * i);
}

static void fix_crcs(uint8_t *f, size_t size)
{
  if (size < 176) return;
  uint32_t head = get_u32(f + 12);
  uint64_t table_at = get_u64(f + 128), table_bytes = get_u64(f + 136);
  if (table_at <= size && table_bytes <= size - table_at && table_bytes <= UINT32_MAX)
    put_u32(f + 168, (uint32_t)crc32(0, f + table_at, (uInt)table_bytes));
  if (head >= 176 && head <= size) put_u32(f + head - 4, (uint32_t)crc32(0, f, head - 4));
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
  fuzz_read_brick(fuzz_write(0, "f.lcv", data, size));
  uint8_t *fixed = malloc(size ? size : 1);
  if (!fixed) return 0;
  memcpy(fixed, data, size);
  fix_crcs(fixed, size);
  if (size && memcmp(fixed, data, size) != 0) fuzz_read_brick(fuzz_write(0, "f.lcv", fixed, size));
  free(fixed);
  return 0;
}
