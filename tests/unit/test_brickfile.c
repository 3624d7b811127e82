/* The file round trip: prep real raw files of odd dims, then every level of
   every block decodes to what brute force computes from the input, the
   metadata matches, and export reproduces L0 bit for bit; the file does not
   depend on prep's thread count; damaged and single-byte-flipped copies are
   read correctly or refused with a clear error. */
#include <pthread.h>
#include <stdint.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "brickfile.h"
#include "check.h"
#include "lodcast.h"
#include "quantize.h"
#include "zorder.h"

#include <zlib.h>


static char tmpdir[1024];

static void tmp_path(char *out, size_t size, const char *name)
{
  int n = snprintf(out, size, "%s/%s", tmpdir, name);
  if (n < 0 || (size_t)n >= size) abort();
}

/* Brute-force level-k value at level-cell (x, y, z) of the whole volume. */
static uint32_t brute_level(const uint16_t *v, const uint32_t d[3], uint32_t B, int k, uint32_t x,
                            uint32_t y, uint32_t z)
{
  uint32_t c[3] = {x, y, z}, n = B >> k;
  for (int a = 0; a < 3; a++) {
    /* Past the volume: repeat the nearest real cell of the same block. */
    uint32_t block_start = c[a] / n * n, real = (d[a] - block_start * (1u << k) + (1u << k) - 1) >> k;
    if (c[a] >= block_start + real) c[a] = block_start + real - 1;
  }
  uint64_t sum = 0, cnt = 0;
  uint32_t s = 1u << k;
  for (uint32_t zz = c[2] * s; zz < (c[2] + 1) * s && zz < d[2]; zz++)
    for (uint32_t yy = c[1] * s; yy < (c[1] + 1) * s && yy < d[1]; yy++)
      for (uint32_t xx = c[0] * s; xx < (c[0] + 1) * s && xx < d[0]; xx++) {
        sum += v[((size_t)zz * d[1] + yy) * d[0] + xx];
        cnt++;
      }
  return (uint32_t)((2 * sum + cnt) / (2 * cnt));
}

static lc_Brick *prep_raw(const char *name, const void *data, size_t bytes, const uint32_t d[3],
                          lc_VoxelType type, uint32_t B, uint32_t bins, int threads)
{
  char raw_path[1100], out[1100];
  tmp_path(raw_path, sizeof raw_path, name);
  if (snprintf(out, sizeof out, "%s.lcv", raw_path) >= (int)sizeof out) abort();
  FILE *f = fopen(raw_path, "wb");
  fwrite(data, 1, bytes, f);
  fclose(f);
  lc_RawOptions raw = {.has_dims = 1, .dims = {d[0], d[1], d[2]}, .type = type, .spacing = {0.5, 1, 2}};
  lc_Err err = {0};
  lc_Source *src = lc_source_open(raw_path, &raw, &err);
  CHECK(src != NULL, "open raw: %s", err.msg);
  if (!src) return NULL;
  lc_PrepOptions opt = lc_prep_defaults();
  opt.block = B;
  opt.bins = bins;
  opt.threads = threads;
  opt.progress = 0;
  int rc = lc_prep(src, out, &opt, NULL, &err);
  lc_source_close(src);
  CHECK(rc == LC_OK, "prep: %s", err.msg);
  char leftover[1200];
  snprintf(leftover, sizeof leftover, "%s.tmp", out);
  CHECK(access(leftover, F_OK) != 0, "no temporary file left after prep");
  lc_Brick *b = lc_brick_open(out, &err);
  CHECK(b != NULL, "open brick: %s", err.msg);
  return b;
}

