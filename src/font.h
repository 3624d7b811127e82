/* A built-in 5x7 bitmap font for labels drawn into images (heat-map legends,
   contact sheets): printable ASCII only, one fixed-width cell per character. */
#ifndef LC_FONT_H
#define LC_FONT_H

#include "image.h"

/* A glyph's ink is 5 x 7 pixels; each character advances 6 (one blank column) and a
   line of text is 7 pixels tall, all times the scale. */
#define LC_FONT_GLYPH_W 5
#define LC_FONT_GLYPH_H 9
#define LC_FONT_ADVANCE 6

/* Draws text with its top-left corner at (x, y), each font pixel a scale x scale
   square of rgba (no blending), clipped to the image. Characters outside 32..126
   are drawn as '?'. Returns the width drawn, lc_text_width(text, scale); draws
   nothing and returns 0 when scale < 1 or text is NULL. */
int lc_image_draw_text(lc_Image *img, int x, int y, const char *text, int scale, const uint8_t rgba[4]);

/* Width in pixels that text takes at scale: LC_FONT_ADVANCE * scale per character,
   less the blank column after the last; 0 for empty or NULL text or scale < 1. */
int lc_text_width(const char *text, int scale);

/* Height in pixels of a line of text at scale (LC_FONT_GLYPH_H * scale). */
int lc_text_height(int scale);

#endif
