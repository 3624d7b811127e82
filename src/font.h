/* The metrics of the built-in 5x7 bitmap font that lc_image_draw_text
   (lodcast.h) draws labels with (heat-map legends, contact sheets): printable
   ASCII only, one fixed-width cell per character. */
#ifndef LC_FONT_H
#define LC_FONT_H

#include "lodcast.h"

/* A glyph's ink is 5 x 7 pixels; each character advances 6 (one blank column) and a
   line of text is 7 pixels tall, all times the scale. */
#define LC_FONT_GLYPH_W 5
#define LC_FONT_GLYPH_H 9
#define LC_FONT_ADVANCE 6

#endif