static void check_u16_roundtrip(const uint32_t d[3], uint32_t B, uint32_t bins, int threads)
{
  size_t n = (size_t)d[0] * d[1] * d[2];
  uint16_t *v = malloc(n * 2);
  for (size_t i = 0; i < n; i++) v[i] = (uint16_t)(i % 97 < 60 ? 1000 + rng() % 3000 : 200 + (i % 13));
  lc_Brick *b = prep_raw("u16.raw", v, n * 2, d, LC_U16, B, bins, threads);
  if (!b) return;
  const lc_BrickHeader *h = lc_brick_header(b);
  CHECK(h->block == B && h->levels == (uint32_t)lc_levels_for_block(B) && h->bins == bins, "header B/levels/bins");
  CHECK(h->stored_type == LC_U16 && h->quant_scale == 1.0 && h->quant_offset == 0.0, "u16 stored as is");
  CHECK(h->spacing[0] == 0.5 && h->spacing[2] == 2.0, "spacing kept");
  uint32_t l1[3];
  lc_brick_level_dims(h, 1, l1);
  CHECK(l1[0] == (d[0] + 1) / 2 && l1[1] == (d[1] + 1) / 2 && l1[2] == (d[2] + 1) / 2, "level 1 dims round up");
  uint32_t *order = malloc(h->nblocks * sizeof *order);
  lc_zorder(h->grid, order);
  int bad_voxels = 0, bad_meta = 0, bad_order = 0;
  uint16_t *level = malloc((size_t)lc_brick_level_bytes(h, 0));
  lc_Err err = {0};
  for (uint32_t i = 0; i < h->nblocks; i++) {
    const lc_BlockMeta *m = lc_brick_block(b, i);
    bad_order += m->pos[0] + h->grid[0] * (m->pos[1] + h->grid[1] * m->pos[2]) != order[i];
    uint32_t ext[3];
    lc_brick_block_extent(h, m->pos, ext);
    for (uint32_t k = 0; k < h->levels; k++) {
      int rc = lc_brick_read_level(b, NULL, i, (int)k, level, &err);
      CHECK(rc == LC_OK, "read block %u level %u: %s", i, k, err.msg);
      uint32_t nk = B >> k;
      for (uint32_t z = 0; z < nk; z++)
        for (uint32_t y = 0; y < nk; y++)
          for (uint32_t x = 0; x < nk; x++)
            bad_voxels += level[(z * nk + y) * nk + x] !=
                          brute_level(v, d, B, (int)k, m->pos[0] * nk + x, m->pos[1] * nk + y, m->pos[2] * nk + z);
    }
    /* metadata against brute force over the block's real voxels */
    uint32_t vmin = UINT32_MAX, vmax = 0, hist[LC_MAX_BINS] = {0};
    double sum = 0, sq1 = 0;
    size_t cnt = 0;
    for (uint32_t z = 0; z < ext[2]; z++)
      for (uint32_t y = 0; y < ext[1]; y++)
        for (uint32_t x = 0; x < ext[0]; x++, cnt++) {
          uint32_t X = m->pos[0] * B + x, Y = m->pos[1] * B + y, Z = m->pos[2] * B + z;
          uint32_t val = v[((size_t)Z * d[1] + Y) * d[0] + X];
          vmin = val < vmin ? val : vmin;
          vmax = val > vmax ? val : vmax;
          sum += val;
          hist[lc_hist_bin(val, h->stored_min, h->stored_max, bins)]++;
          double dd = (double)val - brute_level(v, d, B, 1, X / 2, Y / 2, Z / 2);
          sq1 += dd * dd;
        }
    bad_meta += m->min != vmin || m->max != vmax || fabs(m->mean - sum / cnt) > 1e-3 * (1 + sum / cnt) ||
                memcmp(hist, lc_brick_histogram(b, i), bins * 4) != 0 ||
                fabs(m->rms[1] - sqrt(sq1 / cnt)) > 1e-3 * (1 + sqrt(sq1 / cnt)) || m->rms[0] != 0;
  }
  CHECK(bad_order == 0, "%d blocks out of Z-order", bad_order);
  CHECK(bad_voxels == 0, "%ux%ux%u B=%u: %d decoded voxels differ from brute force", d[0], d[1], d[2], B, bad_voxels);
  CHECK(bad_meta == 0, "%d blocks with wrong metadata", bad_meta);

  /* export L0: the input voxels bit for bit */
  char out[1100];
  tmp_path(out, sizeof out, "l0.nrrd");
  CHECK(lc_export_nrrd(b, 0, out, &err) == LC_OK, "export: %s", err.msg);
  FILE *f = fopen(out, "rb");
  fseek(f, 0, SEEK_END);
  long size = ftell(f);
  fseek(f, size - (long)(n * 2), SEEK_SET);
  uint16_t *back = malloc(n * 2);
  CHECK(fread(back, 2, n, f) == n, "read export");
  fclose(f);
  CHECK(memcmp(back, v, n * 2) == 0, "exported L0 equals the input");
  free(back);
  free(level);
  free(order);
  free(v);
  lc_brick_close(b);
}

/* NIfTI scaling by whole numbers keeps integers integers, stored exactly: CT's
   slope 1 and intercept -1024 is value + 1024 (it was mapped linearly onto
   0..65535, here with step 0.0625), slope 2 a step of 2; a fractional slope
   still maps linearly. */
static void check_scaled_integers(void)
{
  const int16_t raw[4] = {0, 1, 2, 4095};
  const struct { double slope, inter; int exact; uint16_t want[4]; } cases[] = {
    {1, -1024, 1, {0, 1, 2, 4095}}, {2, -1000, 1, {0, 2, 4, 8190}}, {0.5, 0, 0, {0}}};
  for (int c = 0; c < 3; c++) {
    lc_SourceInfo info = {.type = LC_I16, .value_scale = cases[c].slope, .value_offset = cases[c].inter};
    lc_Quant q;
    lc_quant_choose(&info, cases[c].inter, 4095 * cases[c].slope + cases[c].inter, &q);
    uint16_t stored[4];
    lc_quant_apply(&q, &info, raw, 4, stored);
    CHECK(q.exact == cases[c].exact && (q.scale == 1.0) == cases[c].exact,
          "slope %g, intercept %g: exact %d, step %g", cases[c].slope, cases[c].inter, q.exact, q.scale);
    if (cases[c].exact)
      CHECK(memcmp(stored, cases[c].want, sizeof stored) == 0 && q.offset == cases[c].inter,
            "slope %g, intercept %g: stored %u %u %u %u, offset %g", cases[c].slope, cases[c].inter, stored[0], stored[1],
            stored[2], stored[3], q.offset);
  }
}

