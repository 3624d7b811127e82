#include "tf.h"

#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include "pool.h"

int lc_tf_init(lc_TF *tf, const double (*points)[5], int n, lc_TfUnits units, lc_Err *err)
{
  if (n < 1 || n > LC_TF_MAX_POINTS)
    return lc_fail(err, LC_E_USAGE, "a transfer function needs 1..%d points, got %d", LC_TF_MAX_POINTS, n);
  if (units != LC_TF_NORMALISED && units != LC_TF_INPUT && units != LC_TF_DATA_UNITS)
    return lc_fail(err, LC_E_USAGE, "transfer function units %d: not an lc_TfUnits", (int)units);
  tf->npoints = n;
  tf->units = units;
  tf->raw_units = units == LC_TF_INPUT;
  for (int i = 0; i < n; i++) {
    if (!isfinite(points[i][0]))
      return lc_fail(err, LC_E_USAGE, "transfer function point %d: value is not finite", i + 1);
    if (i > 0 && points[i][0] < points[i - 1][0])
      return lc_fail(err, LC_E_USAGE, "transfer function point %d: values must not decrease (%g after %g)",
                     i + 1, points[i][0], points[i - 1][0]);
    for (int c = 1; c < 5; c++)
      if (!(points[i][c] >= 0.0 && points[i][c] <= 1.0))
        return lc_fail(err, LC_E_USAGE, "transfer function point %d: %c = %g is outside [0, 1]", i + 1,
                       "vrgba"[c], points[i][c]);
    tf->value[i] = points[i][0];
    for (int c = 0; c < 4; c++) tf->rgba[i][c] = points[i][c + 1];
  }
  return LC_OK;
}

typedef struct Preset {
  const char *name;
  int n;
  double points[8][5];
} Preset;

/* Fractions of the range, tuned on the bundled u8 CT (air near 0, soft tissue
   around 0.3-0.45, bone above 0.55) and on T1 MRI (brain tissue mid-range):
   the presets of volumes without units, and of every call without a volume. */
static const Preset fraction_presets[] = {
  {"ct-skin", 4, {{0.00, 0, 0, 0, 0}, {0.24, 0.90, 0.60, 0.45, 0}, {0.32, 0.95, 0.70, 0.55, 0.08},
                  {1.00, 1.00, 0.85, 0.75, 0.10}}},
  {"ct-bone", 4, {{0.00, 0, 0, 0, 0}, {0.50, 0.90, 0.85, 0.75, 0}, {0.65, 1.00, 0.97, 0.90, 0.60},
                  {1.00, 1.00, 1.00, 1.00, 0.90}}},
  {"ct-skin-bone", 6, {{0.00, 0, 0, 0, 0}, {0.24, 0.85, 0.55, 0.40, 0}, {0.32, 0.90, 0.62, 0.48, 0.04},
                       {0.45, 0.90, 0.62, 0.48, 0.02}, {0.60, 1.00, 0.97, 0.90, 0.50},
                       {1.00, 1.00, 1.00, 1.00, 0.90}}},
  {"mri", 5, {{0.00, 0, 0, 0, 0}, {0.15, 0.30, 0.30, 0.60, 0}, {0.35, 0.70, 0.55, 0.50, 0.05},
              {0.60, 1.00, 0.90, 0.80, 0.30}, {1.00, 1.00, 1.00, 1.00, 0.60}}},
};

/* Hounsfield units: air -1000, lung -900..-500, fat -100..-50, soft tissue
   20..80, contrast-filled vessels 150..400, bone 300..3000. The lung and
   vessel shapes follow 3D Slicer's CT-Lung and CT-AAA presets (colours and
   thresholds); opacities are per voxel step here, without shading, so lower. */
