/* The whole volume's histogram, summed from the per-block histograms of the
   brick file's table (no voxel is read), with its bin edges in input units,
   and percentiles from it; and the units a volume's values are in, as far as
   its header shows. Declared in lodcast.h (lc_Histogram, lc_Units). */
#ifndef LC_HISTOGRAM_H
#define LC_HISTOGRAM_H

#include "lodcast.h"

#endif