static void check_quantisation(void)
{
  /* i32 whose range fits 16 bits: stored exactly, shifted by the minimum. */
  const uint32_t d[3] = {9, 7, 5};
  int32_t vi[315];
  for (int i = 0; i < 315; i++) vi[i] = -1207 + (i * 37) % 4590;
  lc_Brick *b = prep_raw("i32.raw", vi, sizeof vi, d, LC_I32, 8, 32, 1);
  if (b) {
    CHECK(lc_brick_header(b)->quant_offset == -1207 && lc_brick_header(b)->quant_scale == 1.0, "i32 offset %g scale %g", lc_brick_header(b)->quant_offset, lc_brick_header(b)->quant_scale);
    int32_t lo = INT32_MAX, hi = INT32_MIN;
    for (int i = 0; i < 315; i++) lo = vi[i] < lo ? vi[i] : lo, hi = vi[i] > hi ? vi[i] : hi;
    CHECK(lc_brick_header(b)->value_min == lo && lc_brick_header(b)->value_max == hi, "i32 range %g..%g", lc_brick_header(b)->value_min, lc_brick_header(b)->value_max);
    uint16_t level[512];
    lc_Err err;
    lc_brick_read_level(b, NULL, 0, 0, level, &err);
    int exact = 1;
    for (int z = 0; z < 5; z++)
      for (int y = 0; y < 7; y++)
        for (int x = 0; x < 8; x++) exact &= level[(z * 8 + y) * 8 + x] + lc_brick_header(b)->quant_offset == vi[x + 9 * (y + 7 * z)];
    CHECK(exact, "stored = value - min for every voxel of block 0");
    lc_brick_close(b);
  }
  /* f32: mapped linearly onto 0..65535 from its range */
  float vf[315];
  for (int i = 0; i < 315; i++) vf[i] = (float)(0.25 + 0.5 * sin(i * 0.1));
  b = prep_raw("f32.raw", vf, sizeof vf, d, LC_F32, 8, 32, 2);
  if (b) {
    double lo = 1e9, hi = -1e9;
    for (int i = 0; i < 315; i++) lo = fmin(lo, vf[i]), hi = fmax(hi, vf[i]);
    CHECK(lc_brick_header(b)->value_min == lo && lc_brick_header(b)->value_max == hi, "f32 range %g..%g", lc_brick_header(b)->value_min, lc_brick_header(b)->value_max);
    CHECK_NEAR(lc_brick_header(b)->quant_scale, (hi - lo) / 65535, 1e-15, "f32 step");
    CHECK(lc_brick_header(b)->stored_min == 0 && lc_brick_header(b)->stored_max == 65535, "f32 uses the whole u16 range");
    uint16_t level[512];
    lc_Err err;
    lc_brick_read_level(b, NULL, 0, 0, level, &err);
    int worst = 0;
    for (int i = 0; i < 8; i++) {
      double back = lc_brick_header(b)->quant_offset + lc_brick_header(b)->quant_scale * level[i];
      worst |= fabs(back - vf[i]) > 0.5 * lc_brick_header(b)->quant_scale + 1e-7;
    }
    CHECK(!worst, "f32 values within half a step after the mapping");
    lc_brick_close(b);
  }
  /* i8: an 8-bit type stays 8-bit */
  int8_t v8[315];
  for (int i = 0; i < 315; i++) v8[i] = (int8_t)(i % 200 - 100);
  b = prep_raw("i8.raw", v8, sizeof v8, d, LC_I8, 8, 8, 1);
  if (b) {
    CHECK(lc_brick_header(b)->stored_type == LC_U8 && lc_brick_header(b)->quant_offset == -100 && lc_brick_header(b)->quant_scale == 1, "i8 -> u8 shifted by min");
    lc_brick_close(b);
  }
}

/* Bytes of every level of every block, laid out block after block. */
static uint64_t all_levels_bytes(const lc_BrickHeader *h)
{
  uint64_t per_block = 0;
  for (uint32_t k = 0; k < h->levels; k++) per_block += lc_brick_level_bytes(h, (int)k);
  return per_block * h->nblocks;
}

typedef struct ReadJob {
  const lc_Brick *b;
  uint8_t *out;
  int worker, workers, failures;
} ReadJob;

/* Decodes the entries worker, worker + workers, ... into their slices of out. */
static void *read_share(void *arg)
{
  ReadJob *j = arg;
  const lc_BrickHeader *h = lc_brick_header(j->b);
  lc_BrickReader *rd = lc_brick_reader_new();
  uint64_t per_block = all_levels_bytes(h) / h->nblocks;
  for (uint32_t i = (uint32_t)j->worker; rd && i < h->nblocks; i += (uint32_t)j->workers) {
    uint8_t *dst = j->out + per_block * i;
    for (uint32_t k = 0; k < h->levels; k++) {
      lc_Err err = {0};
      j->failures += lc_brick_read_level(j->b, rd, i, (int)k, dst, &err) != LC_OK;
      dst += lc_brick_level_bytes(h, (int)k);
    }
  }
  if (!rd) j->failures++;
  lc_brick_reader_free(rd);
  return NULL;
}

/* Four threads reading every block of one handle at once decode exactly what one
   thread reading them in turn does. */
