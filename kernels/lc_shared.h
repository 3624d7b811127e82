/* Structs shared by the host (C11) and the OpenCL kernels: fixed-width scalars
   and float arrays only, explicit padding, no bool/size_t/pointers/float3.
   The host checks the layout with _Static_assert (src/raycast.c). */
#ifndef LC_SHARED_H
#define LC_SHARED_H

#ifdef __OPENCL_VERSION__
typedef uint lc_u32;
typedef float lc_f32;
#else
#include <stdint.h>
typedef uint32_t lc_u32;
typedef float lc_f32;
#endif

#define LC_SAMPLING_NB 0u
#define LC_SAMPLING_II 1u

/* Everything one frame's kernel needs besides the buffers. The rays are set
   up in L0 voxel units, where the volume is [0, dims]; the ray parameter t
   counts world units (voxel units times spacing) along the ray. */
typedef struct lc_FrameParams {
  lc_f32 start[4];        /* where rays start (below), voxel units */
  lc_f32 forward[4];      /* f, a world unit vector in voxel units */
  lc_f32 right[4];        /* r, likewise */
  lc_f32 up[4];           /* u, likewise */
  lc_f32 normal[4];       /* forward made a unit vector in voxel units */
  lc_f32 background[4];   /* RGB; w unused */
  lc_f32 tan_half_fov;    /* perspective: tan(fov / 2) */
  lc_f32 half_height;     /* orthographic: h / 2 */
  lc_f32 aspect;          /* width / height */
  lc_f32 step_world;      /* sample spacing along the ray, world units */
  lc_f32 ert;             /* early ray termination threshold on opacity */
  lc_f32 value_scale;     /* normalised value = stored * value_scale + value_bias */
  lc_f32 value_bias;
  lc_f32 start_dist;      /* 0: rays start at the eye (perspective) or on the view plane through it
                             (orthographic), start being the eye. > 0: the eye is further than R
                             from the volume's centre along normal (R: the volume's half diagonal
                             and a voxel); start is where the line through the eye along normal
                             crosses the plane R before the centre, normal to it, each ray starts
                             where it crosses that plane, and start_dist is the eye's distance to
                             it. So positions keep the volume's own precision however far the eye */
  lc_u32 dims[4];         /* volume voxels per axis; w unused */
  lc_u32 grid[4];         /* blocks per axis; w unused */
  lc_u32 width, height;
  lc_u32 block;           /* B */
  lc_u32 ortho;
  lc_u32 sampling;        /* LC_SAMPLING_NB or LC_SAMPLING_II */
  lc_u32 tf_size;
  lc_u32 shortcuts;       /* 0: every II sample weighs all 8 blocks (the general path that the
                             shortcuts must agree with; tests only) */
  lc_u32 adaptive;        /* steps of 2^level base steps in coarse blocks (thesis eq. 3.26-3.27) */
  lc_u32 max_samples;     /* per ray (LC_MAX_SAMPLES_PER_RAY) */
  lc_u32 pad1[3];
} lc_FrameParams;

/* Where one block's selected level lives in the atlas. */
typedef struct lc_BrickRef {
  lc_u32 offset;          /* first voxel in the atlas (culled blocks keep their coarsest level) */
  lc_u32 level;           /* bits 0-7: the LOD level, (B >> level)^3 voxels, x fastest; bits 8-15:
                             the level whose half voxel II's weights take for the block (the same
                             level, but 0 for a culled block's stand-in, so that it blends like a
                             block at L0 and never widens a neighbour's margin) */
  lc_u32 margin_levels;   /* per axis a (bits 8a..8a+7) a level l: II weighs this block alone
                             where, along every axis, the sample is at least half a voxel of
                             level l (2^l / 2B of the block) inside it (src/resident.c) */
  lc_u32 uniform;         /* 1 when this block and its 26 neighbours share one level, where II
                             is plain trilinear on that level */
} lc_BrickRef;

#define LC_REF_LEVEL(level) ((level) & 0xffu)
#define LC_REF_BLEND_LEVEL(level) (((level) >> 8) & 0xffu)

/* Empty-space skipping works on cells: each block is cut in half along every
   axis, cell c = cx + 2 cy + 4 cz (0 for the lower half along that axis). Per
   block the kernel gets a mask: bit c set when no sample in cell c can see
   anything (src/raycast.c); 0xff skips the whole block. */
#define LC_CELLS 8u

#endif
