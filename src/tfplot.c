/* A TF drawn over the whole volume's histogram, where users design TFs
   (lc_tf_plot, lodcast.h): log counts as grey bars, the opacity curve and its
   points, a colour bar, axes in the data's units. */
#include "lodcast.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define MIN_W 240u
#define MIN_H 140u

static const uint8_t WHITE[4] = {255, 255, 255, 255}, BLACK[4] = {0, 0, 0, 255}, BAR[4] = {196, 196, 196, 255},
                     GRID[4] = {232, 232, 232, 255}, CURVE[4] = {190, 30, 30, 255}, DIM[4] = {110, 110, 110, 255};

/* The plot's frame: where data values and opacities land in pixels. */
typedef struct Frame {
  int x0, x1, y0, y1;        /* plot area, inclusive; y0 at the top (opacity 1) */
  double lo, hi;             /* data values at x0 and x1 + 1 */
} Frame;

static int x_of(const Frame *f, double v) { return f->x0 + (int)floor((v - f->lo) / (f->hi - f->lo) * (f->x1 - f->x0 + 1)); }
static double value_at(const Frame *f, int x) { return f->lo + (x + 0.5 - f->x0) / (f->x1 - f->x0 + 1) * (f->hi - f->lo); }
static int y_of(const Frame *f, double share) { return f->y1 - (int)lround(share * (f->y1 - f->y0)); }

/* RGBA of the TF at data value v of volume h (the renderers' normalisation). */
static void tf_at(const lc_TF *tf, const lc_BrickHeader *h, double v, double rgba[4])
{
  const double span = h->value_max - h->value_min;
  lc_tf_eval(tf, span > 0 ? (v - h->value_min) / span : 0.0, h->value_min, h->value_max, rgba);
}

static uint8_t byte_of(double c) { return (uint8_t)lround(255.0 * fmin(1.0, fmax(0.0, c))); }

/* A tick step of 1, 2 or 5 times a power of ten giving about `want` ticks over span. */
static double tick_step(double span, int want)
{
  const double raw = span / want, p = pow(10.0, floor(log10(raw))), m = raw / p;
  return p * (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10);
}

static void draw_histogram(lc_Image *img, const Frame *f, const lc_Histogram *hist)
{
  uint64_t most = 0;
  for (uint32_t i = 0; i < hist->bins; i++) most = hist->counts[i] > most ? hist->counts[i] : most;
  const double top = log10(1.0 + (double)most);
  for (uint32_t i = 0; i < hist->bins && most > 0; i++) {
    if (!hist->counts[i]) continue;
    int a = x_of(f, hist->edges[i]), b = x_of(f, hist->edges[i + 1]) - 1;
    if (b < a) b = a; /* a bin narrower than a pixel still shows */
    if (a > f->x1 || b < f->x0) continue;
    a = a < f->x0 ? f->x0 : a, b = b > f->x1 ? f->x1 : b;
    const int y = y_of(f, log10(1.0 + (double)hist->counts[i]) / top);
    lc_image_fill_rect(img, a, y, b - a + 1, f->y1 - y + 1, BAR);
  }
  /* the right axis: decades of the count, as many as have room */
  for (int k = 0, last = f->y1 + 20; pow(10.0, k) <= (double)most; k++) {
    const int y = y_of(f, log10(1.0 + pow(10.0, k)) / top);
    if (last - y < 11) continue;
    last = y;
    char label[16];
    snprintf(label, sizeof label, k == 0 ? "1" : "1e%d", k);
    lc_image_draw_line(img, f->x1 + 1, y, f->x1 + 4, y, DIM);
    lc_image_draw_text(img, f->x1 + 7, y - 3, label, 1, DIM);
  }
}

static void draw_opacity(lc_Image *img, const Frame *f, const lc_TF *tf, const lc_BrickHeader *h)
{
  int prev = -1;
  for (int x = f->x0; x <= f->x1; x++) {
    double rgba[4];
    tf_at(tf, h, value_at(f, x), rgba);
    const int y = y_of(f, rgba[3]);
    if (prev >= 0) {
      lc_image_draw_line(img, x - 1, prev, x, y, CURVE);
      lc_image_draw_line(img, x - 1, prev - 1, x, y - 1, CURVE);
    }
    prev = y;
  }
  /* the TF's own points inside the range, in their colours, when few enough
     to tell apart (a window's samples would hide the curve) */
  const double span = h->value_max - h->value_min;
  for (int i = 0; i < tf->npoints && tf->npoints <= 16; i++) {
    const double v = tf->raw_units ? tf->value[i] : h->value_min + tf->value[i] * span;
    const int x = x_of(f, v), y = y_of(f, tf->rgba[i][3]);
    if (x < f->x0 || x > f->x1) continue;
    const uint8_t c[4] = {byte_of(tf->rgba[i][0]), byte_of(tf->rgba[i][1]), byte_of(tf->rgba[i][2]), 255};
    lc_image_fill_rect(img, x - 3, y - 3, 7, 7, BLACK);
    lc_image_fill_rect(img, x - 2, y - 2, 5, 5, c);
  }
}

/* The colour bar under the plot: the TF's colour, and below it that colour
   over black at the opacity of a one-voxel step (what a thin layer shows). */
