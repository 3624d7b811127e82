/* Reconstructs a whole volume from a brick file at one uniform level and writes
   it as an attached-header NRRD, streaming one row of blocks at a time. */
#include "lodcast.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "atomic_file.h"
#include "brickfile.h"
#include "space.h"
#include "voxel.h"

/* Where the level's voxels are: for a volume its file placed (a named space or
   an affine other than diag(spacing) with the corner at 0), space directions
   (the affine's columns times 2^level) and the centre of the level's voxel 0;
   else spacings, as for files without orientation. */
static int write_placement(FILE *f, const lc_BrickHeader *h, int level)
{
  const double s = (double)(1u << level);
  double def[3][3], def_origin[3];
  lc_space_default(h->spacing, def, def_origin);
  if (h->space == LC_SPACE_UNKNOWN && memcmp(def, h->affine, sizeof def) == 0 &&
      memcmp(def_origin, h->origin, sizeof def_origin) == 0)
    return fprintf(f, "spacings: %.15g %.15g %.15g\n", h->spacing[0] * s, h->spacing[1] * s, h->spacing[2] * s) < 0;
  lc_Space space;
  lc_space_from_header(h, &space);
  const double first[3] = {0.5 * s, 0.5 * s, 0.5 * s};
  double origin[3];
  lc_space_to_world(&space, first, origin);
  const char *name = h->space == LC_SPACE_RAS ? "space: right-anterior-superior\n"
                     : h->space == LC_SPACE_LPS ? "space: left-posterior-superior\n" : "space dimension: 3\n";
  int bad = fputs(name, f) < 0 || fputs("space directions:", f) < 0;
  for (int c = 0; c < 3; c++)
    bad |= fprintf(f, " (%.17g,%.17g,%.17g)", h->affine[0][c] * s, h->affine[1][c] * s, h->affine[2][c] * s) < 0;
  return bad || fprintf(f, "\nspace origin: (%.17g,%.17g,%.17g)\n", origin[0], origin[1], origin[2]) < 0;
}

static int write_header(FILE *f, const lc_Brick *b, int level, const uint32_t d[3])
{
  const lc_BrickHeader *h = lc_brick_header(b);
  if (fprintf(f,
              "NRRD0004\n"
              "# lodcast export of %s at level %d\n"
              "type: %s\n"
              "dimension: 3\n"
              "sizes: %u %u %u\n",
              lc_brick_path(b), level, h->stored_type == LC_U8 ? "unsigned char" : "unsigned short", d[0], d[1],
              d[2]) < 0 ||
      write_placement(f, h, level) != 0)
    return -1;
  return fprintf(f,
                 "endian: little\n"
                 "encoding: raw\n"
                 "lodcast_value_offset:=%.17g\n"
                 "lodcast_value_scale:=%.17g\n"
                 "lodcast_input_type:=%s\n"
                 "\n",
                 h->quant_offset, h->quant_scale, lc_voxel_name(h->input_type)) < 0 ? -1 : 0;
}

/* Decodes the row of blocks at grid z = bz into slab (d[0] x d[1] x n voxels). */
static int decode_row(const lc_Brick *b, lc_BrickReader *rd, int level, uint32_t bz, const uint32_t d[3],
                      uint8_t *slab, uint8_t *block, lc_Err *err)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  const size_t bytes = lc_voxel_size(h->stored_type);
  const uint32_t n = h->block >> level;
  for (uint32_t by = 0; by < h->grid[1]; by++)
    for (uint32_t bx = 0; bx < h->grid[0]; bx++) {
      uint32_t index = lc_brick_entry_of(b, bx + h->grid[0] * (by + h->grid[1] * bz));
      int rc = lc_brick_read_level(b, rd, index, level, block, err);
      if (rc != LC_OK) return rc;
      uint32_t x0 = bx * n, y0 = by * n;
      uint32_t ex = d[0] - x0 < n ? d[0] - x0 : n, ey = d[1] - y0 < n ? d[1] - y0 : n;
      for (uint32_t z = 0; z < n; z++)
        for (uint32_t y = 0; y < ey; y++)
          memcpy(slab + (((size_t)z * d[1] + y0 + y) * d[0] + x0) * bytes,
                 block + (((size_t)z * n + y) * n) * bytes, ex * bytes);
    }
  return LC_OK;
}

int lc_export_nrrd(lc_Brick *b, int level, const char *out_path, lc_Err *err)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  if (level < 0 || (uint32_t)level >= h->levels)
    return lc_fail(err, LC_E_USAGE, "--level %d: %s has levels 0..%u", level, lc_brick_path(b), h->levels - 1);
  int rc = lc_atomic_check_not_input(out_path, lc_brick_path(b), err);
  if (rc != LC_OK) return rc;
  uint32_t d[3];
  lc_brick_level_dims(h, level, d);
  const uint32_t n = h->block >> level;
  const size_t bytes = lc_voxel_size(h->stored_type);
  const size_t slice_bytes = (size_t)d[0] * d[1] * bytes;
  uint8_t *slab = malloc(slice_bytes * n);
  uint8_t *block = malloc((size_t)lc_brick_level_bytes(h, level));
  lc_BrickReader *rd = lc_brick_reader_new();
  lc_AtomicFile *af = NULL;
  if ((rc = lc_atomic_open(out_path, &af, err)) != LC_OK) goto done;
  FILE *f = lc_atomic_stream(af);
  if (!slab || !block || !rd) {
    rc = lc_fail(err, LC_E_NOMEM, "out of memory exporting %s", lc_brick_path(b));
    goto done;
  }
  if (write_header(f, b, level, d) != 0) goto write_error;
  for (uint32_t bz = 0; bz < h->grid[2]; bz++) {
    if ((rc = decode_row(b, rd, level, bz, d, slab, block, err)) != LC_OK) goto done;
    uint32_t z0 = bz * n, nz = d[2] - z0 < n ? d[2] - z0 : n;
    if (bytes == 2 && lc_host_big_endian()) lc_swap_bytes(slab, 2, slice_bytes * nz / 2);
    if (fwrite(slab, 1, slice_bytes * nz, f) != slice_bytes * nz) goto write_error;
  }
  rc = lc_atomic_commit(af, err);
  af = NULL;
  goto done;
write_error:
  rc = lc_fail(err, LC_E_IO, "%s: write failed: %s", lc_atomic_temp_path(af), strerror(errno));
done:
  lc_atomic_abort(af);
  free(slab);
  free(block);
  lc_brick_reader_free(rd);
  return rc;
}
