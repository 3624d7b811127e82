/* Voxel types of input volumes and of the brick file, and the limits on a
   volume's size that every header (input or brick file) is checked against. */
#ifndef LC_VOXEL_H
#define LC_VOXEL_H

#include <stddef.h>
#include <stdint.h>

#include "lodcast.h"



/* Value of voxel i of an array of type t in host byte order, as a double. */
double lc_voxel_get(const void *data, lc_VoxelType t, size_t i);

/* Reverses the byte order of n voxels of size elem in place. */
void lc_swap_bytes(void *data, size_t elem, size_t n);

/* 1 when this host is big-endian. */
int lc_host_big_endian(void);

/* a*b*c with overflow checking: 0 on success, -1 if the product exceeds limit. */
int lc_mul3_checked(uint64_t a, uint64_t b, uint64_t c, uint64_t limit, uint64_t *out);

/* Validates dims (each in 1..LC_MAX_AXIS, product within LC_MAX_VOXELS): LC_OK,
   or LC_E_RANGE with err naming path, the axis or the product. */
int lc_check_dims(const char *path, const uint64_t dims[3], lc_Err *err);

#endif