static void check_concurrent_reads(void)
{
  const uint32_t d[3] = {61, 47, 35};
  size_t n = (size_t)d[0] * d[1] * d[2];
  uint16_t *v = malloc(n * 2);
  for (size_t i = 0; i < n; i++) v[i] = (uint16_t)(rng() % 4000);
  lc_Brick *b = prep_raw("threads.raw", v, n * 2, d, LC_U16, 8, 32, 2);
  free(v);
  if (!b) return;
  const lc_BrickHeader *h = lc_brick_header(b);
  uint64_t bytes = all_levels_bytes(h);
  uint8_t *serial = calloc(1, bytes), *parallel = calloc(1, bytes);
  ReadJob one = {.b = b, .out = serial, .worker = 0, .workers = 1};
  read_share(&one);
  enum { THREADS = 4 };
  ReadJob jobs[THREADS];
  pthread_t tid[THREADS];
  for (int t = 0; t < THREADS; t++) {
    jobs[t] = (ReadJob){.b = b, .out = parallel, .worker = t, .workers = THREADS};
    CHECK(pthread_create(&tid[t], NULL, read_share, &jobs[t]) == 0, "start reader thread %d", t);
  }
  int failures = 0;
  for (int t = 0; t < THREADS; t++) {
    pthread_join(tid[t], NULL);
    failures += jobs[t].failures;
  }
  CHECK(one.failures == 0 && failures == 0, "reads failed: serial %d, threaded %d", one.failures, failures);
  CHECK(memcmp(serial, parallel, bytes) == 0, "4 threads decode the same %llu bytes as one",
        (unsigned long long)bytes);
  free(serial);
  free(parallel);
  lc_brick_close(b);
}

/* The bytes of a whole file (malloc'd, *size set); NULL when it cannot be read. */
static uint8_t *read_whole(const char *path, size_t *size)
{
  FILE *f = fopen(path, "rb");
  if (!f) return NULL;
  fseek(f, 0, SEEK_END);
  long n = ftell(f);
  rewind(f);
  uint8_t *buf = n > 0 ? malloc((size_t)n) : NULL;
  if (buf && fread(buf, 1, (size_t)n, f) != (size_t)n) {
    free(buf);
    buf = NULL;
  }
  fclose(f);
  *size = buf ? (size_t)n : 0;
  return buf;
}

/* The data as prep lays it out (docs/FORMAT.md, Writing): slab after slab, the
   blocks of a slab in table order, each block's levels together from L0, no
   gaps. Returns the number of frames out of that place. */
static int frames_out_of_place(const lc_Brick *b)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  int misplaced = 0;
  uint64_t next = 0;
  for (uint32_t z = 0; z < h->grid[2]; z++)
    for (uint32_t i = 0; i < h->nblocks; i++) {
      const lc_BlockMeta *m = lc_brick_block(b, i);
      if (m->pos[2] != z) continue;
      for (uint32_t k = 0; k < h->levels; k++) {
        misplaced += m->offset[k] != next;
        next = m->offset[k] + m->csize[k];
      }
    }
  return misplaced + (next != h->data_bytes);
}

/* The file is the same byte for byte whatever the number of workers, and its
   frames lie where docs/FORMAT.md says. */
static void check_thread_count_invariance(void)
{
  const uint32_t d[3] = {45, 38, 29};
  size_t n = (size_t)d[0] * d[1] * d[2];
  uint16_t *v = malloc(n * 2);
  for (size_t i = 0; i < n; i++) v[i] = (uint16_t)(i % 5000 < 2000 ? 700 : rng() % 4000); /* with constant blocks */
  const int threads[] = {1, 2, 3, 7};
  uint8_t *first = NULL;
  size_t first_size = 0;
  for (size_t t = 0; t < sizeof threads / sizeof *threads; t++) {
    char name[32], path[1100];
    snprintf(name, sizeof name, "invariance%d.raw", threads[t]);
    lc_Brick *b = prep_raw(name, v, n * 2, d, LC_U16, 8, 32, threads[t]);
    if (!b) break;
    CHECK(frames_out_of_place(b) == 0, "%d threads: %d frames out of place", threads[t], frames_out_of_place(b));
    lc_brick_close(b);
    tmp_path(path, sizeof path - 4, name);
    strcat(path, ".lcv");
    size_t size;
    uint8_t *bytes = read_whole(path, &size);
    CHECK(bytes != NULL, "read %s back", path);
    if (!first) {
      first = bytes;
      first_size = size;
      continue;
    }
    CHECK(bytes && size == first_size && memcmp(bytes, first, size) == 0,
          "%d threads write the same %zu bytes as 1", threads[t], first_size);
    free(bytes);
  }
  free(first);
  free(v);
}

/* The stored-to-normalised map: the range's ends go to 0 and 1, a constant
   volume to 0, and the scale/bias form agrees with the direct one. */
static void check_normalise(void)
{
  lc_BrickHeader h = {.stored_min = 10, .stored_max = 30};
  double scale, bias;
  lc_brick_normalise_coeffs(&h, &scale, &bias);
  CHECK(lc_brick_normalise(&h, 10) == 0 && lc_brick_normalise(&h, 30) == 1 && lc_brick_normalise(&h, 15) == 0.25,
        "range ends at 0 and 1");
  CHECK(lc_brick_normalise_delta(&h, 5) == 0.25, "a difference of 5 is a quarter of the range");
  CHECK(scale == 1.0 / 20 && bias == -0.5, "scale %g bias %g", scale, bias);
  CHECK_NEAR(25 * scale + bias, lc_brick_normalise(&h, 25), 1e-15, "scale and bias give the same map");
  h.stored_min = h.stored_max = 7;
  lc_brick_normalise_coeffs(&h, &scale, &bias);
  CHECK(lc_brick_normalise(&h, 7) == 0 && lc_brick_normalise(&h, 100) == 0 && lc_brick_normalise_delta(&h, 3) == 0,
        "a constant volume normalises to 0");
  CHECK(scale == 0 && bias == 0, "a constant volume's scale and bias are 0");
}

