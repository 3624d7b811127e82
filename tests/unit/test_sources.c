/* Every reader on the real test volumes (dims, spacing, type, min, max, mean
   and two voxels, as computed independently from the files), the raw reader,
   the generators, the spacing check, and mutated NRRD and MetaImage headers
   (each opened and read in a child process, which must not die of a signal). */
#include <signal.h>
#include <stdint.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "check.h"
#include "source.h"

typedef struct Expect {
  const char *file, *format;
  uint32_t dims[3];
  double spacing[3];
  lc_VoxelType type;
  double min, max, mean, v123, centre;
} Expect;

/* From a separate pure-Python decoder of the same files (see tests/data/README.md). */
static const Expect volumes[] = {
  {"aneurism-256-u8/aneurism.nhdr", "nrrd", {256, 256, 256}, {1, 1, 1}, LC_U8, 0, 255, 1.06921, 0, 0},
  {"bonsai-256-u8/bonsai.nii.gz", "nifti", {256, 256, 256}, {1, 1, 1}, LC_U8, 0, 255, 13.4648, 40, 69},
  {"ct-abdomen-122x101x112-i32/example_ct.nii.gz", "nifti", {122, 101, 112}, {3, 3, 3}, LC_I32, -1207, 3382, -360.02, -1023, 164},
  {"ct-chest-256x256x133-u8/LIDC2.mha", "metaimage", {256, 256, 133}, {1.40625, 1.40625, 2.5}, LC_U8, 0, 255, 7.05451, 0, 128},
  {"ct-head-64x64x93-i16/quarter.nhdr", "nrrd", {64, 64, 93}, {3.2, 3.2, 1.5}, LC_I16, 0, 3926, 507.687, 0, 122},
  {"engine-256x256x128-u8/engine.nii.gz", "nifti", {256, 256, 128}, {1, 1, 1}, LC_U8, 0, 255, 20.6936, 0, 136},
  {"heptane-302-u8/heptane.nii.gz", "nifti", {302, 302, 302}, {1, 1, 1}, LC_U8, 0, 255, 7.76586, 0, 39},
  {"hydrogen-64-f32/hydrogen.nhdr", "nrrd", {64, 64, 64}, {1, 1, 1}, LC_F32, 0, 1, 0.0185242, 0, 0},
  {"tooth-103x94x161-u16be/tooth.nhdr", "nrrd", {103, 94, 161}, {1, 1, 1}, LC_U16, 0, 1300, 526.871, 397, 783},
};

typedef struct Scan {
  double min, max, sum;
  double v123, centre;
} Scan;

/* Reads the whole source in slabs of `chunk` slices. */
static int scan_source(lc_Source *s, uint32_t chunk, Scan *out)
{
  const lc_SourceInfo *in = &s->info;
  const uint32_t nx = in->dims[0], ny = in->dims[1], nz = in->dims[2];
  void *buf = malloc(lc_source_slice_bytes(in) * chunk);
  Scan sc = {1e300, -1e300, 0, 0, 0};
  lc_Err err = {0};
  for (uint32_t z = 0; z < nz; z += chunk) {
    uint32_t n = nz - z < chunk ? nz - z : chunk;
    if (lc_source_read(s, buf, n, &err) != LC_OK) {
      fprintf(stderr, "read: %s\n", err.msg);
      free(buf);
      return -1;
    }
    for (size_t i = 0; i < (size_t)nx * ny * n; i++) {
      double v = in->value_scale * lc_voxel_get(buf, in->type, i) + in->value_offset;
      sc.min = v < sc.min ? v : sc.min;
      sc.max = v > sc.max ? v : sc.max;
      sc.sum += v;
      size_t x = i % nx, y = (i / nx) % ny, zz = z + i / ((size_t)nx * ny);
      if (x == 1 && y == 2 && zz == 3) sc.v123 = v;
      if (x == nx / 2 && y == ny / 2 && zz == nz / 2) sc.centre = v;
    }
  }
  free(buf);
  *out = sc;
  return 0;
}

