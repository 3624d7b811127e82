/* The CPU reference renderer: the same optical model as the kernels in double
   precision, at full resolution (L0) with trilinear reconstruction, any step,
   one thread per CPU. It is the ground truth for every error figure. */
#ifndef LC_REFERENCE_H
#define LC_REFERENCE_H

#include "brickfile.h"
#include "error.h"
#include "image.h"
#include "render.h"

typedef struct lc_Reference lc_Reference;

/* Decodes b's L0 into a dense in-memory volume (dims product times the stored
   voxel size). NULL with err set on failure. b must outlive the reference only
   during this call. */
lc_Reference *lc_reference_new(lc_Brick *b, lc_Err *err);

/* Frees ref; NULL is fine. */
void lc_reference_free(lc_Reference *ref);

/* Renders a frame with opt (levels and sampling are ignored: always L0,
   trilinear). *out is a new image the caller frees; NULL on failure. */
int lc_reference_render(lc_Reference *ref, const lc_RenderOptions *opt, lc_Image **out,
                        lc_RenderStats *stats, lc_Err *err);

#endif