static const Preset hu_presets[] = {
  {"ct-skin", 4, {{-1024, 0, 0, 0, 0}, {-600, 0.90, 0.60, 0.45, 0}, {-400, 0.95, 0.70, 0.55, 0.08},
                  {3071, 1.00, 0.85, 0.75, 0.10}}},
  {"ct-bone", 4, {{-1024, 0, 0, 0, 0}, {150, 0.90, 0.85, 0.75, 0}, {400, 1.00, 0.97, 0.90, 0.60},
                  {3071, 1.00, 1.00, 1.00, 0.90}}},
  {"ct-skin-bone", 6, {{-1024, 0, 0, 0, 0}, {-600, 0.85, 0.55, 0.40, 0}, {-400, 0.90, 0.62, 0.48, 0.04},
                       {100, 0.90, 0.62, 0.48, 0.02}, {350, 1.00, 0.97, 0.90, 0.50},
                       {3071, 1.00, 1.00, 1.00, 0.90}}},
  {"ct-soft-tissue", 8, {{-1024, 0, 0, 0, 0}, {-250, 0.90, 0.80, 0.50, 0}, {-100, 0.95, 0.85, 0.55, 0.01},
                         {-20, 0.85, 0.35, 0.30, 0.01}, {40, 0.80, 0.25, 0.20, 0.15}, {100, 0.90, 0.40, 0.30, 0.15},
                         {200, 1.00, 1.00, 0.95, 0.02}, {3071, 1.00, 1.00, 1.00, 0.05}}},
  {"ct-lung", 6, {{-1024, 0.30, 0.30, 1.00, 0}, {-650, 0.00, 0.00, 1.00, 0}, {-600, 0.13, 0.78, 0.07, 0.08},
                  {-450, 0.93, 1.00, 0.11, 0.08}, {-400, 0.89, 0.25, 0.02, 0}, {3071, 1.00, 0.30, 0.30, 0}}},
  {"ct-vessels", 6, {{-1024, 0, 0, 0, 0}, {140, 0.62, 0.36, 0.18, 0}, {170, 0.88, 0.60, 0.29, 0.30},
                     {215, 1.00, 1.00, 1.00, 0.35}, {420, 1.00, 0.94, 0.95, 0.45}, {3071, 0.83, 0.66, 1.00, 0.45}}},
};

/* The fraction presets again, over the volume's robust range instead of its
   whole one: from the AUTO_LOW-th to the AUTO_HIGH-th percentile of the
   whole-volume histogram, so that a few outliers (as micro-CT has) or a wide
   empty stretch of the range move nothing. */
static const struct { const char *name, *fraction; } auto_presets[] = {
  {"auto-skin", "ct-skin"}, {"auto-bone", "ct-bone"}, {"auto-skin-bone", "ct-skin-bone"}, {"auto-mri", "mri"}};
#define AUTO_LOW 1.0
#define AUTO_HIGH 99.9

#define COUNT(a) ((int)(sizeof(a) / sizeof((a)[0])))

const char *lc_tf_preset_names(void)
{
  return "ct-skin, ct-bone, ct-skin-bone, mri, ct-soft-tissue, ct-lung, ct-vessels, auto-skin, auto-bone, "
         "auto-skin-bone, auto-mri";
}

static const Preset *find(const Preset *list, int n, const char *name)
{
  for (int i = 0; i < n; i++)
    if (strcmp(list[i].name, name) == 0) return &list[i];
  return NULL;
}

/* The fraction preset an "auto-*" name stands for, or NULL. */
static const Preset *find_auto(const char *name)
{
  for (int i = 0; i < COUNT(auto_presets); i++)
    if (strcmp(auto_presets[i].name, name) == 0)
      return find(fraction_presets, COUNT(fraction_presets), auto_presets[i].fraction);
  return NULL;
}

static int unknown(const char *name, lc_Err *err)
{
  return lc_fail(err, LC_E_USAGE, "unknown transfer function preset '%s' (known: %s)", name, lc_tf_preset_names());
}