static void test_volume(const Expect *e)
{
  char path[1024];
  snprintf(path, sizeof path, "%s/%s", check_data_dir(), e->file);
  lc_Err err = {0};
  lc_Source *s = lc_source_open(path, NULL, &err);
  CHECK(s != NULL, "%s: %s", e->file, err.msg);
  if (!s) return;
  const lc_SourceInfo *in = &s->info;
  CHECK(strcmp(in->format, e->format) == 0, "%s: format %s", e->file, in->format);
  CHECK(memcmp(in->dims, e->dims, sizeof e->dims) == 0, "%s: dims %ux%ux%u", e->file, in->dims[0], in->dims[1], in->dims[2]);
  for (int a = 0; a < 3; a++) CHECK_NEAR(in->spacing[a], e->spacing[a], 1e-9, e->file);
  CHECK(in->type == e->type, "%s: type %s", e->file, lc_voxel_name(in->type));
  Scan sc;
  if (scan_source(s, 7, &sc) == 0) {
    double n = (double)e->dims[0] * e->dims[1] * e->dims[2];
    CHECK(sc.min == e->min && sc.max == e->max, "%s: range %g..%g", e->file, sc.min, sc.max);
    CHECK_NEAR(sc.sum / n, e->mean, 1e-5 * fabs(e->mean) + 1e-6, e->file);
    CHECK(sc.v123 == e->v123 && sc.centre == e->centre, "%s: voxels %g %g", e->file, sc.v123, sc.centre);
  }
  /* Rewind gives the same data again (prep reads twice). */
  Scan again;
  CHECK(lc_source_rewind(s, &err) == LC_OK && scan_source(s, 16, &again) == 0 && again.sum == sc.sum,
        "%s: rewind and read again", e->file);
  lc_source_close(s);
}

static void test_raw(void)
{
  const char *base = getenv("LODCAST_TMP");
  char path[1024];
  snprintf(path, sizeof path, "%s/raw-%d.bin", base && *base ? base : "/tmp", (int)getpid());
  /* 3 header bytes, then 4x3x2 big-endian i16 counting from -5 */
  FILE *f = fopen(path, "wb");
  fwrite("HDR", 1, 3, f);
  for (int i = 0; i < 24; i++) {
    int16_t v = (int16_t)(i - 5);
    uint8_t be[2] = {(uint8_t)((uint16_t)v >> 8), (uint8_t)v};
    fwrite(be, 1, 2, f);
  }
  fclose(f);
  lc_RawOptions raw = {.has_dims = 1, .dims = {4, 3, 2}, .type = LC_I16, .big_endian = 1,
                       .spacing = {0.5, 0.5, 2}, .offset = 3};
  lc_Err err = {0};
  lc_Source *s = lc_source_open(path, &raw, &err);
  CHECK(s != NULL, "raw open: %s", err.msg);
  if (s) {
    int16_t v[24];
    CHECK(lc_source_read(s, v, 2, &err) == LC_OK, "raw read: %s", err.msg);
    int ok = 1;
    for (int i = 0; i < 24; i++) ok &= v[i] == i - 5;
    CHECK(ok, "big-endian i16 after a 3-byte offset");
    CHECK(s->info.spacing[2] == 2.0, "raw spacing");
    lc_source_close(s);
  }
  raw.dims[2] = 3; /* announces more than the file holds */
  s = lc_source_open(path, &raw, &err);
  CHECK(s == NULL && strstr(err.msg, path) && strstr(err.msg, "truncated"), "short raw file: %s", err.msg);
  lc_source_close(s);
  remove(path);
}

