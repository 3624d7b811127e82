/* Index <-> world: where a volume's voxels sit in world (patient) coordinates.

   A brick header's affine and origin follow the files it came from (NRRD
   space directions and space origin, NIfTI's sform, ITK's MetaImage): the
   centre of voxel (i, j, k) lies at world = affine * (i, j, k) + origin. The
   renderers work in cell coordinates c, where voxel (i, j, k) covers
   [i, i+1) x [j, j+1) x [k, k+1) and its centre is c = (i, j, k) + 0.5
   (DESIGN's cell-centred convention), so
       world = affine * (c - 0.5) + origin = lin * c + corner,
   lin = affine and corner the world position of the box's corner c = 0. A
   volume whose file says nothing of orientation has affine = diag(spacing)
   and origin = spacing / 2: corner 0, world = voxel units times spacing, as
   before orientation was read. lc_brick_world_bounds, lc_brick_world_centre
   and lc_space_name (lodcast.h) are here too. */
#ifndef LC_SPACE_H
#define LC_SPACE_H

#include "lodcast.h"

/* The index -> world mapping of one volume in the form the renderers use. */
typedef struct lc_Space {
  double lin[3][3];    /* row-major: world_r = sum_c lin[r][c] * cell_c + corner_r */
  double inv[3][3];    /* lin's inverse */
  double corner[3];    /* world position of cell coordinate 0 */
} lc_Space;

/* The mapping of header h (validated when the file was opened). */
void lc_space_from_header(const lc_BrickHeader *h, lc_Space *s);

/* A point in cell coordinates to world, and back. */
void lc_space_to_world(const lc_Space *s, const double cell[3], double world[3]);
void lc_space_to_cell(const lc_Space *s, const double world[3], double cell[3]);

/* A direction (no translation) in world to cell units: its cell-space vector
   per world unit along it. */
void lc_space_vector_to_cell(const lc_Space *s, const double world[3], double cell[3]);

/* The linear part of h's index -> world map (lin, row-major) and its inverse:
   a gradient in cell units g_c becomes the world gradient inv^T * g_c. */
void lc_space_linear(const lc_BrickHeader *h, double lin[3][3], double inv[3][3]);

/* The world axis-aligned box around the cell box [lo, hi] (cell coordinates). */
void lc_space_box_bounds(const lc_Space *s, const double lo[3], const double hi[3], double wlo[3],
                         double whi[3]);

/* What a file without orientation gets: affine = diag(spacing), origin = spacing / 2. */
void lc_space_default(const double spacing[3], double affine[3][3], double origin[3]);

/* Checks an affine and origin read from path's header field (named in the
   message): every entry finite, the origin within +-LC_SPACE_MAX_ORIGIN, each
   column's norm (the spacing along that axis) in LC_SPACING_MIN..LC_SPACING_MAX,
   and the columns far from linearly dependent (|det| at least 1e-6 times the
   product of their norms). LC_OK, or LC_E_RANGE / LC_E_FORMAT naming path,
   field and the problem. */
int lc_space_check(const char *path, const char *field, const double affine[3][3], const double origin[3],
                   lc_Err *err);

/* The spacing along each axis: the norms of affine's columns. */
void lc_space_column_norms(const double affine[3][3], double spacing[3]);

#define LC_SPACE_MAX_ORIGIN 1e12

#endif
