#include "tf.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

int lc_tf_init(lc_TF *tf, const double (*points)[5], int n, int raw_units, lc_Err *err)
{
  if (n < 1 || n > LC_TF_MAX_POINTS)
    return lc_fail(err, LC_E_USAGE, "a transfer function needs 1..%d points, got %d", LC_TF_MAX_POINTS, n);
  tf->npoints = n;
  tf->raw_units = raw_units;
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

/* Normalised-value presets, tuned on the bundled CT (air near 0, soft tissue
   around 0.3-0.45, bone above 0.55) and on T1 MRI (brain tissue mid-range). */
static const Preset presets[] = {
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
enum { PRESET_COUNT = sizeof presets / sizeof presets[0] };

const char *lc_tf_preset_names(void) { return "ct-skin, ct-bone, ct-skin-bone, mri"; }

int lc_tf_preset(lc_TF *tf, const char *name, lc_Err *err)
{
  for (int i = 0; i < PRESET_COUNT; i++)
    if (strcmp(presets[i].name, name) == 0) return lc_tf_init(tf, presets[i].points, presets[i].n, 0, err);
  return lc_fail(err, LC_E_USAGE, "unknown transfer function preset '%s' (known: %s)", name, lc_tf_preset_names());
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

int lc_tf_same(const lc_TF *a, const lc_TF *b)
{
  return a->npoints == b->npoints && a->raw_units == b->raw_units &&
         memcmp(a->value, b->value, sizeof a->value[0] * (size_t)a->npoints) == 0 &&
         memcmp(a->rgba, b->rgba, sizeof a->rgba[0] * (size_t)a->npoints) == 0;
}

static int same_double(double a, double b) { return memcmp(&a, &b, sizeof a) == 0; }

int lc_tf_bake_cached(lc_TfBake *c, const lc_TF *tf, double vmin, double vmax, double step, uint32_t size,
                      uint32_t tables, int *reused, lc_Err *err)
{
  *reused = c->table && lc_tf_same(&c->tf, tf) && same_double(c->vmin, vmin) && same_double(c->vmax, vmax) &&
            same_double(c->step, step) && c->size == size && c->tables == tables;
  if (*reused) return LC_OK;
  lc_tf_bake_free(c);
  if (!(c->table = malloc(sizeof(float) * 4 * size * (size_t)tables))) return lc_fail(err, LC_E_NOMEM, "out of memory");
  for (uint32_t j = 0; j < tables; j++)
    lc_tf_bake(tf, vmin, vmax, step * (double)(1u << j), size, c->table + (size_t)j * 4 * size);
  c->tf = *tf;
  c->vmin = vmin, c->vmax = vmax, c->step = step;
  c->size = size, c->tables = tables;
  return LC_OK;
}

void lc_tf_bake_free(lc_TfBake *c)
{
  free(c->table);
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
