#include "camera.h"

#include <math.h>

static double dot3(const double a[3], const double b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

static void cross3(const double a[3], const double b[3], double out[3])
{
  double c[3] = {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
  for (int i = 0; i < 3; i++) out[i] = c[i];
}

static double normalize3(double v[3])
{
  double n = sqrt(dot3(v, v));
  if (n > 0)
    for (int i = 0; i < 3; i++) v[i] /= n;
  return n;
}

int lc_camera_basis(const lc_Camera *cam, lc_CameraBasis *b, lc_Err *err)
{
  for (int i = 0; i < 3; i++)
    if (!isfinite(cam->eye[i]) || !isfinite(cam->target[i]) || !isfinite(cam->up[i]))
      return lc_fail(err, LC_E_USAGE, "camera: eye, target and up must be finite");
  for (int i = 0; i < 3; i++) {
    b->eye[i] = cam->eye[i];
    b->f[i] = cam->target[i] - cam->eye[i];
  }
  if (normalize3(b->f) == 0) return lc_fail(err, LC_E_USAGE, "camera: eye and target coincide");
  cross3(b->f, cam->up, b->r);
  if (normalize3(b->r) < 1e-9 * sqrt(dot3(cam->up, cam->up)) || dot3(cam->up, cam->up) == 0)
    return lc_fail(err, LC_E_USAGE, "camera: up is zero or parallel to the view direction");
  cross3(b->r, b->f, b->u);
  b->ortho = cam->ortho;
  if (cam->ortho) {
    if (!(cam->ortho_height > 0) || !isfinite(cam->ortho_height))
      return lc_fail(err, LC_E_USAGE, "camera: ortho_height must be positive, got %g", cam->ortho_height);
    b->half_height = cam->ortho_height / 2;
    b->tan_half_fov = 0;
  } else {
    if (!(cam->fov > 0 && cam->fov < 180))
      return lc_fail(err, LC_E_USAGE, "camera: fov must be in (0, 180) degrees, got %g", cam->fov);
    b->tan_half_fov = tan(cam->fov * 3.14159265358979323846 / 360.0);
    b->half_height = 0;
  }
  return LC_OK;
}

void lc_camera_ray(const lc_CameraBasis *b, uint32_t w, uint32_t h, uint32_t x, uint32_t y,
                   double origin[3], double dir[3])
{
  double sx = 2.0 * (x + 0.5) / w - 1.0, sy = 1.0 - 2.0 * (y + 0.5) / h, aspect = (double)w / h;
  for (int i = 0; i < 3; i++) {
    if (b->ortho) {
      origin[i] = b->eye[i] + sx * b->half_height * aspect * b->r[i] + sy * b->half_height * b->u[i];
      dir[i] = b->f[i];
    } else {
      origin[i] = b->eye[i];
      dir[i] = b->f[i] + sx * b->tan_half_fov * aspect * b->r[i] + sy * b->tan_half_fov * b->u[i];
    }
  }
  normalize3(dir);
}

int lc_camera_check(const lc_Camera *cam, lc_Err *err)
{
  lc_CameraBasis unused;
  return lc_camera_basis(cam, &unused, err);
}