int lc_tf_preset_in(lc_TF *tf, const char *name, lc_Units units, lc_Err *err)
{
  const Preset *fraction = find(fraction_presets, COUNT(fraction_presets), name);
  const Preset *hu = find(hu_presets, COUNT(hu_presets), name);
  if (hu && (units == LC_UNITS_HU || !fraction)) return lc_tf_init(tf, hu->points, hu->n, LC_TF_INPUT, err);
  if (fraction) return lc_tf_init(tf, fraction->points, fraction->n, LC_TF_NORMALISED, err);
  if (find_auto(name))
    return lc_fail(err, LC_E_USAGE, "preset '%s' is placed on a volume's histogram: give the volume", name);
  return unknown(name, err);
}

int lc_tf_preset(lc_TF *tf, const char *name, lc_Err *err) { return lc_tf_preset_in(tf, name, LC_UNITS_NONE, err); }

/* Fraction preset p over b's robust range, in input units. */
static int preset_on_histogram(lc_TF *tf, const Preset *p, const lc_Brick *b, lc_Err *err)
{
  lc_Histogram hist;
  int rc = lc_brick_volume_histogram(b, 0, &hist, err);
  if (rc != LC_OK) return rc;
  const double lo = lc_histogram_percentile(&hist, AUTO_LOW), hi = lc_histogram_percentile(&hist, AUTO_HIGH);
  lc_histogram_free(&hist);
  double points[8][5];
  for (int i = 0; i < p->n; i++) {
    memcpy(points[i], p->points[i], sizeof points[i]);
    points[i][0] = lo + p->points[i][0] * (hi - lo);
  }
  return lc_tf_init(tf, (const double(*)[5])points, p->n, LC_TF_INPUT, err);
}

int lc_tf_preset_for(lc_TF *tf, const char *name, const lc_Brick *b, lc_Err *err)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  const lc_Units units = lc_volume_units(h);
  const Preset *p = find_auto(name);
  if (p) return preset_on_histogram(tf, p, b, err);
  if (units != LC_UNITS_HU && find(hu_presets, COUNT(hu_presets), name) &&
      !find(fraction_presets, COUNT(fraction_presets), name))
    return lc_fail(err, LC_E_USAGE, "preset '%s' is in HU, but %s is not a CT in HU (%s values %g .. %g; "
                   "presets for it: ct-skin, ct-bone, ct-skin-bone, mri, auto-*)", name, lc_brick_path(b),
                   lc_voxel_name(h->input_type), h->input_min, h->input_max);
  return lc_tf_preset_in(tf, name, units, err);
}

void lc_tf_for_volume(lc_TF *tf, const lc_Brick *b)
{
  tf->raw_units = tf->units == LC_TF_INPUT ||
                  (tf->units == LC_TF_DATA_UNITS && lc_volume_units(lc_brick_header(b)) != LC_UNITS_NONE);
}

/* Normalised value v on the TF's own scale: a raw-unit TF is evaluated at the
   value itself (so a constant volume, where every value normalises to 0,
   shows the TF at that value), never through the normalisation. */
static double on_tf_scale(const lc_TF *tf, double v, double vmin, double vmax)
{
  return tf->raw_units ? vmin + v * (vmax - vmin) : v;
}

void lc_tf_eval(const lc_TF *tf, double v, double vmin, double vmax, double rgba[4])
{
  int n = tf->npoints, hi = 0;
  v = on_tf_scale(tf, v, vmin, vmax);
  while (hi < n && tf->value[hi] <= v) hi++;
  if (hi == 0 || hi == n) {
    const double *c = tf->rgba[hi == 0 ? 0 : n - 1];
    for (int k = 0; k < 4; k++) rgba[k] = c[k];
    return;
  }
  double x0 = tf->value[hi - 1], x1 = tf->value[hi];
  double t = x1 > x0 ? (v - x0) / (x1 - x0) : 1.0;
  for (int k = 0; k < 4; k++) rgba[k] = tf->rgba[hi - 1][k] + t * (tf->rgba[hi][k] - tf->rgba[hi - 1][k]);
}

