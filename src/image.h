/* 8-bit RGBA images in memory and their PNG form. This module alone talks to
   libpng; its errors are translated into lc_Err here. */
#ifndef LC_IMAGE_H
#define LC_IMAGE_H

#include <stddef.h>
#include <stdint.h>

#include "error.h"

/* Largest width or height an image may have, in memory or in a PNG we load. */
#define LC_IMAGE_MAX_SIDE 8192u

/* Straight (not premultiplied) RGBA, 4 bytes a pixel, row 0 at the top, x fastest:
   pixel (x, y) starts at rgba[4 * ((size_t)y * width + x)]. */
typedef struct lc_Image {
  uint32_t width, height;
  uint8_t *rgba;
} lc_Image;

/* A w x h image of zeros (transparent black). w and h must be 1..LC_IMAGE_MAX_SIDE,
   else LC_E_RANGE. Free with lc_image_free. Returns NULL with err set on failure. */
lc_Image *lc_image_new(uint32_t w, uint32_t h, lc_Err *err);

/* Frees the image and its pixels; NULL is fine. */
void lc_image_free(lc_Image *img);

/* Encodes img as a PNG in memory: 8-bit RGB when every alpha is 255, else 8-bit
   RGBA; no time or text chunks and a fixed compression setup, so the same pixels
   always give the same bytes. On success *out (malloc'ed, the caller frees it) and
   *len hold the file; on failure *out is NULL, *len 0 and err is set. */
int lc_image_encode_png(const lc_Image *img, uint8_t **out, size_t *len, lc_Err *err);

/* Writes the bytes lc_image_encode_png makes to PATH.tmp, then renames it to path
   (atomic_file.h). On failure neither path nor PATH.tmp is left behind (an older
   file at path is untouched) and err names the file. */
int lc_image_save_png(const lc_Image *img, const char *path, lc_Err *err);

/* Loads a PNG of any colour type and bit depth as RGBA8: palettes and grey are
   expanded, 16-bit samples scaled to 8 bits, tRNS becomes alpha, missing alpha is
   255; no gamma correction. Width and height are checked against
   LC_IMAGE_MAX_SIDE before any pixel memory is allocated. A file that is not a PNG
   is LC_E_FORMAT, one that ends early LC_E_TRUNCATED, corrupt data LC_E_CORRUPT,
   each with a message naming the file. Free with lc_image_free; NULL on failure. */
lc_Image *lc_image_load_png(const char *path, lc_Err *err);

/* Copies src into dst with its top-left corner at (x, y), replacing dst's pixels
   (no blending); parts falling outside dst are clipped. */
void lc_image_blit(lc_Image *dst, const lc_Image *src, int x, int y);

/* Sets the pixels of the w x h rectangle at (x, y) to rgba, clipped to the image;
   an empty or fully outside rectangle does nothing. */
void lc_image_fill_rect(lc_Image *img, int x, int y, int w, int h, const uint8_t rgba[4]);

/* Sets the pixels of the line from (x0, y0) to (x1, y1), both ends included, to
   rgba (Bresenham, one pixel wide, no blending), clipped to the image; the work
   is bounded by the image's size whatever the endpoints. */
void lc_image_draw_line(lc_Image *img, int x0, int y0, int x1, int y1, const uint8_t rgba[4]);

#endif
