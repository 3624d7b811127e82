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
  lc_u32 tf_size;         /* entries per TF table (the pre-integrated build, -DLC_PREINT: per axis of
                             its n x n tables) */
  lc_u32 shortcuts;       /* 0: every II sample weighs all 8 blocks (the general path that the
                             shortcuts must agree with; tests only) */
  lc_u32 adaptive;        /* steps of 2^level base steps in coarse blocks (thesis eq. 3.26-3.27) */
  lc_u32 max_samples;     /* per ray (LC_MAX_SAMPLES_PER_RAY) */
  lc_u32 jitter;          /* 1: sample k at t_entry + (k + lc_jitter_phase(x, y)) step, not k + 1/2 */
  /* What only the gradient build (-DLC_GRADIENTS) reads: */
  lc_u32 lighting;        /* Blinn-Phong by a headlight (lc_Shading in src/lodcast.h) */
  lc_u32 gradient_opacity; /* opacity times a linear ramp of |gradient| from gradient_range[0] to [1] */
  lc_f32 grad_to_world[12]; /* G's rows, each padded to 4: an index-space gradient (per L0 voxel) to a
                              world one (per world unit); lc_gradient_to_world */
  lc_f32 shading[4];      /* ambient, diffuse, specular, shininess */
  lc_f32 gradient_range[2]; /* data units per world unit */
  lc_f32 data_scale;      /* data (input) units per stored unit */
  lc_f32 step_voxels;     /* the base step in voxels of the smallest spacing (opacity's exponent) */
  lc_f32 visible_lo[4];   /* the box (L0 voxels; w unused) around every block not skipped whole (all
                             ones in the skip masks): outside it a ray has nothing to sample, so its
                             walk starts and ends there. lo = hi: every block is skipped */
  lc_f32 visible_hi[4];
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
  lc_u32 group_blend[8];  /* per octant o of the block (o = ox + 2 oy + 4 oz, 1 for the upper half
                             along an axis): the blend levels (bits 8-15 of level) of the 2x2x2
                             blocks II weighs there, around the block corner nearest the sample,
                             block m (numbered as in ii_sample) in bits 4m..4m+3; a neighbour
                             outside the volume is the block II clamps it to. One read in place
                             of eight for II's weights. */
} lc_BrickRef;

#define LC_REF_LEVEL(level) ((level) & 0xffu)
#define LC_REF_BLEND_LEVEL(level) (((level) >> 8) & 0xffu)

/* Empty-space skipping works on cells: each block is cut into LC_CELL_AXIS
   slabs along every axis, cell c = cx + 4 cy + 16 cz (cx = 0 for the lowest
   slab along x). Per block the kernel gets a 64-bit mask: bit c set when no
   sample in cell c can see anything (src/raycast.c); all ones skips the whole
   block. With cells of a quarter block (4^3 voxels in blocks of 16) the
   frames of make bench-peers at L0 take 0.52x (CT chest) and 0.54x (bonsai)
   the samples they took with halves. Pre-integrated frames use whole blocks
   only (src/raycast.c). */
#define LC_CELL_AXIS 4u
#define LC_CELLS (LC_CELL_AXIS * LC_CELL_AXIS * LC_CELL_AXIS)

/* NB and II frames without gradients on a CPU device: LC_PACKET rays of a row per
   work item (raycast_packet, built with -DLC_PACKET=LC_PACKET_CPU), so that a
   packet's lanes fill the SIMD registers; 1 elsewhere (raycast, one ray per
   work item). */
#define LC_PACKET_CPU 16

/* Gradients: central differences one L0 voxel apart along each index axis,
   each value reconstructed as the samples are (NB or II). Below this length
   (stored units per L0 voxel) a gradient counts as zero: such a sample is lit
   as if it faced the light, without the specular highlight. */
#define LC_ZERO_GRADIENT 1e-3f

/* Jitter: pixel (x, y)'s first-sample phase in [0, 1), a fixed hash of its
   coordinates (Wellons' lowbias32), in steps of 2^-24 so that the kernel's
   float and the reference's double hold the same number. */
static inline lc_f32 lc_jitter_phase(lc_u32 x, lc_u32 y)
{
  lc_u32 h = x * 0x9e3779b1u ^ (y + 0x632be5abu) * 0x85ebca77u;
  h ^= h >> 16;
  h *= 0x7feb352du;
  h ^= h >> 15;
  h *= 0x846ca68bu;
  h ^= h >> 16;
  return (lc_f32)(h >> 8) * (1.0f / 16777216.0f);
}

#endif
