/* Image metrics and PNG I/O: sRGB -> CIELAB against known values, CIE76, CIEDE2000
   against the published test data of Sharma, Wu and Dalal (2005), the statistics
   of lc_image_diff on constructed cases, heat maps, the font, PNG round trips and
   determinism, and clear errors for truncated, corrupt and non-PNG files. */
#include <stdint.h>
#include <string.h>
#include <unistd.h>
#include <zlib.h>

#include "check.h"
#include "font.h"
#include "lodcast.h"
#include "metrics.h"


static char tmpdir[1024];

static void tmp_path(char *out, size_t size, const char *name)
{
  int n = snprintf(out, size, "%s/%s", tmpdir, name);
  if (n < 0 || (size_t)n >= size) abort();
}

static void write_file(const char *path, const void *data, size_t n)
{
  FILE *f = fopen(path, "wb");
  if (!f || fwrite(data, 1, n, f) != n || fclose(f) != 0) abort();
}

/* The whole file in a malloc'ed buffer (*n bytes); aborts on failure. */
static uint8_t *read_file(const char *path, size_t *n)
{
  FILE *f = fopen(path, "rb");
  if (!f) abort();
  fseek(f, 0, SEEK_END);
  long size = ftell(f);
  fseek(f, 0, SEEK_SET);
  uint8_t *buf = malloc((size_t)size + 1);
  if (!buf || fread(buf, 1, (size_t)size, f) != (size_t)size) abort();
  fclose(f);
  *n = (size_t)size;
  return buf;
}

static lc_Image *noise_image(uint32_t w, uint32_t h, int with_alpha)
{
  lc_Image *img = lc_image_new(w, h, NULL);
  if (!img) abort();
  for (size_t i = 0; i < (size_t)w * h; i++) {
    for (int c = 0; c < 3; c++) img->rgba[4 * i + c] = (uint8_t)rng();
    img->rgba[4 * i + 3] = with_alpha ? (uint8_t)rng() : 255;
  }
  return img;
}

static void fill(lc_Image *img, uint8_t r, uint8_t g, uint8_t b)
{
  const uint8_t px[4] = {r, g, b, 255};
  lc_image_fill_rect(img, 0, 0, (int)img->width, (int)img->height, px);
}

static int same_pixels(const lc_Image *a, const lc_Image *b)
{
  return a && b && a->width == b->width && a->height == b->height &&
         memcmp(a->rgba, b->rgba, (size_t)a->width * a->height * 4) == 0;
}

/* ---- colour ---- */

static void check_lab(uint8_t r, uint8_t g, uint8_t b, double L, double A, double B, double tol)
{
  const uint8_t rgb[3] = {r, g, b};
  double lab[3];
  lc_srgb8_to_lab(rgb, lab);
  char what[64];
  snprintf(what, sizeof what, "L of (%u,%u,%u)", r, g, b);
  CHECK_NEAR(lab[0], L, tol, what);
  snprintf(what, sizeof what, "a of (%u,%u,%u)", r, g, b);
  CHECK_NEAR(lab[1], A, tol, what);
  snprintf(what, sizeof what, "b of (%u,%u,%u)", r, g, b);
  CHECK_NEAR(lab[2], B, tol, what);
}

static void test_srgb_to_lab(void)
{
  check_lab(255, 255, 255, 100, 0, 0, 1e-3);
  check_lab(0, 0, 0, 0, 0, 0, 1e-9);
  check_lab(255, 0, 0, 53.2408, 80.0925, 67.2032, 0.01);
  check_lab(0, 255, 0, 87.7347, -86.1827, 83.1793, 0.01);
  check_lab(0, 0, 255, 32.2970, 79.1875, -107.8602, 0.01);
  check_lab(128, 128, 128, 53.5850, 0, 0, 0.01);
}

static void test_de76(void)
{
  const double p[][7] = {
    {50, 0, 0, 53, 4, 0, 5},
    {0, 0, 0, 100, 0, 0, 100},
    {1, 2, 3, 4, 6, 15, 13},
    {50, -10, 20, 50, -10, 20, 0},
  };
  for (size_t i = 0; i < sizeof p / sizeof p[0]; i++) {
    CHECK_NEAR(lc_de76(p[i], p[i] + 3), p[i][6], 1e-12, "CIE76");
    CHECK_NEAR(lc_de76(p[i] + 3, p[i]), p[i][6], 1e-12, "CIE76 swapped");
  }
}

