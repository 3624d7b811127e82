#include "voxel.h"

#include <string.h>

static const struct { lc_VoxelType type; const char *name; size_t size; } voxel_types[] = {
  {LC_U8, "u8", 1}, {LC_I8, "i8", 1}, {LC_U16, "u16", 2}, {LC_I16, "i16", 2},
  {LC_U32, "u32", 4}, {LC_I32, "i32", 4}, {LC_F32, "f32", 4},
};
enum { VOXEL_TYPE_COUNT = sizeof voxel_types / sizeof voxel_types[0] };

size_t lc_voxel_size(lc_VoxelType t)
{
  for (int i = 0; i < VOXEL_TYPE_COUNT; i++)
    if (voxel_types[i].type == t) return voxel_types[i].size;
  return 0;
}

const char *lc_voxel_name(lc_VoxelType t)
{
  for (int i = 0; i < VOXEL_TYPE_COUNT; i++)
    if (voxel_types[i].type == t) return voxel_types[i].name;
  return "?";
}

int lc_voxel_parse(const char *name, lc_VoxelType *t)
{
  for (int i = 0; i < VOXEL_TYPE_COUNT; i++)
    if (strcmp(voxel_types[i].name, name) == 0) {
      *t = voxel_types[i].type;
      return 0;
    }
  return -1;
}

double lc_voxel_get(const void *data, lc_VoxelType t, size_t i)
{
  switch (t) {
  case LC_U8: return ((const uint8_t *)data)[i];
  case LC_I8: return ((const int8_t *)data)[i];
  case LC_U16: return ((const uint16_t *)data)[i];
  case LC_I16: return ((const int16_t *)data)[i];
  case LC_U32: return ((const uint32_t *)data)[i];
  case LC_I32: return ((const int32_t *)data)[i];
  case LC_F32: return ((const float *)data)[i];
  }
  return 0.0;
}

void lc_swap_bytes(void *data, size_t elem, size_t n)
{
  uint8_t *p = data;
  if (elem < 2) return;
  for (size_t i = 0; i < n; i++, p += elem)
    for (size_t a = 0, b = elem - 1; a < b; a++, b--) {
      uint8_t tmp = p[a];
      p[a] = p[b];
      p[b] = tmp;
    }
}

int lc_host_big_endian(void)
{
  const uint16_t probe = 1;
  return *(const uint8_t *)&probe == 0;
}

int lc_mul3_checked(uint64_t a, uint64_t b, uint64_t c, uint64_t limit, uint64_t *out)
{
  if (a == 0 || b == 0 || c == 0) {
    *out = 0;
    return 0;
  }
  if (a > limit / b) return -1;
  uint64_t ab = a * b;
  if (ab > limit / c) return -1;
  *out = ab * c;
  return 0;
}

int lc_check_dims(const char *path, const uint64_t dims[3], lc_Err *err)
{
  for (int a = 0; a < 3; a++)
    if (dims[a] == 0 || dims[a] > LC_MAX_AXIS)
      return lc_fail(err, LC_E_RANGE, "%s: dimension %c = %llu is outside 1..%u", path, "xyz"[a],
                     (unsigned long long)dims[a], LC_MAX_AXIS);
  uint64_t n;
  if (lc_mul3_checked(dims[0], dims[1], dims[2], LC_MAX_VOXELS, &n) != 0)
    return lc_fail(err, LC_E_RANGE, "%s: %llu x %llu x %llu voxels exceed the limit of %llu", path,
                   (unsigned long long)dims[0], (unsigned long long)dims[1],
                   (unsigned long long)dims[2], (unsigned long long)LC_MAX_VOXELS);
  return LC_OK;
}
