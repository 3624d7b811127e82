/* What the renderer suites (test_render, test_shading, test_preint) share:
   their scratch folder and renderer, renderers on the test's device, brick
   files made by prep, cameras set in a volume's own frame, checkerboards of
   levels, and frames with and without the shortcuts. Included once per suite, after check.h. */
#ifndef LC_RENDER_FIXTURE_H
#define LC_RENDER_FIXTURE_H

#include <stdio.h>
#include <stdlib.h>

#include "lodcast.h"
#include "render.h"
#include "space.h"

static char tmpdir[1024];
static lc_Renderer *renderer;

/* INPUT prepped with blocks of `block` into tmpdir/NAME.lcv, opened; NULL
   (after a failed check) on any error. */
static lc_Brick *prep_file(const char *input, const char *name, uint32_t block)
{
  char out[1200];
  snprintf(out, sizeof out, "%s/%s.lcv", tmpdir, name);
  lc_Err err = {0};
  lc_Source *src = lc_source_open(input, NULL, &err);
  CHECK(src != NULL, "open %s: %s", input, err.msg);
  if (!src) return NULL;
  lc_PrepOptions opt = lc_prep_defaults();
  opt.block = block;
  opt.progress = 0;
  int rc = lc_prep(src, out, &opt, NULL, &err);
  lc_source_close(src);
  CHECK(rc == LC_OK, "prep %s: %s", input, err.msg);
  lc_Brick *b = rc == LC_OK ? lc_brick_open(out, &err) : NULL;
  CHECK(b != NULL, "open brick: %s", err.msg);
  return b;
}

/* Maps a camera set in the volume's own frame (voxel units times spacing, the
   box [0, dims * spacing)) into world through the file's affine, so that the
   views below see every volume as before orientation was read (the chest's
   MetaImage flips y and z). */
static inline lc_Camera in_world(const lc_BrickHeader *h, lc_Camera c)
{
  lc_Space s;
  lc_space_from_header(h, &s);
  double eye[3], target[3], up[3], zero[3] = {0, 0, 0}, origin[3];
  for (int a = 0; a < 3; a++) {
    eye[a] = c.eye[a] / h->spacing[a];
    target[a] = c.target[a] / h->spacing[a];
    up[a] = c.up[a] / h->spacing[a];
  }
  lc_space_to_world(&s, eye, c.eye);
  lc_space_to_world(&s, target, c.target);
  lc_space_to_world(&s, up, c.up);
  lc_space_to_world(&s, zero, origin);
  for (int a = 0; a < 3; a++) c.up[a] -= origin[a];
  return c;
}

/* A renderer on the test's device with a block cache of cache_mb. */
static inline lc_Renderer *new_renderer(double cache_mb, lc_Err *err)
{
  char kernels[4200];
  const char *data = getenv("LODCAST_DATA");
  snprintf(kernels, sizeof kernels, "%s/kernels", data && *data ? data : ".");
  const lc_RendererConfig cfg = {.device = getenv("LODCAST_DEVICE"), .kernel_dir = kernels, .cache_mb = cache_mb};
  return lc_renderer_new(&cfg, err);
}

/* Levels per row-major block: 0 and `coarse` in a 3D checkerboard. */
static inline uint8_t *checkerboard(const lc_BrickHeader *h, int coarse)
{
  uint8_t *levels = malloc(h->nblocks);
  for (uint32_t z = 0, i = 0; z < h->grid[2]; z++)
    for (uint32_t y = 0; y < h->grid[1]; y++)
      for (uint32_t x = 0; x < h->grid[0]; x++, i++) levels[i] = (uint8_t)(((x + y + z) & 1) ? coarse : 0);
  return levels;
}

/* opt rendered with the shortcuts (fast) and by the general path, which
   takes none, and their difference; sf and sg may be NULL. */
static inline int render_fast_and_general(lc_Brick *b, const lc_RenderOptions *opt, lc_Image **fast,
                                          lc_Image **general, lc_RenderStats *sf, lc_RenderStats *sg, lc_DiffStats *d,
                                          lc_Err *err)
{
  int rc = lc_render(renderer, b, opt, fast, sf, err);
  lc_renderer_set_shortcuts(renderer, 0);
  if (rc == LC_OK) rc = lc_render(renderer, b, opt, general, sg, err);
  lc_renderer_set_shortcuts(renderer, 1);
  return rc == LC_OK ? lc_image_diff(*fast, *general, d, NULL, err) : rc;
}

#endif