void lc_tf_bake(const lc_TF *tf, double vmin, double vmax, double step, uint32_t size, float *table)
{
  for (uint32_t i = 0; i < size; i++) {
    double rgba[4], v = size > 1 ? (double)i / (size - 1) : 0.0;
    lc_tf_eval(tf, v, vmin, vmax, rgba);
    rgba[3] = 1.0 - pow(1.0 - rgba[3], step);
    for (int k = 0; k < 4; k++) table[4 * i + k] = (float)rgba[k];
  }
}

/* Transmittance per voxel below this counts as this: the extinction of an
   opaque TF point (a = 1) is then finite (27.6 per voxel), and its segments'
   opacity 1 - 1e-12 per voxel. */
#define MIN_TRANSMITTANCE 1e-12

/* Transmittance u = 1 - a at a stretch's end, with its log (each end's
   shared by the two sub-steps beside it: one log per sub-step). */
typedef struct Clear {
  double u, log_u;
} Clear;

static Clear clear_at(double a)
{
  const double u = fmax(1.0 - a, MIN_TRANSMITTANCE);
  return (Clear){u, log(u)};
}

/* The mean extinction -ln u over a stretch where u goes linearly from c0.u to
   c1.u, 1 - (u1 ln u1 - u0 ln u0) / (u1 - u0), and where along it (0 at c0,
   1 at c1) the extinction has its centroid, int t (-ln u) dt / int -ln u dt,
   from u^2 ln u's antiderivative too: a stretch's colour is the mean of its
   points weighted as its emission weights them (toward an opaque end). Where
   u hardly changes the formulas cancel: the mean of the logs, and 1/2. */
static double mean_extinction(Clear c0, Clear c1, double *centroid)
{
  const double du = c1.u - c0.u;
  if (fabs(du) < 1e-4 * fmin(c0.u, c1.u)) {
    *centroid = 0.5;
    return -0.5 * (c0.log_u + c1.log_u);
  }
  const double h0 = c0.u * c0.log_u, h1 = c1.u * c1.log_u, mean = 1.0 - (h1 - h0) / du;
  const double g = 0.5 * (c1.u * h1 - c0.u * h0) - 0.25 * (c1.u * c1.u - c0.u * c0.u);
  const double hh = h1 - c1.u - (h0 - c0.u);
  *centroid = mean > 0 ? fmin(fmax(-(g - c0.u * hh) / (du * du) / mean, 0.0), 1.0) : 0.5;
  return mean;
}

/* The TF on the normalised interval [u0, u1] between two of its points (or
   beyond them), where it is linear: its RGBA at both ends, from two points
   inside, so that a vertical step at an end (two points at one value) takes
   the side this piece is on. */
static void piece_ends(const lc_TF *tf, double vmin, double vmax, double u0, double u1, double e0[4], double e1[4])
{
  double q1[4], q3[4];
  lc_tf_eval(tf, u0 + 0.25 * (u1 - u0), vmin, vmax, q1);
  lc_tf_eval(tf, u0 + 0.75 * (u1 - u0), vmin, vmax, q3);
  for (int k = 0; k < 4; k++) {
    e0[k] = fmin(fmax(1.5 * q1[k] - 0.5 * q3[k], 0.0), 1.0);
    e1[k] = fmin(fmax(1.5 * q3[k] - 0.5 * q1[k], 0.0), 1.0);
  }
}

/* The TF's points inside the open interval between sf and sb, normalised, in
   the order a segment from sf to sb meets them, between sf and sb: returns
   how many values cuts holds (LC_TF_MAX_POINTS + 2 at most). */
