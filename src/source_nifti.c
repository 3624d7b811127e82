/* NIfTI-1 input: niftiio reads the header (.nii, .nii.gz, .hdr/.img pairs);
   the voxels are streamed by lc_source_from_stream from the image file. */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <nifti1_io.h>

#include "bytestream.h"
#include "source.h"
#include "space.h"

/* The sform when its code says it is set, else the qform (niftiio has made
   its matrix from the quaternion), else nothing: pixdim spacing alone, in
   lodcast's own frame. NIfTI's world is RAS. */
static int read_orientation(const char *path, const nifti_image *nim, lc_SourceInfo *info, lc_Err *err)
{
  const mat44 *m = nim->sform_code > 0 ? &nim->sto_xyz : nim->qform_code > 0 ? &nim->qto_xyz : NULL;
  if (!m) return LC_OK;
  for (int r = 0; r < 3; r++) {
    for (int c = 0; c < 3; c++) info->affine[r][c] = m->m[r][c];
    info->origin[r] = m->m[r][3];
  }
  int rc = lc_space_check(path, nim->sform_code > 0 ? "sform" : "qform", info->affine, info->origin, err);
  if (rc != LC_OK) return rc;
  lc_space_column_norms(info->affine, info->spacing);
  info->space = LC_SPACE_RAS;
  info->oriented = 1;
  return LC_OK;
}

/* niftiio's byteorder value for big-endian data (its MSB_FIRST is private). */
enum { NIFTI_BIG_ENDIAN = 2 };

static int nifti_voxel_type(int datatype, lc_VoxelType *out)
{
  switch (datatype) {
  case DT_UINT8: *out = LC_U8; return 0;
  case DT_INT8: *out = LC_I8; return 0;
  case DT_UINT16: *out = LC_U16; return 0;
  case DT_INT16: *out = LC_I16; return 0;
  case DT_UINT32: *out = LC_U32; return 0;
  case DT_INT32: *out = LC_I32; return 0;
  case DT_FLOAT32: *out = LC_F32; return 0;
  default: return -1;
  }
}

static int has_suffix(const char *s, const char *suffix)
{
  size_t n = strlen(s), m = strlen(suffix);
  return n >= m && strcmp(s + n - m, suffix) == 0;
}

lc_Source *lc_source_open_nifti(const char *path, lc_Err *err)
{
  lc_Source *src = NULL;
  if (lc_file_size(path) < 0) {
    lc_fail(err, LC_E_IO, "%s: cannot open: no such file", path);
    return NULL;
  }
  nifti_set_debug_level(0);
  nifti_image *nim = nifti_image_read(path, 0);
  if (!nim) {
    lc_fail(err, LC_E_FORMAT, "%s: not a readable NIfTI-1 file (bad or truncated header)", path);
    return NULL;
  }
  lc_SourceInfo info = {.value_scale = 1.0};
  snprintf(info.name, sizeof info.name, "%s", path);
  snprintf(info.format, sizeof info.format, "nifti");
  if (nim->ndim < 3 || nim->nt > 1 || nim->nu > 1 || nim->nv > 1 || nim->nw > 1) {
    lc_fail(err, LC_E_UNSUPPORTED, "%s: NIfTI image has %d dimensions; lodcast reads 3D scalar "
            "volumes", path, nim->ndim);
    goto done;
  }
  if (nifti_voxel_type(nim->datatype, &info.type) != 0) {
    lc_fail(err, LC_E_UNSUPPORTED, "%s: NIfTI datatype %d (%s) is not one of u8 i8 u16 i16 u32 "
            "i32 f32", path, nim->datatype, nifti_datatype_string(nim->datatype));
    goto done;
  }
  uint64_t dims[3] = {(uint64_t)(nim->nx > 0 ? nim->nx : 0), (uint64_t)(nim->ny > 0 ? nim->ny : 0),
                      (uint64_t)(nim->nz > 0 ? nim->nz : 0)}, voxels;
  if (lc_check_dims(path, dims, err) != LC_OK) goto done;
  lc_mul3_checked(dims[0], dims[1], dims[2], LC_MAX_VOXELS, &voxels);
  const float pixdim[3] = {nim->dx, nim->dy, nim->dz};
  for (int a = 0; a < 3; a++) {
    info.dims[a] = (uint32_t)dims[a];
    info.spacing[a] = pixdim[a] > 0 && isfinite(pixdim[a]) ? fabs(pixdim[a]) : 1.0;
  }
  if (read_orientation(path, nim, &info, err) != LC_OK) goto done;
  /* NIfTI-1: a slope of 0 means no scaling. */
  if (nim->scl_slope != 0 && isfinite(nim->scl_slope) && isfinite(nim->scl_inter)) {
    info.value_scale = nim->scl_slope;
    info.value_offset = nim->scl_inter;
  }
  if (nim->iname_offset < 0) {
    lc_fail(err, LC_E_FORMAT, "%s: negative vox_offset", path);
    goto done;
  }
  lc_StreamPart part = {.bytes = voxels * lc_voxel_size(info.type)};
  snprintf(part.path, sizeof part.path, "%s", nim->iname);
  if (has_suffix(nim->iname, ".gz")) {
    part.encoding = LC_ENC_DEFLATE;
    part.decoded_skip = (uint64_t)nim->iname_offset;
  } else {
    part.encoding = LC_ENC_RAW;
    part.file_offset = (uint64_t)nim->iname_offset;
  }
  src = lc_source_from_stream(&info, &part, 1, nim->byteorder == NIFTI_BIG_ENDIAN, 0, err);
done:
  nifti_image_free(nim);
  return src;
}