static void draw_colour_bar(lc_Image *img, const Frame *f, const lc_TF *tf, const lc_BrickHeader *h, int y, int bar)
{
  for (int x = f->x0; x <= f->x1; x++) {
    double rgba[4];
    tf_at(tf, h, value_at(f, x), rgba);
    const uint8_t c[4] = {byte_of(rgba[0]), byte_of(rgba[1]), byte_of(rgba[2]), 255};
    const uint8_t d[4] = {byte_of(rgba[0] * rgba[3]), byte_of(rgba[1] * rgba[3]), byte_of(rgba[2] * rgba[3]), 255};
    lc_image_fill_rect(img, x, y, 1, bar, c);
    lc_image_fill_rect(img, x, y + bar, 1, bar, d);
  }
  lc_image_draw_line(img, f->x0 - 1, y - 1, f->x1 + 1, y - 1, BLACK);
  lc_image_draw_line(img, f->x0 - 1, y + 2 * bar, f->x1 + 1, y + 2 * bar, BLACK);
}

/* Opacity grid lines, under the bars. */
static void draw_grid(lc_Image *img, const Frame *f)
{
  for (int k = 1; k <= 4; k++) lc_image_draw_line(img, f->x0, y_of(f, k / 4.0), f->x1, y_of(f, k / 4.0), GRID);
}

static void draw_axes(lc_Image *img, const Frame *f, int label_y, const char *units)
{
  for (int k = 0; k <= 4; k++) {
    const int y = y_of(f, k / 4.0);
    char label[16];
    snprintf(label, sizeof label, "%g", k / 4.0);
    lc_image_draw_line(img, f->x0 - 4, y, f->x0 - 1, y, BLACK);
    lc_image_draw_text(img, f->x0 - 7 - lc_text_width(label, 1), y - 3, label, 1, BLACK);
  }
  const double step = tick_step(f->hi - f->lo, (f->x1 - f->x0) / 70 + 1);
  for (double v = ceil(f->lo / step) * step; v <= f->hi; v += step) {
    const int x = x_of(f, v);
    if (x < f->x0 || x > f->x1) continue;
    char label[32];
    snprintf(label, sizeof label, "%g", fabs(v) < step * 1e-9 ? 0.0 : v);
    lc_image_draw_line(img, x, label_y - 4, x, label_y - 1, BLACK);
    lc_image_draw_text(img, x - lc_text_width(label, 1) / 2, label_y + 2, label, 1, BLACK);
  }
  lc_image_draw_line(img, f->x0 - 1, f->y0, f->x0 - 1, f->y1, BLACK);
  lc_image_draw_line(img, f->x0 - 1, f->y1 + 1, f->x1 + 1, f->y1 + 1, BLACK);
  lc_image_draw_line(img, f->x1 + 1, f->y0, f->x1 + 1, f->y1, BLACK);
  char axis[64];
  snprintf(axis, sizeof axis, strcmp(units, "none") ? "value (%s)" : "value (input units)", units);
  lc_image_draw_text(img, (f->x0 + f->x1 - lc_text_width(axis, 1)) / 2, label_y + 14, axis, 1, BLACK);
  lc_image_draw_text(img, f->x0 - 7 - lc_text_width("opacity", 1) / 2, f->y0 - 12, "opacity", 1, CURVE);
  lc_image_draw_text(img, f->x1 + 7 - lc_text_width("log count", 1) / 2, f->y0 - 12, "log count", 1, DIM);
}

lc_TfPlotOptions lc_tf_plot_defaults(void) { return (lc_TfPlotOptions){.width = 640, .height = 360}; }

lc_Image *lc_tf_plot(const lc_Brick *b, const lc_TF *tf, const lc_TfPlotOptions *opt, lc_Err *err)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  if (opt->width < MIN_W || opt->height < MIN_H || opt->width > LC_MAX_IMAGE_SIDE || opt->height > LC_MAX_IMAGE_SIDE) {
    lc_fail(err, LC_E_RANGE, "a TF plot of %ux%u: width %u..%u and height %u..%u", opt->width, opt->height, MIN_W,
            LC_MAX_IMAGE_SIDE, MIN_H, LC_MAX_IMAGE_SIDE);
    return NULL;
  }
  /* the last bin ends one step past the maximum; a constant volume gets a unit of room */
  double lo = h->value_min, hi = h->value_max + (h->quant_scale > 0 ? h->quant_scale : 1.0);
  if (opt->has_range) lo = opt->lo, hi = opt->hi;
  if (!(isfinite(lo) && isfinite(hi) && lo < hi)) {
    lc_fail(err, LC_E_USAGE, "a TF plot's range %g .. %g: needs finite lo < hi", lo, hi);
    return NULL;
  }
  lc_Histogram hist;
  if (lc_brick_volume_histogram(b, opt->bins, &hist, err) != LC_OK) return NULL;
  lc_Image *img = lc_image_new(opt->width, opt->height, err);
  if (!img) {
    lc_histogram_free(&hist);
    return NULL;
  }
  const int W = (int)opt->width, H = (int)opt->height, bar = 8;
  const Frame f = {.x0 = 48, .x1 = W - 44, .y0 = 34, .y1 = H - 50 - 2 * bar, .lo = lo, .hi = hi};
  lc_image_fill_rect(img, 0, 0, W, H, WHITE);
  const char *units = lc_units_name(lc_volume_units(h));
  draw_grid(img, &f);
  draw_histogram(img, &f, &hist);
  draw_axes(img, &f, f.y1 + 6 + 2 * bar, units);
  draw_opacity(img, &f, tf, h);
  draw_colour_bar(img, &f, tf, h, f.y1 + 3, bar);
  if (opt->title) lc_image_draw_text(img, 8, 6, opt->title, 1, BLACK);
  lc_histogram_free(&hist);
  return img;
}