static int segment_cuts(const lc_TF *tf, double vmin, double vmax, double sf, double sb, double *cuts)
{
  const double lo = fmin(sf, sb), hi = fmax(sf, sb);
  int n = 0;
  cuts[n++] = sf;
  for (int i = 0; i < tf->npoints; i++) {
    const int p = sb > sf ? i : tf->npoints - 1 - i;
    const double x = tf->raw_units ? (tf->value[p] - vmin) / (vmax - vmin) : tf->value[p];
    if (x > lo && x < hi && x != cuts[n - 1]) cuts[n++] = x;
  }
  cuts[n++] = sb;
  return n;
}

void lc_tf_preintegrate(const lc_TF *tf, double vmin, double vmax, double sf, double sb, double length,
                        double rgba[4])
{
  if (sf == sb || (tf->raw_units && !(vmax > vmin))) { /* one value all along (a constant volume: lc_tf_eval's) */
    lc_tf_eval(tf, sf, vmin, vmax, rgba);
    const double a = 1.0 - pow(1.0 - rgba[3], length);
    for (int k = 0; k < 3; k++) rgba[k] *= a;
    rgba[3] = a;
    return;
  }
  double cuts[LC_TF_MAX_POINTS + 2], color[3] = {0, 0, 0}, clear = 1.0;
  const int ncuts = segment_cuts(tf, vmin, vmax, sf, sb, cuts);
  const double per_value = length / fabs(sb - sf); /* voxels of ray per unit of normalised value */
  /* Each piece (the TF linear on it) in sub-steps, each with its exact optical
     depth and its colour at its emission's centroid: what is left is the
     attenuation inside a sub-step, second order in it, whose count grows with
     the piece's depth and width. */
  for (int i = 0; i + 1 < ncuts && clear > MIN_TRANSMITTANCE; i++) {
    double e0[4], e1[4];
    piece_ends(tf, vmin, vmax, cuts[i], cuts[i + 1], e0, e1);
    if (e0[3] == 0 && e1[3] == 0) continue; /* no emission, no attenuation */
    double unused;
    const double width = fabs(cuts[i + 1] - cuts[i]);
    const double depth = per_value * width * mean_extinction(clear_at(e0[3]), clear_at(e1[3]), &unused);
    const int m = 1 + (int)fmin(255.0, ceil(16.0 * depth + 64.0 * width));
    Clear c0 = clear_at(e0[3]);
    for (int j = 0; j < m && clear > MIN_TRANSMITTANCE; j++) {
      const double t0 = (double)j / m, t1 = (double)(j + 1) / m;
      const Clear c1 = clear_at(e0[3] + t1 * (e1[3] - e0[3]));
      double centroid;
      const double a = 1.0 - exp(-per_value * width / m * mean_extinction(c0, c1, &centroid));
      const double tm = t0 + centroid / m;
      for (int k = 0; k < 3; k++) color[k] += clear * a * (e0[k] + tm * (e1[k] - e0[k]));
      clear *= 1.0 - a;
      c0 = c1;
    }
  }
  for (int k = 0; k < 3; k++) rgba[k] = color[k];
  rgba[3] = 1.0 - clear;
}

typedef struct PreintBake {
  const lc_TF *tf;
  double vmin, vmax, step;
  uint32_t n;
  float *table;
} PreintBake;

static void bake_preint_row(void *ctx, int worker, size_t b)
{
  (void)worker;
  const PreintBake *p = ctx;
  for (uint32_t f = 0; f < p->n; f++) {
    double rgba[4];
    lc_tf_preintegrate(p->tf, p->vmin, p->vmax, (double)f / (p->n - 1), (double)b / (p->n - 1), p->step, rgba);
    for (int k = 0; k < 4; k++) p->table[4 * (b * p->n + f) + k] = (float)rgba[k];
  }
}

void lc_tf_bake_preintegrated(const lc_TF *tf, double vmin, double vmax, double step, uint32_t n, float *table)
{
  PreintBake p = {tf, vmin, vmax, step, n, table};
  lc_Pool *pool = n >= 64 ? lc_pool_new(lc_cpu_count()) : NULL; /* a 256^2 table is some 0.2 s of one core */
  if (pool) {
    lc_pool_start(pool, bake_preint_row, &p, n);
    lc_pool_free(pool); /* waits for the rows */
    return;
  }
  for (uint32_t b = 0; b < n; b++) bake_preint_row(&p, 0, b);
}

