/* Where the kernels and the Lua library live: next to the source tree when
   run from a build, under PREFIX/share/lodcast when installed. */
#ifndef LC_PATHS_H
#define LC_PATHS_H

#include <stddef.h>

struct lc_RendererConfig;
struct lc_Err;

/* Finds the data directory (holding kernels/ and lua/): $LODCAST_DATA if set,
   else ../share/lodcast beside the executable, else the executable's source
   tree (its parent folder). Returns 0 and fills out, or -1 when none exists. */
int lc_data_dir(char *out, size_t size);

/* A renderer configuration for a front end: the device from `device`, else
   $LODCAST_DEVICE; kernels from lc_data_dir's kernels/ into kernel_dir (size
   bytes). Returns LC_OK, or LC_E_IO with err saying how to point at the data
   directory when none exists. */
int lc_frontend_renderer_config(const char *device, int verbose, char *kernel_dir, size_t size,
                                struct lc_RendererConfig *cfg, struct lc_Err *err);

#endif
