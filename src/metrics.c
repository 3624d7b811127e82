#include "metrics.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "font.h"

#define LC_PI 3.14159265358979323846

/* ---- colour conversion ---- */

static double srgb_decode(uint8_t v)
{
  const double c = v / 255.0;
  return c <= 0.04045 ? c / 12.92 : pow((c + 0.055) / 1.055, 2.4);
}

static double lab_f(double t)
{
  const double d = 6.0 / 29.0;
  return t > d * d * d ? cbrt(t) : t / (3.0 * d * d) + 4.0 / 29.0;
}

/* Linear sRGB to CIELAB, D65 (the sRGB primaries' matrix to XYZ). */
static void linear_to_lab(double r, double g, double b, double lab[3])
{
  const double x = 0.4124564 * r + 0.3575761 * g + 0.1804375 * b;
  const double y = 0.2126729 * r + 0.7151522 * g + 0.0721750 * b;
  const double z = 0.0193339 * r + 0.1191920 * g + 0.9503041 * b;
  const double fx = lab_f(x / 0.95047), fy = lab_f(y), fz = lab_f(z / 1.08883);
  lab[0] = 116.0 * fy - 16.0;
  lab[1] = 500.0 * (fx - fy);
  lab[2] = 200.0 * (fy - fz);
}

void lc_srgb8_to_lab(const uint8_t rgb[3], double lab[3])
{
  linear_to_lab(srgb_decode(rgb[0]), srgb_decode(rgb[1]), srgb_decode(rgb[2]), lab);
}

/* ---- colour differences ---- */

double lc_de76(const double a[3], const double b[3])
{
  const double dl = a[0] - b[0], da = a[1] - b[1], db = a[2] - b[2];
  return sqrt(dl * dl + da * da + db * db);
}

static double deg(double rad)
{
  return rad * (180.0 / LC_PI);
}

static double rad(double degrees)
{
  return degrees * (LC_PI / 180.0);
}

/* Hue angle in degrees, 0..360; 0 for a neutral colour. */
static double hue_deg(double b, double a)
{
  if (a == 0 && b == 0) return 0;
  const double h = deg(atan2(b, a));
  return h < 0 ? h + 360.0 : h;
}

/* Sharma, Wu and Dalal, "The CIEDE2000 Color-Difference Formula: Implementation
   Notes, ...", Color Res. Appl. 30(1), 2005, eq. 1-23; comments give the numbers. */
double lc_ciede2000(const double lab1[3], const double lab2[3])
{
  const double pow25_7 = 6103515625.0; /* 25^7 */
  const double c1 = hypot(lab1[1], lab1[2]), c2 = hypot(lab2[1], lab2[2]); /* eq. 2 */
  const double cbar7 = pow((c1 + c2) / 2.0, 7.0);                           /* eq. 3 */
  const double g = 0.5 * (1.0 - sqrt(cbar7 / (cbar7 + pow25_7)));           /* eq. 4 */
  const double a1 = (1.0 + g) * lab1[1], a2 = (1.0 + g) * lab2[1];           /* eq. 5 */
  const double cp1 = hypot(a1, lab1[2]), cp2 = hypot(a2, lab2[2]);           /* eq. 6 */
  const double h1 = hue_deg(lab1[2], a1), h2 = hue_deg(lab2[2], a2);         /* eq. 7 */
  const int neutral = cp1 * cp2 == 0;

  const double dl = lab2[0] - lab1[0], dc = cp2 - cp1; /* eq. 8, 9 */
  double dh = 0;                                      /* eq. 10 */
  if (!neutral) {
    dh = h2 - h1;
    if (dh > 180.0) dh -= 360.0;
    else if (dh < -180.0) dh += 360.0;
  }
  const double dhh = 2.0 * sqrt(cp1 * cp2) * sin(rad(dh / 2.0)); /* eq. 11 */

  const double lbar = (lab1[0] + lab2[0]) / 2.0, cbarp = (cp1 + cp2) / 2.0; /* eq. 12, 13 */
  double hbar = h1 + h2;                                                     /* eq. 14 */
  if (!neutral) {
    if (fabs(h1 - h2) <= 180.0) hbar /= 2.0;
    else hbar = hbar < 360.0 ? (hbar + 360.0) / 2.0 : (hbar - 360.0) / 2.0;
  }
  const double t = 1.0 - 0.17 * cos(rad(hbar - 30.0)) + 0.24 * cos(rad(2.0 * hbar)) +
                   0.32 * cos(rad(3.0 * hbar + 6.0)) - 0.20 * cos(rad(4.0 * hbar - 63.0)); /* eq. 15 */
  const double dtheta = 30.0 * exp(-pow((hbar - 275.0) / 25.0, 2.0)); /* eq. 16 */
  const double cbarp7 = pow(cbarp, 7.0);
  const double rc = 2.0 * sqrt(cbarp7 / (cbarp7 + pow25_7)); /* eq. 17 */
  const double l50 = (lbar - 50.0) * (lbar - 50.0);
  const double sl = 1.0 + 0.015 * l50 / sqrt(20.0 + l50); /* eq. 18 */
  const double sc = 1.0 + 0.045 * cbarp;                   /* eq. 19 */
  const double sh = 1.0 + 0.015 * cbarp * t;               /* eq. 20 */
  const double rt = -sin(rad(2.0 * dtheta)) * rc;          /* eq. 21 */
  const double tl = dl / sl, tc = dc / sc, th = dhh / sh;
  return sqrt(tl * tl + tc * tc + th * th + rt * tc * th); /* eq. 22 */
}