/* Table 1 of Sharma, Wu and Dalal, Color Res. Appl. 30(1), 2005: L1 a1 b1 L2 a2 b2 dE00. */
static const double sharma[34][7] = {
  {50.0000, 2.6772, -79.7751, 50.0000, 0.0000, -82.7485, 2.0425},
  {50.0000, 3.1571, -77.2803, 50.0000, 0.0000, -82.7485, 2.8615},
  {50.0000, 2.8361, -74.0200, 50.0000, 0.0000, -82.7485, 3.4412},
  {50.0000, -1.3802, -84.2814, 50.0000, 0.0000, -82.7485, 1.0000},
  {50.0000, -1.1848, -84.8006, 50.0000, 0.0000, -82.7485, 1.0000},
  {50.0000, -0.9009, -85.5211, 50.0000, 0.0000, -82.7485, 1.0000},
  {50.0000, 0.0000, 0.0000, 50.0000, -1.0000, 2.0000, 2.3669},
  {50.0000, -1.0000, 2.0000, 50.0000, 0.0000, 0.0000, 2.3669},
  {50.0000, 2.4900, -0.0010, 50.0000, -2.4900, 0.0009, 7.1792},
  {50.0000, 2.4900, -0.0010, 50.0000, -2.4900, 0.0010, 7.1792},
  {50.0000, 2.4900, -0.0010, 50.0000, -2.4900, 0.0011, 7.2195},
  {50.0000, 2.4900, -0.0010, 50.0000, -2.4900, 0.0012, 7.2195},
  {50.0000, -0.0010, 2.4900, 50.0000, 0.0009, -2.4900, 4.8045},
  {50.0000, -0.0010, 2.4900, 50.0000, 0.0010, -2.4900, 4.8045},
  {50.0000, -0.0010, 2.4900, 50.0000, 0.0011, -2.4900, 4.7461},
  {50.0000, 2.5000, 0.0000, 50.0000, 0.0000, -2.5000, 4.3065},
  {50.0000, 2.5000, 0.0000, 73.0000, 25.0000, -18.0000, 27.1492},
  {50.0000, 2.5000, 0.0000, 61.0000, -5.0000, 29.0000, 22.8977},
  {50.0000, 2.5000, 0.0000, 56.0000, -27.0000, -3.0000, 31.9030},
  {50.0000, 2.5000, 0.0000, 58.0000, 24.0000, 15.0000, 19.4535},
  {50.0000, 2.5000, 0.0000, 50.0000, 3.1736, 0.5854, 1.0000},
  {50.0000, 2.5000, 0.0000, 50.0000, 3.2972, 0.0000, 1.0000},
  {50.0000, 2.5000, 0.0000, 50.0000, 1.8634, 0.5757, 1.0000},
  {50.0000, 2.5000, 0.0000, 50.0000, 3.2592, 0.3350, 1.0000},
  {60.2574, -34.0099, 36.2677, 60.4626, -34.1751, 39.4387, 1.2644},
  {63.0109, -31.0961, -5.8663, 62.8187, -29.7946, -4.0864, 1.2630},
  {61.2901, 3.7196, -5.3901, 61.4292, 2.2480, -4.9620, 1.8731},
  {35.0831, -44.1164, 3.7933, 35.0232, -40.0716, 1.5901, 1.8645},
  {22.7233, 20.0904, -46.6940, 23.0331, 14.9730, -42.5619, 2.0373},
  {36.4612, 47.8580, 18.3852, 36.2715, 50.5065, 21.2231, 1.4146},
  {90.8027, -2.0831, 1.4410, 91.1528, -1.6435, 0.0447, 1.4441},
  {90.9257, -0.5406, -0.9208, 88.6381, -0.8985, -0.7239, 1.5381},
  {6.7747, -0.2908, -2.4247, 5.8714, -0.0985, -2.2286, 0.6377},
  {2.0776, 0.0795, -1.1350, 0.9033, -0.0636, -0.5514, 0.9082},
};

static void test_ciede2000(void)
{
  for (int i = 0; i < 34; i++) {
    char what[64];
    snprintf(what, sizeof what, "CIEDE2000 pair %d", i + 1);
    CHECK_NEAR(lc_ciede2000(sharma[i], sharma[i] + 3), sharma[i][6], 1e-4, what);
    snprintf(what, sizeof what, "CIEDE2000 pair %d swapped", i + 1);
    CHECK_NEAR(lc_ciede2000(sharma[i] + 3, sharma[i]), sharma[i][6], 1e-4, what);
  }
  const double grey[3] = {50, 0, 0};
  CHECK_NEAR(lc_ciede2000(grey, grey), 0, 1e-12, "CIEDE2000 of a colour with itself");
}