static void test_generators(void)
{
  lc_Err err = {0};
  lc_Source *s = lc_source_open("gen:marschner-lobb:41", NULL, &err);
  CHECK(s && s->info.type == LC_F32 && s->info.dims[2] == 41, "marschner-lobb: %s", err.msg);
  Scan sc;
  if (s && scan_source(s, 5, &sc) == 0) CHECK(sc.min >= 0 && sc.max <= 1 && sc.max > 0.9, "ML range %g..%g", sc.min, sc.max);
  lc_source_close(s);

  s = lc_source_open("gen:sphere-shells:30,20,10", NULL, &err);
  CHECK(s && s->info.type == LC_U16 && s->info.dims[0] == 30 && s->info.dims[1] == 20, "sphere-shells: %s", err.msg);
  if (s && scan_source(s, 3, &sc) == 0) CHECK(sc.min == 0 && sc.max > 1000, "shells range %g..%g", sc.min, sc.max);
  lc_source_close(s);

  Scan a, b, c;
  lc_Source *n1 = lc_source_open("gen:noise:17,9,33:7", NULL, &err);
  lc_Source *n2 = lc_source_open("gen:noise:17,9,33:7", NULL, &err);
  lc_Source *n3 = lc_source_open("gen:noise:17,9,33:8", NULL, &err);
  CHECK(n1 && n2 && n3, "noise: %s", err.msg);
  if (n1 && n2 && n3 && scan_source(n1, 4, &a) == 0 && scan_source(n2, 33, &b) == 0 && scan_source(n3, 4, &c) == 0)
    CHECK(a.sum == b.sum && a.sum != c.sum, "noise is deterministic per seed and differs between seeds");
  lc_source_close(n1);
  lc_source_close(n2);
  lc_source_close(n3);

  const char *bad[] = {"gen:noise:0,4,4", "gen:sphere-shells:4,4", "gen:what:3", "gen:marschner-lobb:x",
                       "gen:upscale:0.5:foo.nrrd", "gen:noise:4000000,4000000,4000000"};
  for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
    s = lc_source_open(bad[i], NULL, &err);
    CHECK(s == NULL && strstr(err.msg, bad[i]), "bad generator %s: %s", bad[i], err.msg);
    lc_source_close(s);
  }
}

static void test_upscale(void)
{
  char spec[1200], path[1024];
  snprintf(path, sizeof path, "%s/ct-head-64x64x93-i16/quarter.nhdr", check_data_dir());
  lc_Err err = {0};
  snprintf(spec, sizeof spec, "gen:upscale:1:%s", path);
  lc_Source *one = lc_source_open(spec, NULL, &err), *orig = lc_source_open(path, NULL, &err);
  Scan a, b;
  CHECK(one && orig && scan_source(one, 10, &a) == 0 && scan_source(orig, 10, &b) == 0 && a.sum == b.sum,
        "upscale by 1 is the identity: %s", err.msg);
  lc_source_close(one);
  lc_source_close(orig);

  snprintf(spec, sizeof spec, "gen:upscale:2:%s", path);
  lc_Source *up = lc_source_open(spec, NULL, &err);
  CHECK(up && up->info.dims[0] == 128 && up->info.dims[2] == 186 && up->info.type == LC_I16, "upscale 2: %s", err.msg);
  if (!up) return;
  CHECK_NEAR(up->info.spacing[0], 1.6, 1e-12, "upscaled spacing halves");
  /* Output voxel (2i+1) sits at source coordinate i + 0.25: 3/4 of voxel i, 1/4 of i+1. */
  orig = lc_source_open(path, NULL, &err);
  int16_t *src = malloc(64 * 64 * 93 * 2), *dst = malloc(128 * 128 * 186 * 2);
  lc_source_read(orig, src, 93, &err);
  lc_source_read(up, dst, 186, &err);
  int bad = 0;
  for (int z = 10; z < 12; z++)
    for (int y = 20; y < 22; y++)
      for (int x = 30; x < 33; x++) {
        double e = 0;
        for (int c = 0; c < 8; c++) {
          int dx = c & 1, dy = (c >> 1) & 1, dz = c >> 2;
          e += (dx ? 0.25 : 0.75) * (dy ? 0.25 : 0.75) * (dz ? 0.25 : 0.75) *
               src[((z + dz) * 64 + y + dy) * 64 + x + dx];
        }
        bad += dst[((2 * z + 1) * 128 + 2 * y + 1) * 128 + 2 * x + 1] != (int16_t)lrint(e);
      }
  CHECK(bad == 0, "%d upscaled voxels differ from trilinear interpolation", bad);
  free(src);
  free(dst);
  lc_source_close(orig);
  lc_source_close(up);
}

