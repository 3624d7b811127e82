/* Image error metrics: CIELAB Delta E (CIE76, the thesis's eq. 2.8, and
   CIEDE2000), RMSE and PSNR between two renderings, and Delta E heat maps. */
#ifndef LC_METRICS_H
#define LC_METRICS_H

#include <stdint.h>

#include "lodcast.h"


/* sRGB (IEC 61966-2-1) 8-bit values to CIELAB under D65 (Xn = 0.95047, Yn = 1,
   Zn = 1.08883): L in 0..100. */
void lc_srgb8_to_lab(const uint8_t rgb[3], double lab[3]);

/* CIE76 Delta E: the Euclidean distance between two CIELAB colours. */
double lc_de76(const double a[3], const double b[3]);

/* CIEDE2000 Delta E (Sharma, Wu and Dalal 2005) with kL = kC = kH = 1; symmetric. */
double lc_ciede2000(const double a[3], const double b[3]);


#endif