/* ---- diff statistics ---- */

static void test_diff_identical(void)
{
  lc_Image *a = noise_image(37, 23, 1);
  lc_DiffStats st;
  float *de = malloc(37 * 23 * sizeof *de);
  lc_Err err = {0};
  CHECK(lc_image_diff(a, a, &st, de, &err) == LC_OK, "%s", err.msg);
  CHECK(st.width == 37 && st.height == 23, "size %ux%u", st.width, st.height);
  CHECK(st.de76_mean == 0 && st.de76_p99 == 0 && st.de76_max == 0, "dE76 of identical images");
  CHECK(st.de2000_mean == 0 && st.de2000_p99 == 0 && st.de2000_max == 0, "dE2000 of identical");
  CHECK(st.rmse == 0, "rmse %g", st.rmse);
  CHECK(isinf(st.psnr) && st.psnr > 0, "psnr %g", st.psnr);
  int zeros = 1;
  for (int i = 0; i < 37 * 23; i++) zeros &= de[i] == 0;
  CHECK(zeros, "per-pixel dE76 all zero");
  free(de);
  lc_image_free(a);
}

static void test_diff_one_pixel(void)
{
  lc_Image *a = lc_image_new(10, 10, NULL), *b = lc_image_new(10, 10, NULL);
  fill(a, 128, 128, 128);
  fill(b, 128, 128, 128);
  const uint8_t changed[4] = {200, 50, 50, 7}; /* alpha differs too: ignored */
  lc_image_fill_rect(b, 3, 4, 1, 1, changed);
  const uint8_t g[3] = {128, 128, 128};
  double la[3], lb[3];
  lc_srgb8_to_lab(g, la);
  lc_srgb8_to_lab(changed, lb);
  const double e76 = lc_de76(la, lb), e2000 = lc_ciede2000(la, lb);
  lc_DiffStats st;
  float de[100];
  lc_Err err = {0};
  CHECK(lc_image_diff(a, b, &st, de, &err) == LC_OK, "%s", err.msg);
  CHECK_NEAR(st.de76_max, e76, 1e-9, "dE76 max is the pixel's");
  CHECK_NEAR(st.de76_mean, e76 / 100, 1e-9, "dE76 mean is the pixel's / N");
  CHECK(st.de76_p99 == 0, "p99 of one change in 100 is 0, not %g", st.de76_p99);
  CHECK_NEAR(st.de2000_max, e2000, 1e-9, "dE2000 max");
  CHECK_NEAR(st.de2000_mean, e2000 / 100, 1e-9, "dE2000 mean");
  const double rmse = sqrt((72.0 * 72 + 78.0 * 78 + 78.0 * 78) / 300.0);
  CHECK_NEAR(st.rmse, rmse, 1e-9, "rmse");
  CHECK_NEAR(st.psnr, 20 * log10(255 / rmse), 1e-9, "psnr");
  CHECK_NEAR(de[4 * 10 + 3], e76, 1e-4, "per-pixel dE76 at the changed pixel");
  CHECK(de[0] == 0 && de[99] == 0, "per-pixel dE76 elsewhere");
  CHECK(e76 > 10 && e2000 > 10 && e2000 < e76, "a saturated red on grey: %g, %g", e76, e2000);
  lc_image_free(a);
  lc_image_free(b);
}

/* Pixel i of b is the grey level perm(i) of n distinct levels against black, so
   the per-pixel dE76 values are the L* of greys 0..n-1 in scrambled order. */
static void check_p99(uint32_t n, uint32_t rank_level)
{
  lc_Image *a = lc_image_new(n, 1, NULL), *b = lc_image_new(n, 1, NULL);
  fill(a, 0, 0, 0);
  fill(b, 0, 0, 0);
  for (uint32_t i = 0; i < n; i++) memset(b->rgba + 4 * i, (int)((i * 7) % n), 3);
  const uint8_t black[3] = {0, 0, 0}, level[3] = {(uint8_t)rank_level, (uint8_t)rank_level,
                                                  (uint8_t)rank_level};
  double l0[3], l1[3];
  lc_srgb8_to_lab(black, l0);
  lc_srgb8_to_lab(level, l1);
  lc_DiffStats st;
  lc_Err err = {0};
  CHECK(lc_image_diff(a, b, &st, NULL, &err) == LC_OK, "%s", err.msg);
  char what[64];
  snprintf(what, sizeof what, "p99 of %u values is level %u", n, rank_level);
  CHECK_NEAR(st.de76_p99, lc_de76(l0, l1), 1e-4, what);
  CHECK_NEAR(st.de2000_p99, lc_ciede2000(l0, l1), 1e-4, "dE2000 p99");
  lc_image_free(a);
  lc_image_free(b);
}