int lc_tf_same(const lc_TF *a, const lc_TF *b)
{
  return a->npoints == b->npoints && a->raw_units == b->raw_units &&
         memcmp(a->value, b->value, sizeof a->value[0] * (size_t)a->npoints) == 0 &&
         memcmp(a->rgba, b->rgba, sizeof a->rgba[0] * (size_t)a->npoints) == 0;
}

static int same_double(double a, double b) { return memcmp(&a, &b, sizeof a) == 0; }

int lc_tf_bake_cached(lc_TfBake *c, const lc_TF *tf, double vmin, double vmax, double step, uint32_t size,
                      uint32_t tables, uint32_t preint_size, int *reused, lc_Err *err)
{
  *reused = c->table && lc_tf_same(&c->tf, tf) && same_double(c->vmin, vmin) && same_double(c->vmax, vmax) &&
            same_double(c->step, step) && c->size == size && c->tables == tables && c->preint_size == preint_size;
  if (*reused) return LC_OK;
  lc_tf_bake_free(c);
  const size_t preint_entries = (size_t)preint_size * preint_size;
  c->table = malloc(sizeof(float) * 4 * size * (size_t)tables);
  c->preint = preint_size ? malloc(sizeof(float) * 4 * preint_entries * tables) : NULL;
  if (!c->table || (preint_size && !c->preint)) {
    lc_tf_bake_free(c);
    return lc_fail(err, LC_E_NOMEM, "out of memory");
  }
  for (uint32_t j = 0; j < tables; j++) {
    lc_tf_bake(tf, vmin, vmax, step * (double)(1u << j), size, c->table + (size_t)j * 4 * size);
    if (preint_size)
      lc_tf_bake_preintegrated(tf, vmin, vmax, step * (double)(1u << j), preint_size,
                               c->preint + (size_t)j * 4 * preint_entries);
  }
  c->tf = *tf;
  c->vmin = vmin, c->vmax = vmax, c->step = step;
  c->size = size, c->tables = tables, c->preint_size = preint_size;
  return LC_OK;
}

void lc_tf_bake_free(lc_TfBake *c)
{
  free(c->table);
  free(c->preint);
  memset(c, 0, sizeof *c);
}

int lc_tf_transparent_over(const lc_TF *tf, double vmin, double vmax, double lo, double hi)
{
  double rgba[4];
  lc_tf_eval(tf, lo, vmin, vmax, rgba);
  if (rgba[3] > 0) return 0;
  lc_tf_eval(tf, hi, vmin, vmax, rgba);
  if (rgba[3] > 0) return 0;
  const double from = on_tf_scale(tf, lo, vmin, vmax), to = on_tf_scale(tf, hi, vmin, vmax);
  for (int i = 0; i < tf->npoints; i++)
    if (tf->value[i] > from && tf->value[i] < to && tf->rgba[i][3] > 0) return 0;
  return 1;
}

int lc_tf_constant_over(const lc_TF *tf, double vmin, double vmax, double lo, double hi)
{
  double a[4], b[4];
  lc_tf_eval(tf, lo, vmin, vmax, a);
  lc_tf_eval(tf, hi, vmin, vmax, b);
  if (memcmp(a, b, sizeof a) != 0) return 0;
  /* piecewise linear: constant when every control point inside agrees too */
  const double from = on_tf_scale(tf, lo, vmin, vmax), to = on_tf_scale(tf, hi, vmin, vmax);
  for (int i = 0; i < tf->npoints; i++)
    if (tf->value[i] > from && tf->value[i] < to && memcmp(tf->rgba[i], a, sizeof a) != 0) return 0;
  return 1;
}