/* Damaged brick files: 400 copies of a real one with 1 to 4 bytes changed
   (mostly in the header and block table), every other one with its header and
   table CRCs made to match again so that the checks behind them are reached;
   each opened and every level of every block read in a child process of its
   own. None may die of a signal or hang; some must still open, so the read
   paths are exercised too. */
static uint64_t le64(const unsigned char *p)
{
  uint64_t v = 0;
  for (int i = 7; i >= 0; i--) v = v << 8 | p[i];
  return v;
}

static void put_le32(unsigned char *p, uint32_t v)
{
  for (int i = 0; i < 4; i++) p[i] = (unsigned char)(v >> (8 * i));
}

static void check_damaged_files(void)
{
  const uint32_t d[3] = {40, 33, 21};
  static uint16_t v[40 * 33 * 21];
  for (size_t i = 0; i < sizeof v / sizeof v[0]; i++) v[i] = (uint16_t)(i * 2654435761u >> 20);
  lc_Brick *b = prep_raw("damaged.raw", v, sizeof v, d, LC_U16, 8, 32, 1);
  if (!b) return;
  char good[1200], bad[1200];
  snprintf(good, sizeof good, "%s", lc_brick_path(b));
  lc_brick_close(b);
  tmp_path(bad, sizeof bad, "damaged-copy.lcv");
  FILE *f = fopen(good, "rb");
  CHECK(f != NULL, "%s: cannot read", good);
  if (!f) return;
  fseek(f, 0, SEEK_END);
  const long n = ftell(f);
  fseek(f, 0, SEEK_SET);
  unsigned char *orig = malloc((size_t)n), *copy = malloc((size_t)n);
  CHECK(orig && copy && fread(orig, 1, (size_t)n, f) == (size_t)n, "read %s", good);
  fclose(f);
  int killed = 0, opened = 0;
  for (int run = 0; run < 400 && orig && copy; run++) {
    memcpy(copy, orig, (size_t)n);
    for (uint32_t k = 0, changes = 1 + rng() % 4; k < changes; k++)
      copy[rng() % 2 ? rng() % (n < 4096 ? (uint32_t)n : 4096u) : rng() % (uint32_t)n] = (unsigned char)rng();
    const uint64_t table_at = le64(orig + 128), table_bytes = le64(orig + 136); /* docs/FORMAT.md */
    if (run % 2 && table_at + table_bytes <= (uint64_t)n) {
      put_le32(copy + 168, (uint32_t)crc32(0, copy + table_at, (uInt)table_bytes));
      put_le32(copy + LC_BRICK_HEADER_BYTES - 4, (uint32_t)crc32(0, copy, LC_BRICK_HEADER_BYTES - 4));
    }
    FILE *o = fopen(bad, "wb");
    if (!o || fwrite(copy, 1, (size_t)n, o) != (size_t)n) abort();
    fclose(o);
    const pid_t pid = fork();
    if (pid == 0) {
      alarm(20);
      lc_Err err = {0};
      lc_Brick *c = lc_brick_open(bad, &err);
      if (!c) _exit(0);
      const lc_BrickHeader *h = lc_brick_header(c);
      void *buf = malloc((size_t)lc_brick_level_bytes(h, 0));
      for (uint32_t e = 0; buf && e < h->nblocks; e++)
        for (uint32_t l = 0; l < h->levels; l++) lc_brick_read_level(c, NULL, e, (int)l, buf, &err);
      _exit(3);
    }
    int status = 0;
    waitpid(pid, &status, 0);
    killed += WIFSIGNALED(status);
    opened += WIFEXITED(status) && WEXITSTATUS(status) == 3;
  }
  printf("  damaged brick files: 400 tried, %d opened, %d killed\n", opened, killed);
  CHECK(killed == 0 && opened >= 20, "damaged brick files: %d of 400 killed, %d opened", killed, opened);
  free(orig);
  free(copy);
}

/* ---- version 2: the affine; version 1 files ---- */

static void store_file(const char *path, const void *buf, size_t n)
{
  FILE *f = fopen(path, "wb");
  if (!f || fwrite(buf, 1, n, f) != n) abort();
  fclose(f);
}

/* A NRRD with turned space directions round-trips its affine, origin and space
   through prep and the version 2 header, bit for bit. */