static void test_diff_p99(void)
{
  check_p99(200, 197); /* rank ceil(198.0) = 198: the 198th smallest, level 197 */
  check_p99(101, 99);  /* rank ceil(99.99) = 100 */
  check_p99(100, 98);  /* rank 99 */
  check_p99(1, 0);
}

static void test_diff_sizes(void)
{
  lc_Image *a = lc_image_new(4, 3, NULL), *b = lc_image_new(3, 4, NULL);
  lc_DiffStats st;
  lc_Err err = {0};
  CHECK(lc_image_diff(a, b, &st, NULL, &err) == LC_E_USAGE, "sizes differ");
  CHECK(strstr(err.msg, "4x3") && strstr(err.msg, "3x4"), "message names both sizes: %s", err.msg);
  lc_image_free(a);
  lc_image_free(b);
}

/* ---- heat maps and drawing ---- */

static const uint8_t *px(const lc_Image *img, uint32_t x, uint32_t y)
{
  return img->rgba + ((size_t)y * img->width + x) * 4;
}

static void test_heatmap(void)
{
  lc_Err err = {0};
  float de[64 * 48];
  for (int i = 0; i < 64 * 48; i++) de[i] = (float)(i % 64) / 63.0f * 12.0f;
  de[0] = 0;
  de[1] = NAN;
  lc_Image *hm = lc_heatmap(de, 64, 48, 10, &err);
  CHECK(hm != NULL, "%s", err.msg);
  if (hm) {
    CHECK(hm->width > 64 + 20, "legend adds width: %u", hm->width);
    CHECK(hm->height >= 48, "height %u", hm->height);
    const uint8_t *lo = px(hm, 0, 0), *hi = px(hm, 63, 0), *nan = px(hm, 1, 0);
    CHECK(lo[0] == 68 && lo[1] == 1 && lo[2] == 84 && lo[3] == 255, "0 -> the map's bottom");
    CHECK(hi[0] == 253 && hi[1] == 231 && hi[2] == 37, "12 > max -> the map's top");
    CHECK(memcmp(nan, hi, 4) == 0, "NaN shows as the top");
    int opaque = 1;
    for (size_t i = 0; i < (size_t)hm->width * hm->height; i++) opaque &= hm->rgba[4 * i + 3] == 255;
    CHECK(opaque, "heat map is opaque");
  }
  lc_image_free(hm);
  float *big = calloc(400 * 400, sizeof *big);
  hm = lc_heatmap(big, 400, 400, 2.5, &err);
  free(big);
  CHECK(hm && hm->width > 400 && hm->height == 400, "400x400 heat map: %ux%u", hm ? hm->width : 0,
        hm ? hm->height : 0);
  lc_image_free(hm);
  CHECK(lc_heatmap(de, 64, 48, 0, &err) == NULL && err.code == LC_E_USAGE, "scale 0 refused");
  CHECK(lc_heatmap(de, 64, 48, INFINITY, &err) == NULL && err.code == LC_E_USAGE, "scale inf");
  float *wide = calloc(8192, sizeof *wide);
  CHECK(lc_heatmap(wide, 8192, 1, 10, &err) == NULL && err.code == LC_E_RANGE, "too wide: %s",
        err.msg);
  free(wide);
}

