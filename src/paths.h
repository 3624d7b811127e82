/* Where the kernels and the Lua library live: next to the source tree when
   run from a build, under PREFIX/share/lodcast when installed. */
#ifndef LC_PATHS_H
#define LC_PATHS_H

#include <stddef.h>

/* Finds the data directory (holding kernels/ and lua/): $LODCAST_DATA if set,
   else ../share/lodcast beside the executable, else the executable's source
   tree (its parent folder). Returns 0 and fills out, or -1 when none exists. */
int lc_data_dir(char *out, size_t size);

#endif
