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

#endif