static void test_image_basics(void)
{
  lc_Err err = {0};
  CHECK(lc_image_new(0, 5, &err) == NULL && err.code == LC_E_RANGE, "width 0");
  CHECK(lc_image_new(5, 8193, &err) == NULL && err.code == LC_E_RANGE, "height 8193");
  lc_Image *img = lc_image_new(8192, 1, &err);
  CHECK(img && img->rgba[0] == 0 && img->rgba[8192 * 4 - 1] == 0, "8192x1 zeroed");
  lc_image_free(img);
  lc_image_free(NULL);

  lc_Image *dst = lc_image_new(8, 6, NULL), *src = lc_image_new(3, 3, NULL);
  const uint8_t red[4] = {255, 0, 0, 255}, blue[4] = {0, 0, 255, 255};
  fill(src, 0, 255, 0);
  lc_image_fill_rect(dst, -2, -2, 4, 4, red); /* covers (0..1, 0..1) */
  CHECK(px(dst, 1, 1)[0] == 255 && px(dst, 2, 1)[0] == 0 && px(dst, 1, 2)[0] == 0, "fill clipped");
  lc_image_fill_rect(dst, 7, 5, 100, 100, blue);
  CHECK(px(dst, 7, 5)[2] == 255 && px(dst, 6, 5)[2] == 0, "fill clipped at the far corner");
  lc_image_fill_rect(dst, 3, 3, 0, 5, red);
  lc_image_fill_rect(dst, 30, 3, 2, 2, red);
  lc_image_blit(dst, src, 6, -1); /* lands on x 6..7, y 0..1 */
  CHECK(px(dst, 6, 0)[1] == 255 && px(dst, 7, 1)[1] == 255 && px(dst, 7, 2)[1] == 0 &&
            px(dst, 5, 0)[1] == 0,
        "blit clipped");
  lc_image_blit(dst, src, -3, 0);
  lc_image_blit(dst, src, 100, 100);
  CHECK(px(dst, 0, 0)[1] == 0, "blit fully outside does nothing");
  lc_image_free(dst);
  lc_image_free(src);
}

static void test_font(void)
{
  CHECK(lc_text_width("abc", 1) == 17, "width of abc %d", lc_text_width("abc", 1));
  CHECK(lc_text_width("abc", 2) == 34, "scale 2");
  CHECK(lc_text_width("", 3) == 0 && lc_text_width(NULL, 1) == 0 && lc_text_width("a", 0) == 0,
        "empty");
  CHECK(lc_text_height(2) == 18, "height");
  lc_Image *img = lc_image_new(40, 20, NULL);
  const uint8_t ink[4] = {255, 255, 255, 255};
  CHECK(lc_image_draw_text(img, 1, 1, "I", 2, ink) == 10, "draw returns the width");
  /* 'I' is a 3-wide bar top and bottom and a 5-high stem: 11 font pixels */
  int lit = 0;
  for (size_t i = 0; i < 40 * 20; i++) lit += img->rgba[4 * i] == 255;
  CHECK(lit == 11 * 4, "'I' at scale 2 lights %d pixels", lit);
  fill(img, 0, 0, 0);
  lc_image_draw_text(img, 0, 0, " ", 1, ink);
  lc_image_draw_text(img, 0, 0, "\t\x7f", 1, ink); /* drawn as "??" */
  lit = 0;
  for (size_t i = 0; i < 40 * 20; i++) lit += img->rgba[4 * i] == 255;
  CHECK(lit > 0, "non-printable characters are drawn as '?'");
  lc_image_draw_text(img, -100, -100, "clipped away", 3, ink);
  lc_image_draw_text(img, 35, 15, "WWW", 4, ink);
  lc_image_free(img);
}

/* ---- PNG ---- */

static void test_png_roundtrip(int with_alpha)
{
  char path[1100], path2[1100];
  tmp_path(path, sizeof path, with_alpha ? "rgba.png" : "rgb.png");
  tmp_path(path2, sizeof path2, with_alpha ? "rgba2.png" : "rgb2.png");
  lc_Image *img = noise_image(61, 17, with_alpha);
  lc_Err err = {0};
  uint8_t *mem = NULL, *mem2 = NULL;
  size_t len = 0, len2 = 0;
  CHECK(lc_image_encode_png(img, &mem, &len, &err) == LC_OK, "%s", err.msg);
  CHECK(lc_image_encode_png(img, &mem2, &len2, &err) == LC_OK, "%s", err.msg);
  CHECK(len == len2 && memcmp(mem, mem2, len) == 0, "encoding twice gives the same bytes");
  CHECK(len > 26 && mem[25] == (with_alpha ? 6 : 2), "colour type %d", len > 26 ? mem[25] : -1);
  CHECK(lc_image_save_png(img, path, &err) == LC_OK, "%s", err.msg);
  CHECK(lc_image_save_png(img, path2, &err) == LC_OK, "%s", err.msg);
  size_t n1, n2;
  uint8_t *f1 = read_file(path, &n1), *f2 = read_file(path2, &n2);
  CHECK(n1 == n2 && memcmp(f1, f2, n1) == 0, "saving twice gives the same bytes");
  CHECK(n1 == len && memcmp(f1, mem, len) == 0, "save writes what encode makes");
  char tmp[1200];
  snprintf(tmp, sizeof tmp, "%s.tmp", path);
  CHECK(access(tmp, F_OK) != 0, "no .tmp left after saving");
  lc_Image *back = lc_image_load_png(path, &err);
  CHECK(same_pixels(img, back), "load gives the pixels saved (%s)", back ? "" : err.msg);
  lc_image_free(back);
  snprintf(tmp, sizeof tmp, "%s.mem", path);
  write_file(tmp, mem, len);
  back = lc_image_load_png(tmp, &err);
  CHECK(same_pixels(img, back), "the encoded bytes load as the image");
  lc_image_free(back);
  free(f1);
  free(f2);
  free(mem);
  free(mem2);
  lc_image_free(img);
}

