/* One zstd frame through the brick read path (lc_brick_read_level: the
   frame checks, then zstd's decoder into a level's buffer). A real brick
   file of one 16^3 block (u16: levels of 8192 .. 2 bytes) is made once by prep; each input becomes the frame
   of one of its levels (the level whose size the frame announces, else L0),
   with the block table and header re-encoded to match, so the input gets past
   the file's own checks to the decoder. Every level is then read. */
#include <zlib.h>
#include <zstd.h>

#include "fuzz_common.h"

static lc_BrickHeader base_header;
static lc_BlockMeta base_meta;
static uint32_t base_hist[LC_MAX_BINS];
static uint8_t *base_frames; /* the data section: every level's frame */

static void make_base(void)
{
  lc_Err err = {0};
  lc_Source *s = lc_source_open("gen:noise:16,16,16:7", NULL, &err);
  lc_PrepOptions opt = lc_prep_defaults();
  opt.threads = 1;
  opt.progress = 0;
  const char *path = fuzz_path(2, "base.lcv");
  lc_Brick *b = NULL;
  if (s && lc_prep(s, path, &opt, NULL, &err) == LC_OK) b = lc_brick_open(path, &err);
  lc_source_close(s);
  if (!b || lc_brick_header(b)->nblocks != 1) {
    fprintf(stderr, "fuzz_zstd_frame: cannot make its brick file: %s\n", err.msg);
    abort();
  }
  base_header = *lc_brick_header(b);
  base_meta = *lc_brick_block(b, 0);
  memcpy(base_hist, lc_brick_histogram(b, 0), sizeof base_hist[0] * base_header.bins);
  lc_brick_close(b);
  base_frames = malloc((size_t)base_header.data_bytes);
  FILE *f = fopen(path, "rb");
  if (!base_frames || !f || fseek(f, (long)base_header.data_offset, SEEK_SET) != 0 ||
      fread(base_frames, 1, (size_t)base_header.data_bytes, f) != base_header.data_bytes) {
    fprintf(stderr, "fuzz_zstd_frame: cannot read its brick file\n");
    abort();
  }
  fclose(f);
  unlink(path);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
  if (!base_frames) make_base();
  lc_BrickHeader h = base_header;
  lc_BlockMeta m = base_meta;
  unsigned long long announced = ZSTD_getFrameContentSize(data, size);
  int level = 0;
  for (uint32_t l = 0; l < h.levels; l++)
    if (announced == lc_brick_level_bytes(&h, (int)l)) level = (int)l;
  m.offset[level] = h.data_bytes;
  m.csize[level] = (uint32_t)(size < UINT32_MAX ? size : UINT32_MAX);
  h.data_bytes += size;
  uint8_t head[LC_BRICK_HEADER_BYTES];
  uint8_t *entry = malloc((size_t)h.table_bytes);
  if (!entry) return 0;
  lc_brick_encode_entry(&h, &m, base_hist, entry);
  lc_brick_encode_header(&h, (uint32_t)crc32(0, entry, (uInt)h.table_bytes), head);
  const char *path = fuzz_path(0, "f.lcv");
  FILE *f = fopen(path, "wb");
  if (!f) abort();
  fwrite(head, 1, sizeof head, f);
  fseek(f, (long)h.table_offset, SEEK_SET);
  fwrite(entry, 1, (size_t)h.table_bytes, f);
  fseek(f, (long)h.data_offset, SEEK_SET);
  fwrite(base_frames, 1, (size_t)base_header.data_bytes, f);
  if ((size && fwrite(data, 1, size, f) != size) || fclose(f) != 0) abort();
  free(entry);
  fuzz_read_brick(path);
  return 0;
}
