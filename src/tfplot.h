/* A TF drawn over the whole volume's histogram, where users design TFs: log
   counts as grey bars, the opacity curve and its points, a colour bar, axes in
   the data's units. Declared in lodcast.h (lc_tf_plot). */
#ifndef LC_TFPLOT_H
#define LC_TFPLOT_H

#include "lodcast.h"

#endif