static void put_u32(uint8_t *p, uint32_t v)
{
  p[0] = (uint8_t)(v >> 24);
  p[1] = (uint8_t)(v >> 16);
  p[2] = (uint8_t)(v >> 8);
  p[3] = (uint8_t)v;
}

/* Appends one chunk to buf at *n. */
static void add_chunk(uint8_t *buf, size_t *n, const char *type, const uint8_t *data, uint32_t len)
{
  put_u32(buf + *n, len);
  memcpy(buf + *n + 4, type, 4);
  if (len) memcpy(buf + *n + 8, data, len);
  put_u32(buf + *n + 8 + len, (uint32_t)crc32(0, buf + *n + 4, len + 4));
  *n += 12 + len;
}

typedef struct RawPng {
  uint32_t w, h;
  uint8_t depth, colour, interlace;
  const uint8_t *raw; /* filtered scanlines (filter byte 0 each), all passes */
  size_t raw_len;
  const uint8_t *plte;
  uint32_t plte_len;
  const uint8_t *trns;
  uint32_t trns_len;
} RawPng;

/* A PNG built by hand (not by libpng), so decoding is checked independently. */
static size_t build_png(const RawPng *p, uint8_t *buf)
{
  static const uint8_t sig[8] = {137, 80, 78, 71, 13, 10, 26, 10};
  uint8_t ihdr[13], z[4096];
  uLongf zlen = sizeof z;
  size_t n = 8;
  memcpy(buf, sig, 8);
  put_u32(ihdr, p->w);
  put_u32(ihdr + 4, p->h);
  ihdr[8] = p->depth;
  ihdr[9] = p->colour;
  ihdr[10] = ihdr[11] = 0;
  ihdr[12] = p->interlace;
  add_chunk(buf, &n, "IHDR", ihdr, 13);
  if (p->plte) add_chunk(buf, &n, "PLTE", p->plte, p->plte_len);
  if (p->trns) add_chunk(buf, &n, "tRNS", p->trns, p->trns_len);
  if (compress2(z, &zlen, p->raw, p->raw_len, 9) != Z_OK) abort();
  add_chunk(buf, &n, "IDAT", z, (uint32_t)zlen);
  add_chunk(buf, &n, "IEND", NULL, 0);
  return n;
}

static lc_Image *load_built(const RawPng *p, const char *name)
{
  uint8_t buf[8192];
  char path[1100];
  tmp_path(path, sizeof path, name);
  write_file(path, buf, build_png(p, buf));
  lc_Err err = {0};
  lc_Image *img = lc_image_load_png(path, &err);
  CHECK(img != NULL, "%s: %s", name, err.msg);
  return img;
}

static int pixel_is(const lc_Image *img, uint32_t x, uint32_t y, uint8_t r, uint8_t g, uint8_t b,
                    uint8_t a)
{
  const uint8_t *q = px(img, x, y);
  return q[0] == r && q[1] == g && q[2] == b && q[3] == a;
}