static void check_version2_affine(void)
{
  char nhdr[1100], raw[1100], out[1100];
  tmp_path(nhdr, sizeof nhdr, "turned.nhdr");
  tmp_path(raw, sizeof raw, "turned.raw");
  tmp_path(out, sizeof out, "turned.lcv");
  const double dirs[3][3] = {{0.1, 0.7, 0}, {-1.4, 0.2, 0}, {0, 0, -2.5}}; /* axis x, y, z; world RAS */
  const double origin[3] = {-12.5, 3.25, 1e3};
  uint8_t data[20 * 17 * 9];
  for (size_t i = 0; i < sizeof data; i++) data[i] = (uint8_t)rng();
  store_file(raw, data, sizeof data);
  FILE *f = fopen(nhdr, "w");
  fprintf(f, "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 20 17 9\nspace: right-anterior-superior\n"
             "space directions: (%.17g,%.17g,%.17g) (%.17g,%.17g,%.17g) (%.17g,%.17g,%.17g)\n"
             "space origin: (%.17g,%.17g,%.17g)\nencoding: raw\ndata file: turned.raw\n",
          dirs[0][0], dirs[0][1], dirs[0][2], dirs[1][0], dirs[1][1], dirs[1][2], dirs[2][0], dirs[2][1], dirs[2][2],
          origin[0], origin[1], origin[2]);
  fclose(f);
  lc_Err err = {0};
  lc_Source *src = lc_source_open(nhdr, NULL, &err);
  lc_PrepOptions opt = lc_prep_defaults();
  opt.progress = 0;
  CHECK(src && lc_prep(src, out, &opt, NULL, &err) == LC_OK, "prep turned.nhdr: %s", err.msg);
  lc_source_close(src);
  lc_Brick *b = lc_brick_open(out, &err);
  CHECK(b != NULL, "open turned.lcv: %s", err.msg);
  if (!b) return;
  const lc_BrickHeader *h = lc_brick_header(b);
  int exact = h->version == 2 && h->space == LC_SPACE_RAS && h->table_offset == LC_BRICK_HEADER_BYTES;
  for (int r = 0; r < 3; r++) {
    exact &= h->origin[r] == origin[r];
    for (int c = 0; c < 3; c++) exact &= h->affine[r][c] == dirs[c][r];
    exact &= h->spacing[r] == sqrt(dirs[r][0] * dirs[r][0] + dirs[r][1] * dirs[r][1] + dirs[r][2] * dirs[r][2]);
  }
  CHECK(exact, "version 2 keeps the affine, origin, space and spacing (version %u, space %d)", h->version, h->space);
  lc_brick_close(b);
}

/* A version 1 file (the 256-byte header, made here from a version 2 file of
   an input without orientation) opens as diag(spacing) with the box's corner
   at 0 and decodes and renders as the version 2 file does; a header size that
   does not go with its version, or a later version, is refused. */
static void check_version1_opens_as_identity(void)
{
  const uint32_t d[3] = {37, 23, 19};
  uint16_t *v = malloc(sizeof *v * d[0] * d[1] * d[2]);
  for (size_t i = 0; i < (size_t)d[0] * d[1] * d[2]; i++) v[i] = (uint16_t)(rng() % 4000);
  lc_Brick *b2 = prep_raw("v2.raw", v, sizeof *v * d[0] * d[1] * d[2], d, LC_U16, 8, 32, 2);
  free(v);
  if (!b2) return;
  char v2[1100], v1[1100], bad[1100];
  tmp_path(v2, sizeof v2, "v2.raw.lcv");
  tmp_path(v1, sizeof v1, "v1.lcv");
  tmp_path(bad, sizeof bad, "v1-bad.lcv");
  size_t n;
  unsigned char *file = read_whole(v2, &n);
  CHECK(file && n > LC_BRICK_HEADER_BYTES, "read %s", v2);
  if (!file) return;
  /* docs/FORMAT.md: drop the version 2 part of the header, move the offsets by it */
  const size_t cut = LC_BRICK_HEADER_BYTES - LC_BRICK_V1_HEADER_BYTES;
  unsigned char *old = malloc(n - cut);
  memcpy(old, file, LC_BRICK_V1_HEADER_BYTES);
  memcpy(old + LC_BRICK_V1_HEADER_BYTES, file + LC_BRICK_HEADER_BYTES, n - LC_BRICK_HEADER_BYTES);
  put_le32(old + 8, 1);
  put_le32(old + 12, LC_BRICK_V1_HEADER_BYTES);
  const uint64_t table = LC_BRICK_V1_HEADER_BYTES, data = le64(file + 144) - cut;
  for (int i = 0; i < 8; i++) old[128 + i] = (unsigned char)(table >> (8 * i)), old[144 + i] = (unsigned char)(data >> (8 * i));
  put_le32(old + 252, (uint32_t)crc32(0, old, 252));
  store_file(v1, old, n - cut);
  lc_Err err = {0};
  lc_Brick *b1 = lc_brick_open(v1, &err);
  CHECK(b1 != NULL, "a version 1 file opens: %s", err.msg);
  if (b1) {
    const lc_BrickHeader *h = lc_brick_header(b1), *h2 = lc_brick_header(b2);
    int identity = h->version == 1 && h->space == LC_SPACE_UNKNOWN;
    for (int r = 0; r < 3; r++) {
      identity &= h->origin[r] == 0.5 * h->spacing[r] && h->origin[r] == h2->origin[r];
      for (int c = 0; c < 3; c++) identity &= h->affine[r][c] == (r == c ? h->spacing[r] : 0);
    }
    CHECK(identity, "version 1: diag(spacing), origin spacing / 2, space unknown (version %u)", h->version);
    const size_t bytes = (size_t)lc_brick_level_bytes(h, 0);
    void *l1 = malloc(bytes), *l2 = malloc(bytes);
    int same = 1;
    for (uint32_t e = 0; e < h->nblocks; e++)
      for (uint32_t k = 0; k < h->levels; k++) {
        same &= lc_brick_read_level(b1, NULL, e, (int)k, l1, &err) == LC_OK &&
                lc_brick_read_level(b2, NULL, e, (int)k, l2, &err) == LC_OK &&
                memcmp(l1, l2, (size_t)lc_brick_level_bytes(h, (int)k)) == 0;
      }
    CHECK(same, "version 1 levels decode as version 2's: %s", err.msg);
    free(l1);
    free(l2);
    lc_Reference *r1 = lc_reference_new(b1, &err), *r2 = lc_reference_new(b2, &err);
    lc_RenderOptions opt = lc_render_defaults();
    opt.width = opt.height = 32;
    const double ramp[2][5] = {{0, 0, 0, 0, 0}, {1, 1, 0.8, 0.6, 0.3}};
    lc_TF tf;
    lc_tf_init(&tf, ramp, 2, 0, &err);
    opt.tf = &tf;
    opt.camera = (lc_Camera){.eye = {9, -60, 20}, .target = {9, 11, 19}, .up = {0, 0, 1}, .fov = 30};
    lc_Image *i1 = NULL, *i2 = NULL;
    CHECK(r1 && r2 && lc_reference_render(r1, &opt, &i1, NULL, &err) == LC_OK &&
              lc_reference_render(r2, &opt, &i2, NULL, &err) == LC_OK &&
              memcmp(i1->rgba, i2->rgba, 32 * 32 * 4) == 0,
          "version 1 renders as version 2: %s", err.msg);
    int lit = 0;
    for (size_t p = 0; i1 && p < 32 * 32; p++) lit += i1->rgba[4 * p] > 0;
    CHECK(lit > 100, "the view sees the volume (%d lit pixels)", lit);
    lc_image_free(i1);
    lc_image_free(i2);
    lc_reference_free(r1);
    lc_reference_free(r2);
    lc_brick_close(b1);
  }
  /* version 1 with version 2's header size, and version 3 */
  for (int k = 0; k < 2; k++) {
    memcpy(old, file, LC_BRICK_V1_HEADER_BYTES);
    put_le32(old + 8, k ? 3 : 1);
    put_le32(old + 12, LC_BRICK_HEADER_BYTES);
    store_file(bad, old, LC_BRICK_V1_HEADER_BYTES);
    memset(&err, 0, sizeof err);
    lc_Brick *x = lc_brick_open(bad, &err);
    CHECK(!x && err.code == LC_E_UNSUPPORTED && strstr(err.msg, "version"), "bad version %d: %s", k, err.msg);
    lc_brick_close(x);
  }
  free(old);
  free(file);
  lc_brick_close(b2);
}