static void test_spacing_check(void)
{
  lc_Err err = {0};
  const double good[3] = {LC_SPACING_MIN, 1.5, LC_SPACING_MAX};
  CHECK(lc_check_spacing("v.mha", "ElementSpacing", good, &err) == LC_OK, "%s", err.msg);
  const double bad[][3] = {{0, 1, 1}, {1, -1, 1}, {1, 1, NAN}, {INFINITY, 1, 1}, {1, 1e-12, 1}, {1, 1, 2e9}};
  for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
    memset(&err, 0, sizeof err);
    int rc = lc_check_spacing("v.mha", "ElementSpacing", bad[i], &err);
    CHECK(rc == LC_E_RANGE && strstr(err.msg, "v.mha: ElementSpacing along"), "case %zu: %d %s", i, rc, err.msg);
  }
}

/* ---- orientation ---- */

/* What each test volume's header says of its place in world: the MetaImage
   chest (ITK, LPS: y and z flipped), the NIfTI sforms (RAS, axis-aligned with
   an origin), and the NRRDs, which give no space directions. */
static void test_orientation(void)
{
  static const struct {
    const char *file;
    int oriented;
    lc_AnatomicalSpace space;
    double diag[3], origin[3];
  } cases[] = {
    {"ct-chest-256x256x133-u8/LIDC2.mha", 1, LC_SPACE_LPS, {1.40625, -1.40625, -2.5}, {0, 360, 332.5}},
    {"ct-abdomen-122x101x112-i32/example_ct.nii.gz", 1, LC_SPACE_RAS, {3, 3, 3}, {-177.956329, 11.319, 94.301758}},
    {"bonsai-256-u8/bonsai.nii.gz", 1, LC_SPACE_RAS, {1, 1, 1}, {-127, -127, -128}},
    {"ct-head-64x64x93-i16/quarter.nhdr", 0, LC_SPACE_UNKNOWN, {0, 0, 0}, {0, 0, 0}},
    {"tooth-103x94x161-u16be/tooth.nhdr", 0, LC_SPACE_UNKNOWN, {0, 0, 0}, {0, 0, 0}},
  };
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    char path[1024];
    snprintf(path, sizeof path, "%s/%s", check_data_dir(), cases[i].file);
    lc_Err err = {0};
    lc_Source *s = lc_source_open(path, NULL, &err);
    CHECK(s != NULL, "%s: %s", cases[i].file, err.msg);
    if (!s) continue;
    const lc_SourceInfo *in = &s->info;
    CHECK(in->oriented == cases[i].oriented && in->space == cases[i].space, "%s: oriented %d, space %s",
          cases[i].file, in->oriented, lc_space_name(in->space));
    for (int r = 0; in->oriented && r < 3; r++) {
      for (int c = 0; c < 3; c++) CHECK_NEAR(in->affine[r][c], r == c ? cases[i].diag[r] : 0, 1e-12, cases[i].file);
      CHECK_NEAR(in->origin[r], cases[i].origin[r], 1e-5, cases[i].file);
      CHECK_NEAR(in->spacing[r], fabs(cases[i].diag[r]), 1e-12, "spacing is the column's norm");
    }
    lc_source_close(s);
  }
  /* gen:upscale keeps the box where it was: its corner, and its far corner, in world */
  char spec[1200];
  snprintf(spec, sizeof spec, "gen:upscale:2:%s/ct-chest-256x256x133-u8/LIDC2.mha", check_data_dir());
  lc_Err err = {0};
  lc_Source *up = lc_source_open(spec, NULL, &err), *orig = lc_source_open(spec + strlen("gen:upscale:2:"), NULL, &err);
  CHECK(up && orig && up->info.oriented && up->info.space == LC_SPACE_LPS, "upscaled chest oriented: %s", err.msg);
  for (int r = 0; up && orig && r < 3; r++) {
    double corner_up = up->info.origin[r], corner = orig->info.origin[r], far_up = 0, far = 0;
    for (int c = 0; c < 3; c++) {
      corner_up -= 0.5 * up->info.affine[r][c];
      corner -= 0.5 * orig->info.affine[r][c];
      far_up += up->info.affine[r][c] * up->info.dims[c];
      far += orig->info.affine[r][c] * orig->info.dims[c];
    }
    CHECK_NEAR(corner_up, corner, 1e-9, "upscaled box corner");
    CHECK_NEAR(far_up, far, 1e-9, "upscaled box extent");
  }
  lc_source_close(up);
  lc_source_close(orig);
}

/* ---- mutated headers ---- */