static void test_png_colour_types(void)
{
  /* 2x2 grey, 8-bit: 0 255 / 17 128 */
  static const uint8_t g8[] = {0, 0, 255, 0, 17, 128};
  lc_Image *img = load_built(&(RawPng){2, 2, 8, 0, 0, g8, sizeof g8, 0, 0, 0, 0}, "g8.png");
  if (img)
    CHECK(pixel_is(img, 0, 0, 0, 0, 0, 255) && pixel_is(img, 1, 0, 255, 255, 255, 255) &&
              pixel_is(img, 0, 1, 17, 17, 17, 255),
          "grey 8");
  lc_image_free(img);
  /* 3x1 grey, 1-bit: 1 0 1 -> bits 101 */
  static const uint8_t g1[] = {0, 0xa0};
  img = load_built(&(RawPng){3, 1, 1, 0, 0, g1, sizeof g1, 0, 0, 0, 0}, "g1.png");
  if (img)
    CHECK(pixel_is(img, 0, 0, 255, 255, 255, 255) && pixel_is(img, 1, 0, 0, 0, 0, 255) &&
              pixel_is(img, 2, 0, 255, 255, 255, 255),
          "grey 1-bit expands to 0/255");
  lc_image_free(img);
  /* 1x1 grey 16-bit 0x8080 -> 128; grey + alpha 16-bit (0xffff, 0x0000) */
  static const uint8_t g16[] = {0, 0x80, 0x80}, ga16[] = {0, 0xff, 0xff, 0, 0};
  img = load_built(&(RawPng){1, 1, 16, 0, 0, g16, sizeof g16, 0, 0, 0, 0}, "g16.png");
  if (img) CHECK(pixel_is(img, 0, 0, 128, 128, 128, 255), "grey 16 scaled to 8 bits");
  lc_image_free(img);
  img = load_built(&(RawPng){1, 1, 16, 4, 0, ga16, sizeof ga16, 0, 0, 0, 0}, "ga16.png");
  if (img) CHECK(pixel_is(img, 0, 0, 255, 255, 255, 0), "grey+alpha 16");
  lc_image_free(img);
  /* palette, 2-bit, with tRNS making entry 1 half transparent */
  static const uint8_t pal[] = {10, 20, 30, 200, 100, 50, 1, 2, 3}, trns[] = {255, 128};
  static const uint8_t p2[] = {0, 0x24}; /* indices 0 2 1 0 */
  img = load_built(&(RawPng){4, 1, 2, 3, 0, p2, sizeof p2, pal, sizeof pal, trns, sizeof trns},
                   "pal.png");
  if (img)
    CHECK(pixel_is(img, 0, 0, 10, 20, 30, 255) && pixel_is(img, 1, 0, 1, 2, 3, 255) &&
              pixel_is(img, 2, 0, 200, 100, 50, 128) && pixel_is(img, 3, 0, 10, 20, 30, 255),
          "palette + tRNS");
  lc_image_free(img);
  /* RGB 16-bit and an RGB tRNS colour key */
  static const uint8_t rgb16[] = {0, 0xff, 0xff, 0x00, 0x00, 0x12, 0x34};
  img = load_built(&(RawPng){1, 1, 16, 2, 0, rgb16, sizeof rgb16, 0, 0, 0, 0}, "rgb16.png");
  if (img) CHECK(pixel_is(img, 0, 0, 255, 0, 18, 255), "rgb 16");
  lc_image_free(img);
  static const uint8_t rgbk[] = {0, 1, 2, 3, 4, 5, 6}, key[] = {0, 1, 0, 2, 0, 3};
  img = load_built(&(RawPng){2, 1, 8, 2, 0, rgbk, sizeof rgbk, 0, 0, key, sizeof key}, "key.png");
  if (img) CHECK(pixel_is(img, 0, 0, 1, 2, 3, 0) && pixel_is(img, 1, 0, 4, 5, 6, 255), "colour key");
  lc_image_free(img);
  /* Adam7-interlaced 3x3 RGB: pixel (x, y) = (x, y, 9). Passes that hold pixels:
     1 (0,0); 4 (2,0); 5 row 2: x 0, 2; 6 rows 0, 2: x 1; 7 row 1: x 0..2. */
  uint8_t raw[64];
  size_t n = 0;
  static const struct { int x0, dx, y0, dy; } pass[7] = {
    {0, 8, 0, 8}, {4, 8, 0, 8}, {0, 4, 4, 8}, {2, 4, 0, 4}, {0, 2, 2, 4}, {1, 2, 0, 2}, {0, 1, 1, 2}};
  for (int p = 0; p < 7; p++)
    for (int y = pass[p].y0; y < 3; y += pass[p].dy) {
      if (pass[p].x0 >= 3) continue;
      raw[n++] = 0;
      for (int x = pass[p].x0; x < 3; x += pass[p].dx) {
        raw[n++] = (uint8_t)x;
        raw[n++] = (uint8_t)y;
        raw[n++] = 9;
      }
    }
  img = load_built(&(RawPng){3, 3, 8, 2, 1, raw, n, 0, 0, 0, 0}, "adam7.png");
  int ok = img != NULL;
  for (uint32_t y = 0; ok && y < 3; y++)
    for (uint32_t x = 0; x < 3; x++) ok &= pixel_is(img, x, y, (uint8_t)x, (uint8_t)y, 9, 255);
  CHECK(ok, "interlaced PNG de-interlaced");
  lc_image_free(img);
}

