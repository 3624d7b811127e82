/* The OpenCL ray caster: a renderer owns a device, its compiled kernels and the
   packed brick atlas of the last frame (kept while the volume and its selection
   stay the same). */
#ifndef LC_RAYCAST_H
#define LC_RAYCAST_H

#include "brickfile.h"
#include "error.h"
#include "image.h"
#include "render.h"

typedef struct lc_Renderer lc_Renderer;

/* Opens the OpenCL device named by `device` (see lc_cl_open; NULL for
   $LODCAST_DEVICE or the first). With verbose set, prints the device chosen on
   stderr. NULL with err set on failure. */
lc_Renderer *lc_renderer_new(const char *device, int verbose, lc_Err *err);

/* Releases the renderer and its device objects; NULL is fine. */
void lc_renderer_free(lc_Renderer *r);

/* "platform / device" of the renderer. */
const char *lc_renderer_device(const lc_Renderer *r);

/* Renders one frame of b: fills *out with a new image (the caller frees it with
   lc_image_free) and stats (may be NULL). A selection whose atlas does not fit
   the device is LC_E_NOMEM naming both sizes. On failure *out is NULL. */
int lc_render(lc_Renderer *r, lc_Brick *b, const lc_RenderOptions *opt, lc_Image **out,
              lc_RenderStats *stats, lc_Err *err);

#endif