/* Single flipped bytes: a real brick file with one byte changed at many
   offsets (every header byte, 200 spread over the block table, 200 over the
   frames and the first bytes of every frame), each byte XOR 0xFF and with
   one bit flipped. Each copy must be read correctly or refused with a clear
   error: the open fails with a message that names the file, or the header,
   every block's metadata and histogram are the original's and every level
   decodes to the original's bytes or fails with such a message. Each copy is
   checked in a child of its own, which must not die. */
enum { FLIP_REFUSED, FLIP_READ, FLIP_CHANGED_META, FLIP_CHANGED_DATA, FLIP_UNCLEAR };

static int same_meta(const lc_Brick *a, const lc_Brick *b)
{
  const lc_BrickHeader *h = lc_brick_header(a);
  if (memcmp(h, lc_brick_header(b), sizeof *h) != 0) return 0;
  for (uint32_t e = 0; e < h->nblocks; e++) {
    const lc_BlockMeta *x = lc_brick_block(a, e), *y = lc_brick_block(b, e);
    if (memcmp(x->pos, y->pos, sizeof x->pos) != 0 || x->min != y->min || x->max != y->max || x->mean != y->mean ||
        memcmp(x->rms, y->rms, sizeof x->rms[0] * h->levels) != 0 ||
        memcmp(x->offset, y->offset, sizeof x->offset[0] * h->levels) != 0 ||
        memcmp(x->csize, y->csize, sizeof x->csize[0] * h->levels) != 0 ||
        memcmp(lc_brick_histogram(a, e), lc_brick_histogram(b, e), sizeof(uint32_t) * h->bins) != 0)
      return 0;
  }
  return 1;
}

/* What a flipped copy at path does against the original (levels: every level
   of every block decoded, one after the other). */
static int flip_outcome(const lc_Brick *orig, const uint8_t *levels, const char *path)
{
  lc_Err err = {0};
  lc_Brick *c = lc_brick_open(path, &err);
  if (!c) return strncmp(err.msg, path, strlen(path)) == 0 && strlen(err.msg) > strlen(path) + 2 ? FLIP_REFUSED
                                                                                              : FLIP_UNCLEAR;
  int outcome = FLIP_READ;
  if (!same_meta(orig, c)) outcome = FLIP_CHANGED_META;
  const lc_BrickHeader *h = lc_brick_header(orig);
  uint8_t *buf = malloc((size_t)lc_brick_level_bytes(h, 0));
  size_t at = 0;
  for (uint32_t e = 0; buf && outcome == FLIP_READ && e < h->nblocks; e++)
    for (uint32_t l = 0; outcome == FLIP_READ && l < h->levels; l++) {
      size_t n = (size_t)lc_brick_level_bytes(h, (int)l);
      err.msg[0] = 0;
      if (lc_brick_read_level(c, NULL, e, (int)l, buf, &err) == LC_OK) {
        if (memcmp(buf, levels + at, n) != 0) outcome = FLIP_CHANGED_DATA;
      } else if (strncmp(err.msg, path, strlen(path)) != 0) outcome = FLIP_UNCLEAR;
      at += n;
    }
  free(buf);
  lc_brick_close(c);
  return outcome;
}