/* Loading path must fail with code and a message naming the file and holding word. */
static void expect_load_error(const char *path, int code, const char *word)
{
  lc_Err err = {0};
  lc_Image *img = lc_image_load_png(path, &err);
  CHECK(img == NULL, "%s loaded", path);
  CHECK(err.code == code, "%s: code %d (%s), expected %d", path, err.code, err.msg, code);
  CHECK(strstr(err.msg, path) != NULL, "message names the file: %s", err.msg);
  CHECK(strstr(err.msg, word) != NULL, "message says '%s': %s", word, err.msg);
  CHECK(strchr(err.msg, '\n') == NULL, "one line: %s", err.msg);
  lc_image_free(img);
}

static void test_png_errors(void)
{
  lc_Image *img = noise_image(32, 32, 0);
  uint8_t *png = NULL;
  size_t len = 0;
  lc_Err err = {0};
  if (lc_image_encode_png(img, &png, &len, &err) != LC_OK) abort();
  char path[1100];
  const size_t cuts[] = {len / 2, len - 1, len - 12, 40, 20, 8};
  for (size_t i = 0; i < sizeof cuts / sizeof cuts[0]; i++) {
    tmp_path(path, sizeof path, "cut.png");
    write_file(path, png, cuts[i]);
    expect_load_error(path, LC_E_TRUNCATED, "truncated");
  }
  tmp_path(path, sizeof path, "sig.png");
  write_file(path, png, 5);
  expect_load_error(path, LC_E_TRUNCATED, "truncated");
  tmp_path(path, sizeof path, "text.png");
  write_file(path, "hello, this is not an image\n", 28);
  expect_load_error(path, LC_E_FORMAT, "not a PNG");
  tmp_path(path, sizeof path, "empty.png");
  write_file(path, "", 0);
  expect_load_error(path, LC_E_FORMAT, "not a PNG");
  tmp_path(path, sizeof path, "missing.png");
  expect_load_error(path, LC_E_IO, "cannot open");
  /* a flipped byte inside IDAT: a CRC error */
  tmp_path(path, sizeof path, "crc.png");
  png[len / 2] ^= 0x55;
  write_file(path, png, len);
  expect_load_error(path, LC_E_CORRUPT, "corrupt");
  /* a header announcing 10000 x 1 pixels is refused before any pixel memory */
  static const uint8_t row[] = {0, 0};
  uint8_t buf[4096];
  tmp_path(path, sizeof path, "huge.png");
  write_file(path, buf, build_png(&(RawPng){10000, 1, 8, 0, 0, row, sizeof row, 0, 0, 0, 0}, buf));
  expect_load_error(path, LC_E_RANGE, "10000x1");
  /* saving into a folder that does not exist: an error naming it, nothing left */
  tmp_path(path, sizeof path, "no/such/dir/out.png");
  CHECK(lc_image_save_png(img, path, &err) == LC_E_IO, "save into a missing folder");
  CHECK(strstr(err.msg, "no/such/dir/out.png") != NULL, "names the file: %s", err.msg);
  free(png);
  lc_image_free(img);
}

int main(void)
{
  CHECK_RNG_SEED(1234567ull);
  const char *base = getenv("LODCAST_TMP");
  snprintf(tmpdir, sizeof tmpdir, "%s/metrics-XXXXXX", base && *base ? base : "/tmp");
  if (!mkdtemp(tmpdir)) return 1;
  test_srgb_to_lab();
  test_de76();
  test_ciede2000();
  test_diff_identical();
  test_diff_one_pixel();
  test_diff_p99();
  test_diff_sizes();
  test_heatmap();
  test_image_basics();
  test_font();
  test_png_roundtrip(0);
  test_png_roundtrip(1);
  test_png_colour_types();
  test_png_errors();
  char cmd[1200];
  snprintf(cmd, sizeof cmd, "rm -rf '%s'", tmpdir);
  if (system(cmd) != 0) return 1;
  return check_summary();
}