/* ---- image statistics ---- */

static void swap_f(float *v, size_t i, size_t j)
{
  float t = v[i];
  v[i] = v[j];
  v[j] = t;
}

static float median3(float a, float b, float c)
{
  if (a > b) {
    float t = a;
    a = b;
    b = t;
  }
  return c < a ? a : c > b ? b : c;
}

/* The k-th smallest (0-based) of v[0..n), reordering v. Three-way partitions keep
   long runs of equal values (a mostly exact image is mostly zeros) linear. */
static float select_kth(float *v, size_t n, size_t k)
{
  size_t lo = 0, hi = n;
  while (hi - lo > 1) {
    const float p = median3(v[lo], v[lo + (hi - lo) / 2], v[hi - 1]);
    size_t lt = lo, i = lo, gt = hi;
    while (i < gt) {
      if (v[i] < p) swap_f(v, lt++, i++);
      else if (v[i] > p) swap_f(v, i, --gt);
      else i++;
    }
    if (k < lt) hi = lt;
    else if (k >= gt) lo = gt;
    else return p;
  }
  return v[lo];
}

/* The 99th percentile by nearest rank: the ceil(0.99 n)-th smallest. */
static double percentile99(float *v, size_t n)
{
  const size_t rank = (size_t)((99u * (uint64_t)n + 99u) / 100u);
  return select_kth(v, n, rank - 1);
}

int lc_image_diff(const lc_Image *a, const lc_Image *b, lc_DiffStats *out, float *de76,
                  lc_Err *err)
{
  if (a->width != b->width || a->height != b->height)
    return lc_fail(err, LC_E_USAGE, "image sizes differ: %ux%u vs %ux%u", a->width, a->height,
                   b->width, b->height);
  const size_t n = (size_t)a->width * a->height;
  float *s76 = malloc(n * sizeof *s76), *s2000 = malloc(n * sizeof *s2000);
  int rc = LC_OK;
  if (!s76 || !s2000) {
    rc = lc_fail(err, LC_E_NOMEM, "out of memory comparing %ux%u images", a->width, a->height);
    goto fail;
  }
  double linear[256];
  for (int v = 0; v < 256; v++) linear[v] = srgb_decode((uint8_t)v);
  double sum76 = 0, sum2000 = 0, max76 = 0, max2000 = 0, sq = 0;
  for (size_t i = 0; i < n; i++) {
    const uint8_t *pa = a->rgba + 4 * i, *pb = b->rgba + 4 * i;
    double la[3], lb[3];
    linear_to_lab(linear[pa[0]], linear[pa[1]], linear[pa[2]], la);
    linear_to_lab(linear[pb[0]], linear[pb[1]], linear[pb[2]], lb);
    const double e76 = lc_de76(la, lb), e2000 = lc_ciede2000(la, lb);
    for (int c = 0; c < 3; c++) sq += (double)(pa[c] - pb[c]) * (pa[c] - pb[c]);
    sum76 += e76;
    sum2000 += e2000;
    if (e76 > max76) max76 = e76;
    if (e2000 > max2000) max2000 = e2000;
    s76[i] = (float)e76;
    s2000[i] = (float)e2000;
  }
  if (de76) memcpy(de76, s76, n * sizeof *s76);
  out->width = a->width;
  out->height = a->height;
  out->de76_mean = sum76 / (double)n;
  out->de76_max = max76;
  out->de76_p99 = percentile99(s76, n);
  out->de2000_mean = sum2000 / (double)n;
  out->de2000_max = max2000;
  out->de2000_p99 = percentile99(s2000, n);
  out->rmse = sqrt(sq / (3.0 * (double)n));
  out->psnr = out->rmse > 0 ? 20.0 * log10(255.0 / out->rmse) : INFINITY;
fail:
  free(s76);
  free(s2000);
  return rc;
}