/* Headers the mutations start from; the number says where the file goes:
   0 .nrrd with 512 data bytes attached, 1 .nhdr, 2 .mha with 512 bytes attached,
   3 .mhd. The detached ones name fz1.raw, fz2.raw, fz.raw (each 512 bytes). */
static const struct { int kind; const char *text; } fuzz_seeds[] = {
  {0, "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 8 8 8\nencoding: raw\nspacings: 1 1 2\n\n"},
  {0, "NRRD0005\ntype: short\ndimension: 3\nsizes: 4 8 8\nendian: big\nencoding: raw\nspace: RAS\n"
      "space directions: (1,0,0) (0,1,0) (0,0,2)\nspace origin: (0,0,0)\nkinds: domain domain domain\n"
      "content: x\nk:=v\n# c\n\n"},
  {1, "NRRD0004\ntype: short\ndimension: 3\nsizes: 8 8 8\nendian: little\nencoding: raw\n"
      "data file: fz%d.raw 1 2 1\n"},
  {1, "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 8 8 16\nencoding: raw\nline skip: 0\nbyte skip: 0\n"
      "data file: LIST 2\nfz1.raw\nfz2.raw\n"},
  {1, "NRRD0004\ntype: float\ndimension: 3\nsizes: 4 4 8\nencoding: raw\nbyte skip: -1\ndata file: fz.raw\n"},
  {2, "ObjectType = Image\nNDims = 3\nDimSize = 8 8 8\nElementSpacing = 1 1 2\nElementType = MET_UCHAR\n"
      "BinaryDataByteOrderMSB = False\nElementDataFile = LOCAL\n"},
  {3, "ObjectType = Image\nNDims = 3\nDimSize = 4 8 8\nElementType = MET_SHORT\nHeaderSize = 0\n"
      "ElementDataFile = fz.raw\n"},
};

/* Text a mutation inserts: format conversions, numbers at the edges, field names. */
static const char *const fuzz_words[] = {
  "%s", "%n", "%d", "%x", "%999999d", "%%", "%", "1e400", "-1", "0", "nan", "inf", "2147483647",
  "-2147483648", "99999999999", "4294967297", "\n", "\n\n", ":=", ": ", "LIST", "data file: ",
  "sizes: ", "spacings: ", "space directions: ", "space dimension: 4\n", "dimension: 16\n", "(", ")",
  ",", "none", "encoding: gzip\n", "line skip: 99\n", "byte skip: -1\n", "type: double\n", "\r",
  "ElementSpacing = ", "DimSize = ", "HeaderSize = -1\n", "CompressedData = True\n", " = ", "\t",
};

/* One mutation of buf (length *n, room for cap bytes). */
static void fuzz_mutate(char *buf, size_t *n, size_t cap)
{
  size_t at = *n ? rng() % *n : 0;
  switch (rng() % 5) {
  case 0: /* a byte replaced */
    if (*n) buf[at] = (char)(rng() % 4 ? " %d0:\n,.()-e#="[rng() % 15] : (int)(rng() % 256));
    break;
  case 1: /* a word inserted */
  case 2: {
    const char *w = fuzz_words[rng() % (sizeof fuzz_words / sizeof fuzz_words[0])];
    size_t len = strlen(w);
    if (*n + len > cap) break;
    memmove(buf + at + len, buf + at, *n - at);
    memcpy(buf + at, w, len);
    *n += len;
    break;
  }
  case 3: { /* a long run of one character (teem's line buffers) */
    size_t len = 800 + rng() % 2400;
    if (*n + len > cap) break;
    memmove(buf + at + len, buf + at, *n - at);
    memset(buf + at, "a 1%"[rng() % 4], len);
    *n += len;
    break;
  }
  default: { /* a range deleted */
    size_t len = *n - at < 16 ? *n - at : rng() % 16;
    memmove(buf + at, buf + at + len, *n - at - len);
    *n -= len;
  }
  }
}

static int write_file(const char *path, const void *data, size_t n)
{
  FILE *f = fopen(path, "wb");
  if (!f) return -1;
  int rc = fwrite(data, 1, n, f) == n ? 0 : -1;
  return fclose(f) == 0 ? rc : -1;
}

