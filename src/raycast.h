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

/* Where a renderer's device and kernels come from; the library reads no
   environment, so front ends fill this from theirs ($LODCAST_DEVICE). */
typedef struct lc_RendererConfig {
  const char *device;     /* lc_cl_open's selector: index or name substring; NULL or "" for the first */
  const char *kernel_dir; /* folder holding lc_shared.h and raycast.cl */
  int verbose;            /* print the device chosen on stderr */
} lc_RendererConfig;

/* Opens the device cfg names and loads the kernel source from cfg->kernel_dir
   (kernels are built on first use). NULL with err set on failure; nothing is
   left open then. */
lc_Renderer *lc_renderer_new(const lc_RendererConfig *cfg, lc_Err *err);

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