/* ---- heat maps ---- */

/* A viridis-like map (dark violet through teal to yellow), lightness rising
   monotonically; 9 stops, linear between them. */
static void colormap(double t, uint8_t rgba[4])
{
  static const uint8_t stops[9][3] = {
    {68, 1, 84},    {71, 44, 122},  {59, 81, 139},  {44, 113, 142}, {33, 144, 141},
    {39, 173, 129}, {92, 200, 99},  {170, 220, 50}, {253, 231, 37},
  };
  if (!(t >= 0)) t = t < 0 ? 0 : 1; /* NaN shows as the worst */
  if (t > 1) t = 1;
  const double f = t * 8.0;
  int i = (int)f;
  if (i > 7) i = 7;
  const double u = f - i;
  for (int c = 0; c < 3; c++)
    rgba[c] = (uint8_t)lround(stops[i][c] + u * (stops[i + 1][c] - stops[i][c]));
  rgba[3] = 255;
}

enum { MAX_TICKS = 8 };

static const uint8_t legend_bg[4] = {24, 24, 28, 255}, legend_ink[4] = {235, 235, 235, 255};

/* The legend's geometry, in pixels, for text scale s, and its tick values. */
typedef struct Legend {
  int s, margin, text_h, bar_w, tick_w, label_x_gap;
  int width, min_height;
  int nticks;
  double scale_max, ticks[MAX_TICKS];
  char labels[MAX_TICKS][32];
} Legend;

/* Ticks at multiples of a round step (1, 2, 2.5 or 5 times a power of ten) from 0:
   the finest step giving at most 5 intervals, or one up to twice as coarse that
   lands exactly on scale_max. scale_max is always the top tick, replacing a
   multiple that would crowd it. Returns the number of ticks (2..7). */
static int choose_ticks(double scale_max, double ticks[MAX_TICKS])
{
  static const double mantissas[8] = {1, 2, 2.5, 5, 10, 20, 25, 50};
  const double decade = pow(10.0, floor(log10(scale_max / 5.0)));
  int k = 0;
  while (k < 7 && scale_max / (mantissas[k] * decade) > 5.0 + 1e-9) k++;
  double step = mantissas[k] * decade;
  for (int j = k; j < 8 && mantissas[j] <= 2 * mantissas[k]; j++) {
    const double n = scale_max / (mantissas[j] * decade);
    if (n >= 2 - 1e-9 && fabs(n - round(n)) < 1e-9) {
      step = mantissas[j] * decade;
      break;
    }
  }
  int n = 0;
  while (n < MAX_TICKS - 1 && n * step < scale_max * (1 - 1e-9)) {
    ticks[n] = n * step;
    n++;
  }
  if (n > 1 && scale_max - ticks[n - 1] < 0.6 * step) n--;
  ticks[n++] = scale_max;
  return n;
}

