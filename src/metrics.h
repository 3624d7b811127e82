/* Image error metrics: CIELAB Delta E (CIE76, the thesis's eq. 2.8, and
   CIEDE2000), RMSE and PSNR between two renderings, and Delta E heat maps. */
#ifndef LC_METRICS_H
#define LC_METRICS_H

#include <stdint.h>

#include "error.h"
#include "image.h"

typedef struct lc_DiffStats {
  uint32_t width, height;
  double de76_mean, de76_p99, de76_max;       /* CIE76 Delta E over the pixels */
  double de2000_mean, de2000_p99, de2000_max; /* CIEDE2000, kL = kC = kH = 1 */
  double rmse; /* over R, G and B of every pixel, in 0..255 units */
  double psnr; /* 20 log10(255 / rmse) dB; INFINITY for identical images */
} lc_DiffStats;

/* sRGB (IEC 61966-2-1) 8-bit values to CIELAB under D65 (Xn = 0.95047, Yn = 1,
   Zn = 1.08883): L in 0..100. */
void lc_srgb8_to_lab(const uint8_t rgb[3], double lab[3]);

/* CIE76 Delta E: the Euclidean distance between two CIELAB colours. */
double lc_de76(const double a[3], const double b[3]);

/* CIEDE2000 Delta E (Sharma, Wu and Dalal 2005) with kL = kC = kH = 1; symmetric. */
double lc_ciede2000(const double a[3], const double b[3]);

/* Compares a and b pixel by pixel, their R, G, B taken as sRGB (alpha ignored), and
   fills *out; p99 is the 99th percentile by nearest rank. When de76 is non-NULL it
   receives width*height per-pixel CIE76 values, row 0 first. Images of different
   sizes are LC_E_USAGE with a message giving both sizes. Returns 0, or a negative
   status with err set and *out and de76 unspecified. Allocates only scratch. */
int lc_image_diff(const lc_Image *a, const lc_Image *b, lc_DiffStats *out, float *de76,
                  lc_Err *err);

/* A heat map of w x h per-pixel Delta E values (row 0 first): 0 .. scale_max mapped
   onto a perceptual colour map (values above scale_max, and NaN, clamp to its top;
   negatives to its bottom), with a legend strip on the right (colour bar, tick
   labels from 0 to scale_max, caption "dE76"). The result is opaque, wider than w,
   and as tall as h or the legend's minimum height (the extra rows below the map
   are the legend's background). scale_max must be finite and > 0, else LC_E_USAGE;
   a result wider than LC_IMAGE_MAX_SIDE is LC_E_RANGE. Free with lc_image_free;
   NULL with err set on failure. */
lc_Image *lc_heatmap(const float *de, uint32_t w, uint32_t h, double scale_max, lc_Err *err);

#endif