/* Opens and reads path in a child process; the child's wait status. */
static int open_in_child(const char *path)
{
  fflush(NULL);
  pid_t pid = fork();
  if (pid == 0) {
    alarm(10); /* a hang ends as SIGALRM */
    if (!freopen("/dev/null", "w", stderr)) _exit(3);
    lc_Err err = {0};
    lc_Source *s = lc_source_open(path, NULL, &err);
    if (!s) _exit(1);
    const lc_SourceInfo *in = lc_source_info(s);
    size_t bytes = lc_source_slice_bytes(in);
    void *slice = bytes <= ((size_t)64 << 20) ? malloc(bytes) : NULL;
    for (uint32_t z = 0; slice && z < in->dims[2]; z++)
      if (lc_source_read(s, slice, 1, &err) != LC_OK) break;
    free(slice);
    lc_source_close(s);
    _exit(0);
  }
  int status = -1;
  if (pid < 0 || waitpid(pid, &status, 0) != pid) return -1;
  return status;
}

enum { FUZZ_RUNS = 400, FUZZ_CAP = 1 << 16 };

static void test_mutated_headers(void)
{
  char dir[] = "/tmp/lodcast-fuzz-XXXXXX";
  const char *tmp = getenv("LODCAST_TMP");
  char base[1024];
  if (tmp && *tmp) snprintf(base, sizeof base, "%s/fuzz-XXXXXX", tmp);
  else snprintf(base, sizeof base, "%s", dir);
  if (!mkdtemp(base)) {
    CHECK(0, "mkdtemp %s", base);
    return;
  }
  static char buf[FUZZ_CAP + 512];
  char data[512], path[1100];
  for (size_t i = 0; i < sizeof data; i++) data[i] = (char)(i * 7 + (i >> 3));
  const char *const names[] = {"fz1.raw", "fz2.raw", "fz.raw"};
  for (int k = 0; k < 3; k++) {
    snprintf(path, sizeof path, "%s/%s", base, names[k]);
    CHECK(write_file(path, data, sizeof data) == 0, "cannot write %s", path);
  }
  static const char *const ext[] = {"nrrd", "nhdr", "mha", "mhd"};
  CHECK_RNG_SEED(20261215);
  int crashed = 0, opened = 0;
  for (int run = 0; run < FUZZ_RUNS; run++) {
    int seed = (int)(rng() % (sizeof fuzz_seeds / sizeof fuzz_seeds[0]));
    int kind = fuzz_seeds[seed].kind;
    size_t n = strlen(fuzz_seeds[seed].text);
    memcpy(buf, fuzz_seeds[seed].text, n);
    for (int m = 1 + (int)(rng() % 3); m > 0; m--) fuzz_mutate(buf, &n, FUZZ_CAP);
    if (kind == 0 || kind == 2) {
      memcpy(buf + n, data, sizeof data);
      n += sizeof data;
    }
    snprintf(path, sizeof path, "%s/run%d.%s", base, run, ext[kind]);
    if (write_file(path, buf, n) != 0) {
      CHECK(0, "cannot write %s", path);
      break;
    }
    int status = open_in_child(path);
    int died = status == -1 || WIFSIGNALED(status);
    CHECK(!died, "mutated header %s (seed %d) %s %d; the file is kept", path, seed,
          status == -1 ? "fork/wait failed" : "killed by signal", status == -1 ? 0 : WTERMSIG(status));
    if (died) crashed++;
    else if (WEXITSTATUS(status) == 0) opened++;
    if (!died) unlink(path);
  }
  /* The mutations must leave some inputs good, or the readers' paths past the header go untested. */
  CHECK(opened > FUZZ_RUNS / 20, "only %d of %d mutated headers opened", opened, FUZZ_RUNS);
  for (int k = 0; k < 3 && !crashed; k++) {
    snprintf(path, sizeof path, "%s/%s", base, names[k]);
    unlink(path);
  }
  if (!crashed) rmdir(base);
}

int main(void)
{
  for (size_t i = 0; i < sizeof volumes / sizeof volumes[0]; i++) test_volume(&volumes[i]);
  test_raw();
  test_generators();
  test_upscale();
  test_spacing_check();
  test_orientation();
  test_mutated_headers();
  return check_summary();
}