static void legend_layout(Legend *lg, double scale_max, uint32_t h)
{
  const int s = h >= 360 ? 2 : 1;
  lg->s = s;
  lg->margin = 6 * s;
  lg->text_h = lc_text_height(s);
  lg->bar_w = 14 * s;
  lg->tick_w = 4 * s;
  lg->label_x_gap = 3 * s;
  lg->scale_max = scale_max;
  lg->nticks = choose_ticks(scale_max, lg->ticks);
  int label_w = lc_text_width("dE76", s) - lg->bar_w - lg->tick_w - lg->label_x_gap;
  for (int i = 0; i < lg->nticks; i++) {
    snprintf(lg->labels[i], sizeof lg->labels[i], "%.6g", lg->ticks[i]);
    int lw = lc_text_width(lg->labels[i], s);
    if (lw > label_w) label_w = lw;
  }
  lg->width = lg->margin + lg->bar_w + lg->tick_w + lg->label_x_gap + label_w + lg->margin;
  /* caption, half a label above the bar, a bar of 60s, half a label below it */
  lg->min_height = 3 * lg->margin + 2 * lg->text_h + 60 * s;
}

static void draw_legend(lc_Image *img, int x0, const Legend *lg)
{
  const int s = lg->s, half = lg->text_h / 2, h = (int)img->height;
  lc_image_draw_text(img, x0 + lg->margin, lg->margin, "dE76", s, legend_ink);
  const int bar_x = x0 + lg->margin, top = 2 * lg->margin + lg->text_h + half;
  const int bottom = h - lg->margin - half; /* last row of the bar */
  lc_image_fill_rect(img, bar_x - 1, top - 1, lg->bar_w + 2, bottom - top + 3, legend_ink);
  for (int y = top; y <= bottom; y++) {
    uint8_t rgba[4];
    colormap((double)(bottom - y) / (bottom - top), rgba);
    lc_image_fill_rect(img, bar_x, y, lg->bar_w, 1, rgba);
  }
  for (int i = 0; i < lg->nticks; i++) {
    const int y = bottom - (int)lround(lg->ticks[i] / lg->scale_max * (bottom - top));
    const int tx = bar_x + lg->bar_w + 1;
    lc_image_fill_rect(img, tx, y - (s - 1) / 2, lg->tick_w, s, legend_ink);
    lc_image_draw_text(img, tx + lg->tick_w + lg->label_x_gap, y - half, lg->labels[i], s, legend_ink);
  }
}

lc_Image *lc_heatmap(const float *de, uint32_t w, uint32_t h, double scale_max, lc_Err *err)
{
  if (!(scale_max > 0) || !isfinite(scale_max)) {
    lc_fail(err, LC_E_USAGE, "heat-map scale %g is not a positive number", scale_max);
    return NULL;
  }
  if (w < 1 || h < 1 || w > LC_MAX_IMAGE_SIDE || h > LC_MAX_IMAGE_SIDE) {
    lc_fail(err, LC_E_RANGE, "heat-map size %ux%u is outside 1..%u per side", w, h,
            LC_MAX_IMAGE_SIDE);
    return NULL;
  }
  Legend lg;
  legend_layout(&lg, scale_max, h);
  const uint32_t out_h = h > (uint32_t)lg.min_height ? h : (uint32_t)lg.min_height;
  if (w + (uint32_t)lg.width > LC_MAX_IMAGE_SIDE) {
    lc_fail(err, LC_E_RANGE, "heat map of a %ux%u image would be %u pixels wide, more than %u",
            w, h, w + (uint32_t)lg.width, LC_MAX_IMAGE_SIDE);
    return NULL;
  }
  lc_Image *img = lc_image_new(w + (uint32_t)lg.width, out_h, err);
  if (!img) return NULL;
  /* Rows below a map shorter than the legend keep the legend's background. */
  lc_image_fill_rect(img, 0, 0, (int)img->width, (int)img->height, legend_bg);
  draw_legend(img, (int)w, &lg);
  for (uint32_t y = 0; y < h; y++)
    for (uint32_t x = 0; x < w; x++)
      colormap(de[(size_t)y * w + x] / scale_max, img->rgba + ((size_t)y * img->width + x) * 4);
  return img;
}
