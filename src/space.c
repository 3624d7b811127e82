#include "space.h"

#include <math.h>
#include <stdio.h>

#include "source.h"

static void invert3(const double m[3][3], double out[3][3])
{
  const double det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                     m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                     m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
  for (int r = 0; r < 3; r++)
    for (int c = 0; c < 3; c++) {
      /* the cofactor of m[c][r], from the rows and columns cyclically after them */
      const int r1 = (c + 1) % 3, r2 = (c + 2) % 3, c1 = (r + 1) % 3, c2 = (r + 2) % 3;
      out[r][c] = (m[r1][c1] * m[r2][c2] - m[r1][c2] * m[r2][c1]) / det;
    }
}

/* A diagonal matrix inverts exactly (1 / s), so an axis-aligned volume maps as
   it did when world was voxel units times spacing. */
static int is_diagonal(const double m[3][3])
{
  for (int r = 0; r < 3; r++)
    for (int c = 0; c < 3; c++)
      if (r != c && m[r][c] != 0) return 0;
  return 1;
}

void lc_space_linear(const lc_BrickHeader *h, double lin[3][3], double inv[3][3])
{
  for (int r = 0; r < 3; r++)
    for (int c = 0; c < 3; c++) lin[r][c] = h->affine[r][c];
  if (is_diagonal(lin)) {
    for (int r = 0; r < 3; r++)
      for (int c = 0; c < 3; c++) inv[r][c] = r == c ? 1.0 / lin[r][r] : 0.0;
  } else {
    invert3(lin, inv);
  }
}

void lc_space_from_header(const lc_BrickHeader *h, lc_Space *s)
{
  lc_space_linear(h, s->lin, s->inv);
  for (int r = 0; r < 3; r++)
    s->corner[r] = h->origin[r] - 0.5 * (s->lin[r][0] + s->lin[r][1] + s->lin[r][2]);
}

void lc_space_to_world(const lc_Space *s, const double cell[3], double world[3])
{
  double w[3];
  for (int r = 0; r < 3; r++)
    w[r] = s->lin[r][0] * cell[0] + s->lin[r][1] * cell[1] + s->lin[r][2] * cell[2] + s->corner[r];
  for (int r = 0; r < 3; r++) world[r] = w[r];
}

void lc_space_vector_to_cell(const lc_Space *s, const double world[3], double cell[3])
{
  double c[3];
  for (int r = 0; r < 3; r++) c[r] = s->inv[r][0] * world[0] + s->inv[r][1] * world[1] + s->inv[r][2] * world[2];
  for (int r = 0; r < 3; r++) cell[r] = c[r];
}

void lc_space_to_cell(const lc_Space *s, const double world[3], double cell[3])
{
  const double d[3] = {world[0] - s->corner[0], world[1] - s->corner[1], world[2] - s->corner[2]};
  lc_space_vector_to_cell(s, d, cell);
}

void lc_space_box_bounds(const lc_Space *s, const double lo[3], const double hi[3], double wlo[3],
                         double whi[3])
{
  /* centre +- |lin| * half extent: the box's corners' bounds */
  for (int r = 0; r < 3; r++) {
    double centre = s->corner[r], reach = 0;
    for (int c = 0; c < 3; c++) {
      centre += s->lin[r][c] * 0.5 * (lo[c] + hi[c]);
      reach += fabs(s->lin[r][c]) * 0.5 * (hi[c] - lo[c]);
    }
    wlo[r] = centre - reach;
    whi[r] = centre + reach;
  }
}

void lc_brick_world_bounds(const lc_BrickHeader *h, double lo[3], double hi[3])
{
  lc_Space s;
  lc_space_from_header(h, &s);
  const double zero[3] = {0, 0, 0}, dims[3] = {h->dims[0], h->dims[1], h->dims[2]};
  lc_space_box_bounds(&s, zero, dims, lo, hi);
}

void lc_brick_world_centre(const lc_BrickHeader *h, double centre[3])
{
  lc_Space s;
  lc_space_from_header(h, &s);
  const double mid[3] = {0.5 * h->dims[0], 0.5 * h->dims[1], 0.5 * h->dims[2]};
  lc_space_to_world(&s, mid, centre);
}

void lc_space_default(const double spacing[3], double affine[3][3], double origin[3])
{
  for (int r = 0; r < 3; r++) {
    for (int c = 0; c < 3; c++) affine[r][c] = r == c ? spacing[r] : 0.0;
    origin[r] = 0.5 * spacing[r];
  }
}

void lc_space_column_norms(const double affine[3][3], double spacing[3])
{
  for (int c = 0; c < 3; c++)
    spacing[c] = sqrt(affine[0][c] * affine[0][c] + affine[1][c] * affine[1][c] + affine[2][c] * affine[2][c]);
}

int lc_space_check(const char *path, const char *field, const double affine[3][3], const double origin[3],
                   lc_Err *err)
{
  for (int r = 0; r < 3; r++) {
    for (int c = 0; c < 3; c++)
      if (!isfinite(affine[r][c]))
        return lc_fail(err, LC_E_FORMAT, "%s: %s: direction of axis %c is not finite", path, field, "xyz"[c]);
    if (!(fabs(origin[r]) <= LC_SPACE_MAX_ORIGIN))
      return lc_fail(err, LC_E_RANGE, "%s: %s: origin along %c is %g; it must be finite, within +-%g mm", path,
                     field, "xyz"[r], origin[r], LC_SPACE_MAX_ORIGIN);
  }
  double norms[3];
  lc_space_column_norms(affine, norms);
  char what[256];
  snprintf(what, sizeof what, "%s: the length of the direction", field);
  int rc = lc_check_spacing(path, what, norms, err);
  if (rc != LC_OK) return rc;
  /* columns as unit vectors: |det| is the volume of the cell they span */
  double u[3][3];
  for (int r = 0; r < 3; r++)
    for (int c = 0; c < 3; c++) u[r][c] = affine[r][c] / norms[c];
  const double det = u[0][0] * (u[1][1] * u[2][2] - u[1][2] * u[2][1]) -
                     u[0][1] * (u[1][0] * u[2][2] - u[1][2] * u[2][0]) +
                     u[0][2] * (u[1][0] * u[2][1] - u[1][1] * u[2][0]);
  if (!(fabs(det) >= 1e-6))
    return lc_fail(err, LC_E_FORMAT, "%s: %s: the axis directions are (nearly) linearly dependent, so voxels "
                   "have no volume (determinant of the unit directions %g)", path, field, det);
  return LC_OK;
}

const char *lc_space_name(lc_AnatomicalSpace space)
{
  switch (space) {
  case LC_SPACE_RAS: return "RAS";
  case LC_SPACE_LPS: return "LPS";
  default: return "unknown";
  }
}
