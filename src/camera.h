/* Look-at cameras (OpenGL's convention), perspective or orthographic, and the
   ray through each pixel centre, as DESIGN.md's conventions define them. */
#ifndef LC_CAMERA_H
#define LC_CAMERA_H

#include <stdint.h>

#include "lodcast.h"


/* The orthonormal basis: f = normalize(target - eye), r = normalize(f x up), u = r x f. */
typedef struct lc_CameraBasis {
  double eye[3], f[3], r[3], u[3];
  double tan_half_fov, half_height;
  int ortho;
} lc_CameraBasis;

/* Validates cam (finite, eye != target, up not parallel to the view, fov in
   (0, 180), ortho_height > 0) and computes its basis. */
int lc_camera_basis(const lc_Camera *cam, lc_CameraBasis *b, lc_Err *err);

/* Origin and unit direction of the ray through pixel (x, y) of a w x h image. */
void lc_camera_ray(const lc_CameraBasis *b, uint32_t w, uint32_t h, uint32_t x, uint32_t y,
                   double origin[3], double dir[3]);

/* The pixels of a w x h image whose rays can meet the convex hull of the n
   points: x0 <= x < x1, y0 <= y < y1 (empty when x0 == x1 or y0 == y1), the
   bounding rectangle of the points' projections widened by two pixels for
   the rounding of float rays; the whole image when a point is not in front
   of a perspective eye. */
typedef struct lc_PixelRect {
  uint32_t x0, y0, x1, y1;
} lc_PixelRect;
lc_PixelRect lc_camera_pixel_rect(const lc_CameraBasis *b, uint32_t w, uint32_t h, const double (*points)[3], int n);

#endif
