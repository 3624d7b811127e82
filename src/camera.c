#include "camera.h"

#include <math.h>
#include <string.h>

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

/* Pixel index i whose centre (i + 1/2) is nearest s in [-1, 1] screen units
   across n pixels, moved by `by` pixels and clamped into [0, n]. */
static uint32_t pixel_at(double s, uint32_t n, double by)
{
  double p = floor((s + 1.0) * 0.5 * n - 0.5 + by);
  return p < 0 ? 0 : p > n ? n : (uint32_t)p;
}

lc_PixelRect lc_camera_pixel_rect(const lc_CameraBasis *b, uint32_t w, uint32_t h, const double (*points)[3], int n)
{
  const lc_PixelRect whole = {0, 0, w, h};
  const double aspect = (double)w / h, scale = b->ortho ? b->half_height : b->tan_half_fov;
  double lo[2] = {INFINITY, INFINITY}, hi[2] = {-INFINITY, -INFINITY};
  for (int i = 0; i < n; i++) {
    double d[3] = {points[i][0] - b->eye[0], points[i][1] - b->eye[1], points[i][2] - b->eye[2]};
    double depth = b->ortho ? 1.0 : dot3(d, b->f);
    if (!(depth > 1e-9 * sqrt(dot3(d, d)))) return whole; /* at or behind a perspective eye */
    double s[2] = {dot3(d, b->r) / (depth * scale * aspect), dot3(d, b->u) / (depth * scale)};
    for (int a = 0; a < 2; a++) {
      if (!isfinite(s[a])) return whole;
      lo[a] = s[a] < lo[a] ? s[a] : lo[a];
      hi[a] = s[a] > hi[a] ? s[a] : hi[a];
    }
  }
  /* image rows go down as screen y goes up */
  lc_PixelRect r = {pixel_at(lo[0], w, -2.0), pixel_at(-hi[1], h, -2.0), pixel_at(hi[0], w, 3.0),
                    pixel_at(-lo[1], h, 3.0)};
  if (r.x0 >= r.x1 || r.y0 >= r.y1) r.x0 = r.x1 = r.y0 = r.y1 = 0;
  return r;
}

int lc_camera_check(const lc_Camera *cam, lc_Err *err)
{
  lc_CameraBasis unused;
  return lc_camera_basis(cam, &unused, err);
}

static const char *const VIEW_NAMES[] = {"anterior", "posterior", "left", "right", "superior", "inferior"};

int lc_view_parse(const char *name, lc_View *out)
{
  for (int v = 0; v < 6; v++)
    if (strcmp(name, VIEW_NAMES[v]) == 0) {
      *out = (lc_View)v;
      return 0;
    }
  return -1;
}

const char *lc_view_names(void) { return "anterior, posterior, left, right, superior, inferior"; }

lc_FrameOptions lc_frame_defaults(lc_View view)
{
  return (lc_FrameOptions){.view = view, .fov = 30, .margin = 1.1, .aspect = 1};
}

/* The world axis (0..2) and sign pointing toward the view's side, and the one
   that is up on screen: in RAS +y is anterior, +x right, +z superior; LPS
   turns x and y round. */
static void view_axes(lc_View view, lc_AnatomicalSpace space, int *toward, double *sign, int *up, double *up_sign)
{
  const double flip = space == LC_SPACE_LPS ? -1.0 : 1.0; /* x and y of LPS against RAS */
  *up = 2;
  *up_sign = 1;
  switch (view) {
  case LC_VIEW_ANTERIOR: *toward = 1, *sign = flip; break;
  case LC_VIEW_POSTERIOR: *toward = 1, *sign = -flip; break;
  case LC_VIEW_RIGHT: *toward = 0, *sign = flip; break;
  case LC_VIEW_LEFT: *toward = 0, *sign = -flip; break;
  case LC_VIEW_SUPERIOR: *toward = 2, *sign = 1, *up = 1, *up_sign = flip; break;
  default: *toward = 2, *sign = -1, *up = 1, *up_sign = flip; break; /* inferior */
  }
}

int lc_camera_frame(const lc_BrickHeader *h, const lc_FrameOptions *opt, lc_Camera *out, lc_Err *err)
{
  if ((unsigned)opt->view > LC_VIEW_INFERIOR) return lc_fail(err, LC_E_USAGE, "frame: unknown view %d", (int)opt->view);
  if (!(opt->margin > 0) || !isfinite(opt->margin))
    return lc_fail(err, LC_E_USAGE, "frame: margin must be a positive number, got %g", opt->margin);
  if (!(opt->aspect > 0) || !isfinite(opt->aspect))
    return lc_fail(err, LC_E_USAGE, "frame: aspect must be a positive number, got %g", opt->aspect);
  if (!opt->ortho && !(opt->fov > 0 && opt->fov < 180))
    return lc_fail(err, LC_E_USAGE, "frame: fov must be in (0, 180) degrees, got %g", opt->fov);
  double lo[3], hi[3];
  if (opt->has_box) {
    for (int a = 0; a < 3; a++) {
      lo[a] = opt->box_lo[a];
      hi[a] = opt->box_hi[a];
      if (!isfinite(lo[a]) || !isfinite(hi[a]) || !(lo[a] <= hi[a]))
        return lc_fail(err, LC_E_USAGE, "frame: box must be finite with lo <= hi along each axis (%c: %g .. %g)",
                       "xyz"[a], lo[a], hi[a]);
    }
  } else {
    lc_brick_world_bounds(h, lo, hi);
  }
  int toward, up;
  double sign, up_sign;
  view_axes(opt->view, h->space, &toward, &sign, &up, &up_sign);
  const int across = 3 - toward - up;
  double centre[3], half[3];
  for (int a = 0; a < 3; a++) {
    centre[a] = 0.5 * (lo[a] + hi[a]);
    half[a] = 0.5 * (hi[a] - lo[a]);
  }
  /* the half height of view the box needs at its front face, and a little for a flat box */
  double need = fmax(half[up], half[across] / opt->aspect) * opt->margin;
  if (!(need > 0)) need = fmax(1e-6, fmax(half[0], fmax(half[1], half[2])));
  double dist;
  memset(out, 0, sizeof *out);
  if (opt->ortho) {
    out->ortho = 1;
    out->ortho_height = 2 * need;
    dist = half[toward] + need; /* any eye outside the box sees the same */
  } else {
    out->fov = opt->fov;
    dist = half[toward] + need / tan(opt->fov * 3.14159265358979323846 / 360.0);
  }
  for (int a = 0; a < 3; a++) {
    out->target[a] = centre[a];
    out->eye[a] = centre[a] + (a == toward ? sign * dist : 0.0);
    out->up[a] = a == up ? up_sign : 0.0;
  }
  return LC_OK;
}