static void check_single_byte_flips(void)
{
  const uint32_t d[3] = {20, 17, 13};
  static uint16_t v[20 * 17 * 13];
  for (size_t i = 0; i < sizeof v / sizeof v[0]; i++) v[i] = (uint16_t)(i % 7 == 0 ? 3000 : (i * 40503u) % 1024);
  lc_Brick *b = prep_raw("flips.raw", v, sizeof v, d, LC_U16, 8, 16, 1);
  if (!b) return;
  const lc_BrickHeader *h = lc_brick_header(b);
  size_t n;
  uint8_t *orig = read_whole(lc_brick_path(b), &n), *levels = malloc((size_t)all_levels_bytes(h));
  uint8_t *copy = malloc(n);
  CHECK(orig && levels && copy, "flips: read %s", lc_brick_path(b));
  if (!orig || !levels || !copy) return;
  size_t at = 0;
  lc_Err err = {0};
  for (uint32_t e = 0; e < h->nblocks; e++)
    for (uint32_t l = 0; l < h->levels; l++) {
      CHECK(lc_brick_read_level(b, NULL, e, (int)l, levels + at, &err) == LC_OK, "flips: original: %s", err.msg);
      at += (size_t)lc_brick_level_bytes(h, (int)l);
    }
  /* The offsets: the whole header, spread over table and frames, each frame's start. */
  size_t offsets[1024], count = 0;
  for (size_t o = 0; o < h->table_offset; o++) offsets[count++] = o;
  for (int i = 0; i < 200; i++) offsets[count++] = (size_t)(h->table_offset + h->table_bytes * (uint64_t)i / 200);
  for (int i = 0; i < 200; i++) offsets[count++] = (size_t)(h->data_offset + h->data_bytes * (uint64_t)i / 200);
  for (uint32_t e = 0; e < h->nblocks && count + 8 <= sizeof offsets / sizeof *offsets; e++)
    for (int k = 0; k < 8; k++) offsets[count++] = (size_t)(h->data_offset + lc_brick_block(b, e)->offset[0]) + (size_t)k * 3;
  char bad[1200];
  tmp_path(bad, sizeof bad, "flipped.lcv");
  int tally[5] = {0}, killed = 0;
  for (size_t i = 0; i < count; i++)
    for (int variant = 0; variant < 2; variant++) {
      memcpy(copy, orig, n);
      copy[offsets[i]] ^= variant ? (uint8_t)(1u << (offsets[i] % 8)) : 0xFF;
      FILE *o = fopen(bad, "wb");
      if (!o || fwrite(copy, 1, n, o) != n || fclose(o) != 0) abort();
      const pid_t pid = fork();
      if (pid == 0) {
        alarm(20);
        _exit(flip_outcome(b, levels, bad));
      }
      int status = 0;
      waitpid(pid, &status, 0);
      if (!WIFEXITED(status)) {
        killed++;
        CHECK(0, "flip at byte %zu (%s): the reader died", offsets[i], variant ? "one bit" : "xor 0xff");
        continue;
      }
      int r = WEXITSTATUS(status);
      tally[r < 5 ? r : FLIP_UNCLEAR]++;
      CHECK(r == FLIP_REFUSED || r == FLIP_READ, "flip at byte %zu (%s): %s", offsets[i],
            variant ? "one bit" : "xor 0xff",
            r == FLIP_CHANGED_META ? "opened with other metadata" : r == FLIP_CHANGED_DATA ? "a level decoded to other data"
                                                                                        : "an error that does not name the file");
    }
  printf("  single flipped bytes: %zu copies: %d refused at open, %d opened (every level the original's or refused), "
         "%d wrong, %d killed\n", 2 * count, tally[FLIP_REFUSED], tally[FLIP_READ],
         tally[FLIP_CHANGED_META] + tally[FLIP_CHANGED_DATA] + tally[FLIP_UNCLEAR], killed);
  CHECK(tally[FLIP_REFUSED] > 0 && tally[FLIP_READ] > 0, "flips: both outcomes reached (%d refused, %d opened)",
        tally[FLIP_REFUSED], tally[FLIP_READ]);
  unlink(bad);
  free(orig);
  free(copy);
  free(levels);
  lc_brick_close(b);
}

int main(void)
{
  CHECK_RNG_SEED(987654321ull);
  const char *base = getenv("LODCAST_TMP");
  snprintf(tmpdir, sizeof tmpdir, "%s/brickfile-XXXXXX", base && *base ? base : "/tmp");
  if (!mkdtemp(tmpdir)) return 1;
  const uint32_t odd[3] = {37, 23, 19}, cube[3] = {32, 32, 32}, thin[3] = {70, 5, 41};
  const uint32_t wide[3] = {136, 130, 12}; /* 289 blocks a slab: more than one gathered write */
  check_u16_roundtrip(odd, 8, 32, 2);
  check_u16_roundtrip(wide, 8, 32, 2);
  check_u16_roundtrip(odd, 16, 16, 1);
  check_u16_roundtrip(cube, 16, 256, 2);
  check_u16_roundtrip(thin, 32, 64, 2);
  check_quantisation();
  check_scaled_integers();
  check_concurrent_reads();
  check_thread_count_invariance();
  check_normalise();
  check_damaged_files();
  check_version2_affine();
  check_version1_opens_as_identity();
  check_single_byte_flips();
  char cmd[1200];
  snprintf(cmd, sizeof cmd, "rm -rf '%s'", tmpdir);
  if (system(cmd) != 0) return 1;
  return check_summary();
}
