#line 2 "raycast.cl"
/* Ray casting through the packed brick atlas (lc_shared.h is prepended by the
   host). Built with -DLC_ATLAS_T=uchar or ushort, and with -DLC_GRADIENTS for
   the variant that lights samples and weighs their opacity by the gradient
   (built only when a frame asks for either, so unshaded frames run the plain
   loop), and with -DLC_PREINT for pre-integrated TF tables (tf then holds
   n x n segment tables, n = fp->tf_size). raycast casts one ray per work item; with -DLC_PACKET=P (P = 2, 4, 8
   or 16, and -DLC_PACKET_ROWS) the build also holds raycast_packet, NB or II
   without gradients for CPUs: one work item per tile of P rays, marched on
   vectors of P lanes. Both share the ray set-up, the walk through the cells
   between runs of samples and the pixel colour. */

/* For helpers whose arguments would go through memory if called out of line:
   the packet kernel's per-sample vectors, a ray's walk. */
#define LC_INLINE inline __attribute__((always_inline))

/* Trilinear fetch inside one brick of n^3 voxels at `base`; q is the position in
   the brick's own voxel units less half a voxel (voxel i's centre at q = i),
   clamped into [0, n - 1] per axis: NB sampling (thesis eq. 3.9-3.10). */
static float brick_fetch(global const LC_ATLAS_T *atlas, uint base, int n, float3 q)
{
  if (n == 1) return (float)atlas[base];
  q = clamp(q, 0.0f, (float)(n - 1));
  int3 i0 = min(convert_int3(q), (int3)(n - 2));
  float3 t = q - convert_float3(i0);
  uint row = (uint)n, slice = (uint)(n * n);
  uint p = base + (uint)i0.x + row * (uint)i0.y + slice * (uint)i0.z;
  float c000 = atlas[p], c100 = atlas[p + 1], c010 = atlas[p + row], c110 = atlas[p + row + 1];
  float c001 = atlas[p + slice], c101 = atlas[p + slice + 1];
  float c011 = atlas[p + slice + row], c111 = atlas[p + slice + row + 1];
  float c00 = mix(c000, c100, t.x), c10 = mix(c010, c110, t.x);
  float c01 = mix(c001, c101, t.x), c11 = mix(c011, c111, t.x);
  return mix(mix(c00, c10, t.y), mix(c01, c11, t.y), t.z);
}

/* A ray's samples in a brick's coordinates (brick_fetch's q): sample k is
   at first + k step. Block b, level l; the ray's sample k at p_first + k
   p_step (L0 voxels). Every NB sample is taken this way, whichever path asks
   for it, so the shortcuts and the general path fetch the same values. */
typedef struct BrickRay {
  float3 first, step;
} BrickRay;

static BrickRay brick_ray(constant lc_FrameParams *fp, int3 b, uint level, float3 p_first, float3 p_step)
{
  float inv_scale = as_float((127u - level) << 23); /* 2^-level, exactly, with no division */
  BrickRay r = {(p_first - convert_float3(b * (int)fp->block)) * inv_scale - 0.5f, p_step * inv_scale};
  return r;
}

/* Block b's entry in the row-major block table. */
static uint block_index(constant lc_FrameParams *fp, int3 b)
{
  return (uint)b.x + fp->grid[0] * ((uint)b.y + fp->grid[1] * (uint)b.z);
}

/* NB sample of block b (grid coordinates, table entry ref) at the ray's sample k. */
static float block_sample(global const LC_ATLAS_T *atlas, constant lc_FrameParams *fp, int3 b, lc_BrickRef ref,
                          float3 p_first, float3 p_step, float k)
{
  uint level = LC_REF_LEVEL(ref.level);
  BrickRay r = brick_ray(fp, b, level, p_first, p_step);
  return brick_fetch(atlas, ref.offset, (int)(fp->block >> level), r.first + k * r.step);
}

/* e_ij for the face between lower block i and upper block j (thesis eq. 3.11-3.25). */
static float edge_weight(float rho, float delta_i, float delta_j)
{
  return clamp((rho + delta_i) / (delta_i + delta_j), 0.0f, 1.0f);
}

/* The block a ray is in, with what sampling it needs; what stays the same
   for its samples is worked out once here. */
typedef struct BlockView {
  BrickRay ray;       /* the ray in the block's brick */
  float3 fast_lo;     /* II: inside [fast_lo, fast_hi] (L0 voxels) its own NB sample is exact */
  float3 fast_hi;
  float3 lo;          /* the block's lowest corner (L0 voxels) */
  uint offset;
  int n;              /* brick edge */
  int uniform;        /* the 26 neighbours share this block's level */
  uint level;
} BlockView;

/* Block `own` with table entry ref, for the ray whose sample k lies at
   p_first + k p_step (L0 voxels). */
static BlockView block_view(constant lc_FrameParams *fp, lc_BrickRef ref, int3 own, float3 p_first, float3 p_step)
{
  BlockView v;
  float B = (float)fp->block;
  float3 origin = convert_float3(own) * B;
  v.level = LC_REF_LEVEL(ref.level);
  v.ray = brick_ray(fp, own, v.level, p_first, p_step);
  /* Half a voxel of level l is 2^(l-1) L0 voxels. */
  uint3 l = (uint3)(ref.margin_levels, ref.margin_levels >> 8, ref.margin_levels >> 16) & 0xffu;
  float3 margin = convert_float3((uint3)(1u) << l) * 0.5f;
  v.fast_lo = origin + margin;
  v.fast_hi = origin + B - margin;
  v.lo = origin;
  v.offset = ref.offset;
  v.n = (int)(fp->block >> v.level);
  v.uniform = ref.uniform;
  return v;
}

/* Trilinear on one level across block faces (what II reduces to where all
   blocks around share that level): the 8 voxels may lie in different bricks.
   Positions clamp to the grid's cells; edge bricks repeat their last real cell. */
static float cross_block_trilinear(global const LC_ATLAS_T *atlas, global const lc_BrickRef *bricks,
                                   constant lc_FrameParams *fp, uint level, float3 p)
{
  int n = (int)(fp->block >> level);
  int3 cells = (int3)((int)fp->grid[0], (int)fp->grid[1], (int)fp->grid[2]) * n;
  float3 q = clamp(p * (1.0f / (float)(1u << level)) - 0.5f, (float3)(0.0f), convert_float3(cells - 1));
  int3 i0 = min(convert_int3(q), max(cells - 2, (int3)(0)));
  float3 t = q - convert_float3(i0);
  float c[8];
  int shift = 31 - clz(n); /* n is a power of two: shifts, not divisions */
  for (int k = 0; k < 8; k++) {
    int3 v = min(i0 + (int3)(k & 1, (k >> 1) & 1, k >> 2), cells - 1);
    int3 b = v >> shift, l = v & (n - 1);
    uint offset = bricks[(uint)b.x + fp->grid[0] * ((uint)b.y + fp->grid[1] * (uint)b.z)].offset;
    c[k] = atlas[offset + (uint)(l.x + n * (l.y + n * l.z))];
  }
  float c00 = mix(c[0], c[1], t.x), c10 = mix(c[2], c[3], t.x);
  float c01 = mix(c[4], c[5], t.x), c11 = mix(c[6], c[7], t.x);
  return mix(mix(c00, c10, t.y), mix(c01, c11, t.y), t.z);
}

/* II sampling: Maximum Distance weights over the 2x2x2 blocks sharing the block
   corner nearest to p; missing neighbours outside the volume are clamped.
   Inside the block's margins every weight but its own is 0, and its own NB
   sample is the answer; where the neighbourhood shares one level, trilinear
   on that level is. *blended counts the samples that weighed all 8. */
static float ii_sample(global const LC_ATLAS_T *atlas, global const lc_BrickRef *bricks,
                       constant lc_FrameParams *fp, const BlockView *v, float3 p_first, float3 p_step, float k,
                       uint *blended)
{
  float B = (float)fp->block;
  float3 p = p_first + k * p_step;
  if (fp->shortcuts && all(p >= v->fast_lo) && all(p <= v->fast_hi))
    return brick_fetch(atlas, v->offset, v->n, v->ray.first + k * v->ray.step);
  if (fp->shortcuts && v->uniform) return cross_block_trilinear(atlas, bricks, fp, v->level, p);
  (*blended)++;

  int3 gmax = (int3)((int)fp->grid[0] - 1, (int)fp->grid[1] - 1, (int)fp->grid[2] - 1);
  int3 corner = convert_int3(floor(p / B + 0.5f)), own = convert_int3(v->lo / B);
  float3 rho = (p - convert_float3(corner) * B) / B;
  /* the corner is own's or the next one along each axis: which, is the octant */
  uint octant = (uint)(corner.x > own.x) | (uint)(corner.y > own.y) << 1 | (uint)(corner.z > own.z) << 2;
  uint group = bricks[block_index(fp, own)].group_blend[octant];
  int3 b[8];
  lc_BrickRef ref[8];
  float delta[8];
  for (int m = 0; m < 8; m++) {
    b[m] = clamp(corner - 1 + (int3)(m & 1, (m >> 1) & 1, m >> 2), (int3)(0), gmax);
    ref[m] = bricks[(uint)b[m].x + fp->grid[0] * ((uint)b[m].y + fp->grid[1] * (uint)b[m].z)];
    delta[m] = 0.5f / (float)(fp->block >> (group >> (4 * m) & 15u));
  }
  /* Blocks numbered by bits (x, y, z): thesis block m is index m - 1 here. */
  float e12 = edge_weight(rho.x, delta[0], delta[1]), e34 = edge_weight(rho.x, delta[2], delta[3]);
  float e56 = edge_weight(rho.x, delta[4], delta[5]), e78 = edge_weight(rho.x, delta[6], delta[7]);
  float e13 = edge_weight(rho.y, delta[0], delta[2]), e24 = edge_weight(rho.y, delta[1], delta[3]);
  float e57 = edge_weight(rho.y, delta[4], delta[6]), e68 = edge_weight(rho.y, delta[5], delta[7]);
  float e15 = edge_weight(rho.z, delta[0], delta[4]), e26 = edge_weight(rho.z, delta[1], delta[5]);
  float e37 = edge_weight(rho.z, delta[2], delta[6]), e48 = edge_weight(rho.z, delta[3], delta[7]);
  float w[8];
  w[0] = (1 - e12) * (1 - e13) * (1 - e15);
  w[1] = e12 * (1 - e24) * (1 - e26);
  w[2] = (1 - e34) * e13 * (1 - e37);
  w[3] = e34 * e24 * (1 - e48);
  w[4] = (1 - e56) * (1 - e57) * e15;
  w[5] = e56 * (1 - e68) * e26;
  w[6] = (1 - e78) * e57 * e37;
  w[7] = e78 * e68 * e48;
  /* A block of weight 0 adds exactly nothing, so only the others are sampled
     (near one face that is two of the eight); the general path samples all. */
  float sum = 0.0f, wsum = 0.0f;
  for (int m = 0; m < 8; m++)
    if (w[m] > 0.0f || !fp->shortcuts) {
      sum += w[m] * block_sample(atlas, fp, b[m], ref[m], p_first, p_step, k);
      wsum += w[m];
    }
  return wsum > 0.0f ? sum / wsum : block_sample(atlas, fp, b[0], ref[0], p_first, p_step, k);
}

#ifdef LC_GRADIENTS
/* The reconstructed value at q (L0 voxels), for a gradient: with v the block of
   the sample q is next to and bq q's position in v's brick. II weighs blocks
   as ii_sample does for any point (its shortcuts apply where q allows them);
   NB takes the block that holds q, as a sample there would. */
static float value_at(global const LC_ATLAS_T *atlas, global const lc_BrickRef *bricks, constant lc_FrameParams *fp,
                      const BlockView *v, float3 q, float3 bq)
{
  if (fp->sampling == LC_SAMPLING_II) {
    BlockView w = *v;
    w.ray.first = bq;
    w.ray.step = (float3)(0.0f);
    uint unused = 0;
    return ii_sample(atlas, bricks, fp, &w, q, (float3)(0.0f), 0.0f, &unused);
  }
  float B = (float)fp->block;
  if (all(q >= v->lo) && all(q < v->lo + B)) return brick_fetch(atlas, v->offset, v->n, bq);
  int3 gmax = (int3)((int)fp->grid[0] - 1, (int)fp->grid[1] - 1, (int)fp->grid[2] - 1);
  int3 b = clamp(convert_int3(floor(q * (1.0f / B))), (int3)(0), gmax);
  lc_BrickRef ref = bricks[(uint)b.x + fp->grid[0] * ((uint)b.y + fp->grid[1] * (uint)b.z)];
  uint level = LC_REF_LEVEL(ref.level);
  BrickRay r = brick_ray(fp, b, level, q, (float3)(0.0f));
  return brick_fetch(atlas, ref.offset, (int)(fp->block >> level), r.first);
}

/* The stored value's gradient at p (L0 voxels), bp its position in v's brick:
   central differences one L0 voxel apart per axis (lc_shared.h), stored units
   per L0 voxel. */
static float3 gradient_at(global const LC_ATLAS_T *atlas, global const lc_BrickRef *bricks,
                          constant lc_FrameParams *fp, const BlockView *v, float3 p, float3 bp)
{
  float h = 1.0f / (float)(1u << v->level); /* one L0 voxel in the brick's voxels */
  float3 ex = (float3)(1.0f, 0.0f, 0.0f), ey = (float3)(0.0f, 1.0f, 0.0f), ez = (float3)(0.0f, 0.0f, 1.0f);
  return 0.5f * (float3)(value_at(atlas, bricks, fp, v, p + ex, bp + h * ex) - value_at(atlas, bricks, fp, v, p - ex, bp - h * ex),
                         value_at(atlas, bricks, fp, v, p + ey, bp + h * ey) - value_at(atlas, bricks, fp, v, p - ey, bp - h * ey),
                         value_at(atlas, bricks, fp, v, p + ez, bp + h * ez) - value_at(atlas, bricks, fp, v, p - ez, bp - h * ez));
}

/* Sample colour c (straight, opacity corrected for a step of `steps` voxels)
   under gradient g (index space) for a ray along pd: the opacity ramp on |G g|
   (the uncorrected opacity is scaled, then corrected again: what the reference
   does), then Blinn-Phong by a light at the eye: the half vector is the view
   direction, so with n.v = |g.pd| / |G g| (pd is the unit world direction in
   index space, so g.pd is the world dot product) the colour is
   c (ambient + diffuse n.v) + specular (n.v)^shininess, two-sided, at most 1. */
static float4 shade(constant lc_FrameParams *fp, float4 c, float3 g, float3 pd, float steps)
{
  float3 gw = (float3)(dot(vload3(0, fp->grad_to_world), g), dot(vload3(0, fp->grad_to_world + 4), g),
                       dot(vload3(0, fp->grad_to_world + 8), g));
  float len = length(gw);
  if (fp->gradient_opacity) {
    float lo = fp->gradient_range[0], hi = fp->gradient_range[1], m = len * fp->data_scale;
    m = hi > lo ? clamp((m - lo) / (hi - lo), 0.0f, 1.0f) : (m >= lo ? 1.0f : 0.0f);
    float clear = c.w < 1.0f ? pow(1.0f - c.w, 1.0f / steps) : 0.0f; /* 1 - the opacity per voxel */
    c.w = 1.0f - pow(1.0f - m * (1.0f - clear), steps);
  }
  if (fp->lighting) {
    int lit = dot(g, g) >= LC_ZERO_GRADIENT * LC_ZERO_GRADIENT;
    float ndv = lit ? fmin(fabs(dot(g, pd)) / len, 1.0f) : 1.0f;
    float spec = lit ? fp->shading[2] * pow(ndv, fp->shading[3]) : 0.0f;
    c.xyz = fmin(c.xyz * (fp->shading[0] + fp->shading[1] * ndv) + spec, 1.0f);
  }
  return c;
}
#endif

/* Ray parameters where the ray po + t pd (voxel space; inv_pd = 1 / pd) leaves
   the box [lo, hi] through the face across each axis (infinite along an axis
   the ray runs parallel to). */
static float3 face_exits(float3 po, float3 pd, float3 inv_pd, float3 lo, float3 hi)
{
  float3 face = select(lo, hi, isgreater(pd, (float3)(0.0f)));
  return select((face - po) * inv_pd, (float3)(INFINITY), isequal(pd, (float3)(0.0f)));
}

/* Where the ray leaves the box [lo, hi]. */
static float box_exit(float3 po, float3 pd, float3 inv_pd, float3 lo, float3 hi)
{
  float3 t = face_exits(po, pd, inv_pd, lo, hi);
  return fmin(t.x, fmin(t.y, t.z));
}

/* Entry and exit of the ray o + t d with the box [box_lo, box_hi], t >= 0; 0
   when it misses. Axis-parallel components are handled without dividing by zero. */
static int ray_box(float3 o, float3 d, float3 box_lo, float3 box_hi, float *t0, float *t1)
{
  float lo = 0.0f, hi = INFINITY;
  float oa[3] = {o.x, o.y, o.z}, da[3] = {d.x, d.y, d.z};
  float la[3] = {box_lo.x, box_lo.y, box_lo.z}, ha[3] = {box_hi.x, box_hi.y, box_hi.z};
  for (int a = 0; a < 3; a++) {
    if (fabs(da[a]) < 1e-12f) {
      if (oa[a] < la[a] || oa[a] > ha[a]) return 0;
      continue;
    }
    float inv = 1.0f / da[a];
    float ta = (la[a] - oa[a]) * inv, tb = (ha[a] - oa[a]) * inv;
    lo = fmax(lo, fmin(ta, tb));
    hi = fmin(hi, fmax(ta, tb));
  }
  *t0 = lo;
  *t1 = hi;
  return hi > lo;
}

static float4 tf_lookup(global const float4 *tf, uint size, float v)
{
  float x = clamp(v, 0.0f, 1.0f) * (float)(size - 1);
  uint i = min((uint)x, size - 2);
  return mix(tf[i], tf[i + 1], x - (float)i);
}

#ifdef LC_PREINT
/* The segment from value `front` to value `back` in an n x n pre-integrated
   table (entry [back * n + front]: associated colour, opacity), bilinear on
   the associated colour as Engel et al. do; returned straight. */
static float4 tf_lookup_segment(global const float4 *tf, uint n, float front, float back)
{
  float2 x = clamp((float2)(front, back), 0.0f, 1.0f) * (float)(n - 1);
  uint2 i = min(convert_uint2(x), (uint2)(n - 2));
  float2 t = x - convert_float2(i);
  uint p = i.y * n + i.x;
  float4 c = mix(mix(tf[p], tf[p + 1], t.x), mix(tf[p + n], tf[p + n + 1], t.x), t.y);
  return (float4)(c.w > 0.0f ? c.xyz / c.w : (float3)(0.0f), c.w);
}

/* The block the ray's sample k lies in, wherever that is. */
static BlockView sample_view(constant lc_FrameParams *fp, global const lc_BrickRef *bricks, float3 p_first,
                             float3 p_step, float k)
{
  int3 gmax = (int3)((int)fp->grid[0] - 1, (int)fp->grid[1] - 1, (int)fp->grid[2] - 1);
  int3 own = clamp(convert_int3((p_first + k * p_step) * (1.0f / (float)fp->block)), (int3)(0), gmax);
  return block_view(fp, bricks[block_index(fp, own)], own, p_first, p_step);
}

/* The stored value of the ray's sample k in its block v, as the march takes it. */
static float sample_value(global const LC_ATLAS_T *atlas, global const lc_BrickRef *bricks,
                          constant lc_FrameParams *fp, const BlockView *v, float3 p_first, float3 p_step, float k)
{
  if (fp->sampling != LC_SAMPLING_II) return brick_fetch(atlas, v->offset, v->n, v->ray.first + k * v->ray.step);
  uint unused = 0;
  return ii_sample(atlas, bricks, fp, v, p_first, p_step, k, &unused);
}
#endif

/* The first k whose sample t0 + (k + phase) step is at or past t (inv_step =
   1 / step). */
static uint first_sample_past(float t, float t0, float inv_step, float phase)
{
  float x = (t - t0) * inv_step - phase;
  if (x <= 0.0f) return 0u;
  uint n = (uint)x; /* ceil by truncation: PoCL's ceil and floor are calls, not an instruction */
  return (float)n < x ? n + 1u : n;
}

/* Adaptive sampling (thesis eq. 3.26-3.27): in a block of level l the next
   sample is 2^l base steps on (eta = step * B / (B >> l)), but never more than
   one base step past the block's exit, so the step halves near it; samples stay
   on the base grid. tf holds one table per step 2^j base steps, each with the
   opacity corrected for its length: alpha' = 1 - (1 - alpha)^(2^j). */
static uint adaptive_shift(uint level, float k_exit, uint k)
{
  float room = k_exit - (float)k + 1.0f; /* base steps to the block's exit, and one */
  /* the largest j <= level with 2^j <= room: room's binary exponent, where room >= 1 */
  return room >= 1.0f ? min(level, (uint)((as_int(room) >> 23) - 127)) : 0u;
}

/* A pixel's ray po + t pd in voxel units, t in world units (lc_shared.h),
   entering the box at t0 and leaving at t1: sample k lies at
   t0 + (k + phase) step, phase 1/2 or the pixel's jitter, at p_first + k p_step.
   Its walk runs from t_start (where sample k_start is the first past) to t_end:
   the part of [t0, t1] in fp's visible box, a step wider each way (so that
   rounding never cuts a block off; past it every block is skipped), and empty
   when the ray misses that box. The runs' ends and adaptive steps still take
   t1, so the samples are those of the whole box. */
typedef struct PixelRay {
  float3 po, pd, inv_pd, p_first, p_step;
  float t0, t1, phase, inv_step; /* inv_step: 1 / step, which next_run would divide for at every run */
  float t_start, t_end;
  uint k_start;
} PixelRay;

/* Sets up pixel (x, y)'s ray; returns whether it crosses the volume's box. */
static uint pixel_ray(constant lc_FrameParams *fp, uint x, uint y, PixelRay *r)
{
  float sx = 2.0f * ((float)x + 0.5f) / (float)fp->width - 1.0f;
  float sy = 1.0f - 2.0f * ((float)y + 0.5f) / (float)fp->height;
  float3 f = vload3(0, fp->forward), n = vload3(0, fp->normal);
  float a = sx * fp->aspect * (fp->ortho ? fp->half_height : fp->tan_half_fov);
  float b = sy * (fp->ortho ? fp->half_height : fp->tan_half_fov);
  float3 lateral = a * vload3(0, fp->right) + b * vload3(0, fp->up);
  float3 pd = fp->ortho ? f : (f + lateral) * rsqrt(1.0f + a * a + b * b), po = vload3(0, fp->start);
  if (fp->start_dist > 0.0f) { /* from the eye to the plane: along the axis, and aside */
    float reach = fp->ortho ? 1.0f : fp->start_dist / dot(f + lateral, n);
    po += reach * (lateral - dot(lateral, n) * n);
  } else if (fp->ortho) {
    po += lateral;
  }
  r->po = po;
  r->pd = pd;
  r->inv_pd = 1.0f / pd; /* infinite along an axis pd runs parallel to: face_exits tests pd itself */
  r->t0 = r->t1 = 0.0f;
  uint in_volume = ray_box(po, pd, (float3)(0.0f), convert_float3(vload3(0, fp->dims)), &r->t0, &r->t1);
  r->phase = fp->jitter ? lc_jitter_phase(x, y) : 0.5f;
  r->p_first = po + (r->t0 + r->phase * fp->step_world) * pd;
  r->p_step = fp->step_world * pd;
  r->inv_step = 1.0f / fp->step_world;
  float v0 = 0.0f, v1 = 0.0f;
  if (in_volume && ray_box(po, pd, vload3(0, fp->visible_lo), vload3(0, fp->visible_hi), &v0, &v1)) {
    r->t_start = fmax(r->t0, v0 - fp->step_world);
    r->t_end = fmin(r->t1, v1 + fp->step_world);
  } else {
    r->t_start = r->t_end = r->t0;
  }
  r->k_start = first_sample_past(r->t_start, r->t0, r->inv_step, r->phase);
  return in_volume;
}

/* A ray's walk through a grid of boxes of edge w (a 3D DDA): the box it is in,
   the ray parameter where it leaves that box across each axis (infinite
   along an axis it runs parallel to), how much that grows per box, and the
   way it goes along each axis. */
typedef struct BoxWalk {
  float3 next, delta;
  int3 box, ahead;
} BoxWalk;

/* The walk from box `box` of the grid whose box 0 starts at origin. */
static BoxWalk box_walk(const PixelRay *r, float3 origin, float w, int3 box)
{
  float3 lo = origin + convert_float3(box) * w;
  BoxWalk d = {face_exits(r->po, r->pd, r->inv_pd, lo, lo + w), w * fabs(r->inv_pd), box,
               select((int3)(-1), (int3)(1), isgreater(r->pd, (float3)(0.0f)))};
  return d;
}

/* Moves the walk into the next box; returns where the ray left the one before. */
static float box_walk_step(BoxWalk *d)
{
  float t;
  if (d->next.x <= d->next.y && d->next.x <= d->next.z) {
    t = d->next.x, d->next.x += d->delta.x, d->box.x += d->ahead.x;
  } else if (d->next.y <= d->next.z) {
    t = d->next.y, d->next.y += d->delta.y, d->box.y += d->ahead.y;
  } else {
    t = d->next.z, d->next.z += d->delta.z, d->box.z += d->ahead.z;
  }
  return t;
}

/* A ray's walk through the grid of cells (LC_CELL_AXIS per block edge, a
   power of two) as a 3D DDA, kept from one run to the next so that a run
   starts where the last one ended: the cell it is in (grid cell coordinates),
   where it entered it (t_in), where it leaves it across each axis (next, and
   how much that grows per cell, delta), the way it goes along each axis, and
   the cell's block (table index, skip mask). inside: 0 once it has left the
   grid. */
typedef struct CellWalk {
  float3 next, delta;
  int3 cell, ahead;
  float t_in;
  uint block, inside;
  ulong mask;
} CellWalk;

/* Puts the walk into the cell of block b that the ray is in at t (clamped into
   the block: t lies on its face when the ray comes in from outside it). */
static LC_INLINE void walk_enter(constant lc_FrameParams *fp, global const ulong *skip, const PixelRay *r,
                                 CellWalk *w, int3 b, float t)
{
  const float B = (float)fp->block, width = B * (1.0f / LC_CELL_AXIS);
  float3 lo = convert_float3(b) * B;
  /* truncation is floor here: what lies below 0 clamps to 0 either way */
  int3 c = clamp(convert_int3((r->po + t * r->pd - lo) * (1.0f / width)), (int3)(0), (int3)(LC_CELL_AXIS - 1));
  float3 cell_lo = lo + convert_float3(c) * width;
  w->next = face_exits(r->po, r->pd, r->inv_pd, cell_lo, cell_lo + width);
  w->delta = width * fabs(r->inv_pd);
  w->ahead = select((int3)(-1), (int3)(1), isgreater(r->pd, (float3)(0.0f)));
  w->cell = b * (int)LC_CELL_AXIS + c;
  w->t_in = t;
  w->block = block_index(fp, b);
  w->inside = 1;
  w->mask = skip[w->block];
}

/* The walk of ray r from where it enters the volume's box. */
static void walk_start(constant lc_FrameParams *fp, global const ulong *skip, const PixelRay *r, CellWalk *w)
{
  int3 gmax = (int3)((int)fp->grid[0] - 1, (int)fp->grid[1] - 1, (int)fp->grid[2] - 1);
  int3 b = clamp(convert_int3((r->po + r->t_start * r->pd) * (1.0f / (float)fp->block)), (int3)(0), gmax);
  walk_enter(fp, skip, r, w, b, r->t_start);
}

static LC_INLINE float walk_exit(const CellWalk *w) { return fmin(w->next.x, fmin(w->next.y, w->next.z)); }

static LC_INLINE int walk_skipped(const CellWalk *w)
{
  int3 c = w->cell & (int)(LC_CELL_AXIS - 1);
  return (int)((w->mask >> (uint)(c.x + (int)LC_CELL_AXIS * (c.y + (int)LC_CELL_AXIS * c.z))) & 1ul);
}

/* Moves the walk into the next cell along one axis (the one whose face comes
   first; x, then y, then z on a tie), reading the skip mask when that is a new
   block; returns 0 when it leaves the grid. */
static LC_INLINE int walk_step(constant lc_FrameParams *fp, global const ulong *skip, CellWalk *w)
{
  const int C = (int)LC_CELL_AXIS;
  int c, ahead, cells;
  if (w->next.x <= w->next.y && w->next.x <= w->next.z) {
    w->t_in = w->next.x, w->next.x += w->delta.x, c = w->cell.x += w->ahead.x;
    ahead = w->ahead.x, cells = C * (int)fp->grid[0];
  } else if (w->next.y <= w->next.z) {
    w->t_in = w->next.y, w->next.y += w->delta.y, c = w->cell.y += w->ahead.y;
    ahead = w->ahead.y, cells = C * (int)fp->grid[1];
  } else {
    w->t_in = w->next.z, w->next.z += w->delta.z, c = w->cell.z += w->ahead.z;
    ahead = w->ahead.z, cells = C * (int)fp->grid[2];
  }
  if ((c & (C - 1)) != (ahead > 0 ? 0 : C - 1)) return 1; /* the same block */
  if (c < 0 || c >= cells) return w->inside = 0;
  w->block = block_index(fp, w->cell / C);
  w->mask = skip[w->block];
  return 1;
}

/* Moves the walk on to the first cell from where it is that is not skipped;
   through blocks skipped whole, block by block. Returns 0 when the ray leaves
   the volume first. */
static LC_INLINE int walk_past_skipped(constant lc_FrameParams *fp, global const ulong *skip, const PixelRay *r,
                                       CellWalk *w)
{
  const float B = (float)fp->block;
  int3 gmax = (int3)((int)fp->grid[0] - 1, (int)fp->grid[1] - 1, (int)fp->grid[2] - 1);
  while (walk_skipped(w)) {
    if (w->mask == ~0ul) {
      BoxWalk d = box_walk(r, (float3)(0.0f), B, w->cell / (int)LC_CELL_AXIS);
      float exit;
      do exit = box_walk_step(&d);
      while (exit < r->t_end && all(d.box >= 0) && all(d.box <= gmax) && skip[block_index(fp, d.box)] == ~0ul);
      if (exit >= r->t_end || any(d.box < 0) || any(d.box > gmax)) return w->inside = 0;
      walk_enter(fp, skip, r, w, d.box, exit);
    } else if (!walk_step(fp, skip, w) || w->t_in >= r->t_end) {
      return w->inside = 0;
    }
  }
  return 1;
}

/* The ray's next run of samples from sample *k on, at most samples_left of
   them, in one block. skip[i] bit c: cell c of block i (lc_shared.h) is
   culled, or every value reconstruction there can mix is fully transparent
   under the TF, so its samples would add nothing; all ones skips the whole
   block. The ray's walk w goes on to the cell sample *k lies in; past
   the cells skipped from there, and *k jumps to the first sample past them
   (the same sample positions as without the jump); the run is that cell's and
   those after it in its block that are not skipped, and the walk stops in
   the first cell after them. Sets *v, *k_end (the run is k < *k_end, at least
   one sample) and, with adaptive sampling, *k_block_exit (where the block
   ends, in samples); returns 0 when the ray leaves the box first. */
static int next_run(constant lc_FrameParams *fp, global const lc_BrickRef *bricks, global const ulong *skip,
                    const PixelRay *r, CellWalk *walk, uint *k, uint samples_left, BlockView *v, uint *k_end,
                    float *k_block_exit)
{
  const float B = (float)fp->block, step = fp->step_world, inv_step = r->inv_step;
  /* walked in a copy, which can live in registers (the caller's is an array
     element in memory), and written back */
  CellWalk w = *walk;
  for (;;) {
    float t = r->t0 + ((float)*k + r->phase) * step;
    if (!w.inside || t >= r->t_end) {
      *walk = w;
      return 0;
    }
    if (walk_exit(&w) <= t) { /* sample k lies further on */
      walk_step(fp, skip, &w);
      continue;
    }
    if (walk_skipped(&w)) {
      if (!walk_past_skipped(fp, skip, r, &w)) {
        *walk = w;
        return 0;
      }
      *k = max(*k, first_sample_past(w.t_in, r->t0, inv_step, r->phase));
      continue; /* the cell may end before that sample */
    }
    uint block = w.block;
    int3 own = w.cell / (int)LC_CELL_AXIS;
    float end;
    do end = walk_exit(&w);
    while (end < r->t1 && walk_step(fp, skip, &w) && w.block == block && !walk_skipped(&w));
    *walk = w;
    *v = block_view(fp, bricks[block], own, r->p_first, r->p_step);
    *k_end = min(first_sample_past(fmin(end, r->t1), r->t0, inv_step, r->phase), *k + samples_left);
    if (fp->adaptive) {
      float3 lo = convert_float3(own) * B;
      *k_block_exit = (fmin(box_exit(r->po, r->pd, r->inv_pd, lo, lo + B), r->t1) - r->t0) * inv_step - r->phase;
    }
    return 1;
  }
}

/* The pixel's colour: the composited samples over the background. */
static uchar4 pixel_colour(constant lc_FrameParams *fp, float3 color, float alpha)
{
  float3 out = clamp(color + (1.0f - alpha) * vload3(0, fp->background), 0.0f, 1.0f);
  return (uchar4)(convert_uchar3_sat_rte(out * 255.0f), 255);
}

/* One work item per pixel. row_samples[y] counts row y's samples,
   row_samples[height + y] those of them that weighed all 8 blocks,
   row_samples[2 height + y] its rays that cross the box,
   row_samples[3 height + y] those stopped at fp->max_samples. */
kernel void raycast(constant lc_FrameParams *fp, global const LC_ATLAS_T *atlas,
                    global const lc_BrickRef *bricks, global const ulong *skip,
                    global const float4 *tf, global uchar4 *image, global uint *row_samples)
{
  uint x = get_global_id(0), y = get_global_id(1);
  if (x >= fp->width || y >= fp->height) return;
  float3 color = (float3)(0.0f);
  float alpha = 0.0f;
  uint samples = 0, blended = 0;
  PixelRay ray;
  CellWalk walk;
  uint in_volume = pixel_ray(fp, x, y, &ray);
  if (in_volume) {
    walk_start(fp, skip, &ray, &walk);
    uint k = ray.k_start, k_end;
    float k_block_exit = 0.0f;
    BlockView v;
    int opaque = 0;
#ifdef LC_PREINT
    /* The segment ending at sample k starts at the previous sample (front,
       2^j_front base steps back); the first has none and takes its own value.
       k_asked: where the run was asked from, so that a skip shows. */
    float front = 0.0f;
    uint j_front = 0, has_front = 0, k_asked = 0;
#endif
    /* One run per block the ray crosses (per cell where some of the block's
       cells are skipped); each sample moves k on by at least 1. */
    while (!opaque && samples < fp->max_samples &&
           next_run(fp, bricks, skip, &ray, &walk, &k, fp->max_samples - samples, &v, &k_end, &k_block_exit)) {
#ifdef LC_PREINT
      if (k != k_asked) { /* samples k_asked .. k - 1 were skipped */
        if (has_front) { /* the segment into them starts at a sample taken, so it counts */
          BlockView w = sample_view(fp, bricks, ray.p_first, ray.p_step, (float)k_asked);
          float into = sample_value(atlas, bricks, fp, &w, ray.p_first, ray.p_step, (float)k_asked) * fp->value_scale +
                       fp->value_bias;
          float4 c = tf_lookup_segment(tf + j_front * fp->tf_size * fp->tf_size, fp->tf_size, front, into);
#ifdef LC_GRADIENTS
          if (c.w > 0.0f) {
            float3 g = gradient_at(atlas, bricks, fp, &w, ray.p_first + (float)k_asked * ray.p_step,
                                   w.ray.first + (float)k_asked * w.ray.step);
            c = shade(fp, c, g, ray.pd, fp->step_voxels * (float)(1u << j_front));
          }
#endif
          samples++;
          color += (1.0f - alpha) * c.w * c.xyz;
          alpha += (1.0f - alpha) * c.w;
          if ((opaque = alpha >= fp->ert)) break;
        }
        /* and the segment after them starts at the last */
        BlockView w = sample_view(fp, bricks, ray.p_first, ray.p_step, (float)(k - 1));
        front = sample_value(atlas, bricks, fp, &w, ray.p_first, ray.p_step, (float)(k - 1)) * fp->value_scale +
                fp->value_bias;
        j_front = 0, has_front = 1;
      }
#endif
      do {
        float raw = fp->sampling == LC_SAMPLING_II
                        ? ii_sample(atlas, bricks, fp, &v, ray.p_first, ray.p_step, (float)k, &blended)
                        : brick_fetch(atlas, v.offset, v.n, v.ray.first + (float)k * v.ray.step);
        uint j = fp->adaptive ? adaptive_shift(v.level, k_block_exit, k) : 0u;
        float value = raw * fp->value_scale + fp->value_bias;
#ifdef LC_PREINT
        uint j_seg = j_front; /* the segment's length, whose table it takes */
        float4 c = tf_lookup_segment(tf + j_seg * fp->tf_size * fp->tf_size, fp->tf_size, has_front ? front : value,
                                     value);
        front = value, j_front = j, has_front = 1;
#else
        uint j_seg = j;       /* the step ahead, whose table it takes */
        float4 c = tf_lookup(tf + j * fp->tf_size, fp->tf_size, value);
#endif
#ifdef LC_GRADIENTS
        if (c.w > 0.0f) { /* a transparent sample stays so: no gradient needed */
          float3 bp = v.ray.first + (float)k * v.ray.step;
          float3 g = gradient_at(atlas, bricks, fp, &v, ray.p_first + (float)k * ray.p_step, bp);
          c = shade(fp, c, g, ray.pd, fp->step_voxels * (float)(1u << j_seg));
        }
#endif
        samples++;
        color += (1.0f - alpha) * c.w * c.xyz;
        alpha += (1.0f - alpha) * c.w;
        opaque = alpha >= fp->ert;
        k += 1u << j;
      } while (!opaque && k < k_end);
#ifdef LC_PREINT
      k_asked = k;
#endif
    }
  }
  image[y * fp->width + x] = pixel_colour(fp, color, alpha);
  atomic_add(&row_samples[y], samples);
  atomic_add(&row_samples[fp->height + y], blended);
  if (in_volume) atomic_inc(&row_samples[2 * fp->height + y]);
  if (samples >= fp->max_samples) atomic_inc(&row_samples[3 * fp->height + y]);
}

#if LC_PACKET > 1
/* NB for CPUs: one work item marches the rays of a tile of LC_PACKET pixels,
   LC_PACKET_ROWS rows high, in lockstep, one sample per live ray per pass, so
   that the sample's arithmetic (position, trilinear weights and mix, TF,
   compositing) is on vectors of LC_PACKET lanes, which a CPU compiler keeps in
   SIMD registers (PoCL does not vectorise raycast's divergent loop across work
   items). Finding a ray's next run (next_run: its walk through the cells) and
   the voxel and TF reads are per lane. II: a lane whose sample lies in its
   block's fast box (ii_sample's own test) keeps the vector trilinear value,
   which is what ii_sample returns there; near a face of a uniform block,
   cross_block_trilinear's value, as the own brick's sample and the
   neighbours' across that face weighed per axis; any other lane blends blocks
   as ii_sample does, on vectors too (ii_blend_lanes). The same samples, the
   same sums as raycast (but for how the compiler fuses multiplies and adds).
   Lane state lives in vectors, set lane by lane by selects; the loops over
   lanes in the sample are unrolled, so that their arrays become vectors built
   lane by lane rather than stack stores read back as vectors (1.5x faster). */
#define LC_CAT(a, b) a##b
#define LC_VEC(t, n) LC_CAT(t, n)
#define floatP LC_VEC(float, LC_PACKET)
#define intP LC_VEC(int, LC_PACKET)
#define uintP LC_VEC(uint, LC_PACKET)
#define vloadP LC_VEC(vload, LC_PACKET)
#define vstoreP LC_VEC(vstore, LC_PACKET)
#define convert_floatP LC_VEC(convert_float, LC_PACKET)
#define convert_intP LC_VEC(convert_int, LC_PACKET)
#define convert_uintP LC_VEC(convert_uint, LC_PACKET)
#define as_uintP LC_VEC(as_uint, LC_PACKET)
#define as_intP LC_VEC(as_int, LC_PACKET)
#define as_floatP LC_VEC(as_float, LC_PACKET)

/* The lanes of v or-ed together, by halves. */
static LC_INLINE int or_lanes(intP v)
{
#if LC_PACKET == 16
  int8 m8 = v.lo | v.hi;
  int4 m4 = m8.lo | m8.hi;
#elif LC_PACKET == 8
  int4 m4 = v.lo | v.hi;
#elif LC_PACKET == 4
  int4 m4 = v;
#endif
#if LC_PACKET == 2
  int2 m2 = v;
#else
  int2 m2 = m4.lo | m4.hi;
#endif
  return m2.x | m2.y;
}

/* any() on a lane mask (lanes -1 or 0): PoCL's any() tests the lanes one by
   one, with a branch each. */
static LC_INLINE int any_lane(intP mask) { return or_lanes(mask) < 0; }

/* A lane mask as bits (lane l: bit l); lane_ids holds l in lane l. */
static LC_INLINE uint lane_bits(intP mask, intP lane_ids) { return (uint)or_lanes(mask & ((intP)(1) << lane_ids)); }

/* Lane l's number in lane l (the first LC_PACKET), for masks of one lane. */
constant int lc_lane_ids[16] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15};

/* A point per lane. */
typedef struct LanePoint {
  floatP x, y, z;
} LanePoint;

/* brick_fetch on the lanes in `lanes` (the others return 0): lane l's brick
   at base[l] has edge n[l], q as brick_fetch's; an edge-1 brick reads its one
   voxel 8 times. */
static LC_INLINE floatP brick_fetch_lanes(global const LC_ATLAS_T *atlas, intP lanes, uintP base, intP n, LanePoint q)
{
  intP wide = n > 1;
  floatP top = convert_floatP(n - 1);
  floatP qx = clamp(q.x, (floatP)(0.0f), top), qy = clamp(q.y, (floatP)(0.0f), top);
  floatP qz = clamp(q.z, (floatP)(0.0f), top);
  intP ix = max(min(convert_intP(qx), n - 2), 0), iy = max(min(convert_intP(qy), n - 2), 0);
  intP iz = max(min(convert_intP(qz), n - 2), 0);
  floatP tx = qx - convert_floatP(ix), ty = qy - convert_floatP(iy), tz = qz - convert_floatP(iz);
  intP dx = wide & 1, row = wide & n, slice = row * n;
  uint p[LC_PACKET], px[LC_PACKET], py[LC_PACKET], pz[LC_PACKET];
  vstoreP(base + as_uintP(ix + row * iy + slice * iz), 0, p);
  vstoreP(as_uintP(dx), 0, px);
  vstoreP(as_uintP(row), 0, py);
  vstoreP(as_uintP(slice), 0, pz);
  if (any_lane(~lanes)) {
    /* A few lanes (near a face, the neighbours they need): only theirs are
       read, and mixed one by one, each into its lane by a select (stores
       into the arrays read back as vectors would wait for the cache). */
    int in[LC_PACKET], list[LC_PACKET], count = 0;
    vstoreP(lanes, 0, in);
    for (int l = 0; l < LC_PACKET; l++) {
      list[count] = l;
      count -= in[l];
    }
    float wx[LC_PACKET], wy[LC_PACKET], wz[LC_PACKET];
    vstoreP(tx, 0, wx), vstoreP(ty, 0, wy), vstoreP(tz, 0, wz);
    const intP lane_ids = vloadP(0, lc_lane_ids);
    floatP out = 0.0f;
    for (int j = 0; j < count; j++) {
      int l = list[j];
      uint o = p[l], r = py[l], s = pz[l], d = px[l];
      float a00 = mix((float)atlas[o], (float)atlas[o + d], wx[l]);
      float a10 = mix((float)atlas[o + r], (float)atlas[o + r + d], wx[l]);
      o += s;
      float a01 = mix((float)atlas[o], (float)atlas[o + d], wx[l]);
      float a11 = mix((float)atlas[o + r], (float)atlas[o + r + d], wx[l]);
      out = select(out, (floatP)(mix(mix(a00, a10, wy[l]), mix(a01, a11, wy[l]), wz[l])), lane_ids == l);
    }
    return out;
  }
  float c000[LC_PACKET], c100[LC_PACKET], c010[LC_PACKET], c110[LC_PACKET];
  float c001[LC_PACKET], c101[LC_PACKET], c011[LC_PACKET], c111[LC_PACKET];
#pragma unroll
  for (int l = 0; l < LC_PACKET; l++) { /* unrolled, so that the arrays are vectors built lane by lane */
    uint o = p[l], r = py[l], s = pz[l];
    c000[l] = atlas[o], c100[l] = atlas[o + px[l]], c010[l] = atlas[o + r], c110[l] = atlas[o + r + px[l]];
    o += s;
    c001[l] = atlas[o], c101[l] = atlas[o + px[l]], c011[l] = atlas[o + r], c111[l] = atlas[o + r + px[l]];
  }
  floatP c00 = mix(vloadP(0, c000), vloadP(0, c100), tx), c10 = mix(vloadP(0, c010), vloadP(0, c110), tx);
  floatP c01 = mix(vloadP(0, c001), vloadP(0, c101), tx), c11 = mix(vloadP(0, c011), vloadP(0, c111), tx);
  return mix(mix(c00, c10, ty), mix(c01, c11, ty), tz);
}

/* Lanes in groups of four, for tf_lookup_lanes. */
#define LC_LANE_GROUPS ((LC_PACKET + 3) / 4)

/* tf_lookup on every lane, each lane's table at tf + base (a multiple of
   size), into the channels' vectors: the index and fraction on vectors, then
   per four lanes their four entries transposed by shuffles, which costs less
   than inserting each channel of each lane (bench_kernel_ab, nb at L0: 0.915
   of the time lane by lane). Lanes past LC_PACKET in the last group read
   lane 0's entry. */
static LC_INLINE void tf_lookup_lanes(global const float4 *tf, uint size, floatP value, uintP base, floatP *r,
                                      floatP *g, floatP *b, floatP *a)
{
  floatP x = clamp(value, 0.0f, 1.0f) * (float)(size - 1);
  uintP i = min(convert_uintP(x), (uintP)(size - 2));
  uint at[4 * LC_LANE_GROUPS];
  float frac[4 * LC_LANE_GROUPS], cr[4 * LC_LANE_GROUPS], cg[4 * LC_LANE_GROUPS], cb[4 * LC_LANE_GROUPS],
      ca[4 * LC_LANE_GROUPS];
  vstoreP(i + base, 0, at);
  vstoreP(x - convert_floatP(i), 0, frac);
  for (int l = LC_PACKET; l < 4 * LC_LANE_GROUPS; l++) at[l] = at[0], frac[l] = 0.0f;
#pragma unroll
  for (int q = 0; q < LC_LANE_GROUPS; q++) {
    float4 c[4];
#pragma unroll
    for (int m = 0; m < 4; m++) c[m] = mix(tf[at[4 * q + m]], tf[at[4 * q + m] + 1], frac[4 * q + m]);
    float4 xy01 = (float4)(c[0].x, c[1].x, c[0].y, c[1].y), zw01 = (float4)(c[0].z, c[1].z, c[0].w, c[1].w);
    float4 xy23 = (float4)(c[2].x, c[3].x, c[2].y, c[3].y), zw23 = (float4)(c[2].z, c[3].z, c[2].w, c[3].w);
    vstore4((float4)(xy01.xy, xy23.xy), q, cr), vstore4((float4)(xy01.zw, xy23.zw), q, cg);
    vstore4((float4)(zw01.xy, zw23.xy), q, cb), vstore4((float4)(zw01.zw, zw23.zw), q, ca);
  }
  *r = vloadP(0, cr), *g = vloadP(0, cg), *b = vloadP(0, cb), *a = vloadP(0, ca);
}

/* adaptive_shift per lane. */
static LC_INLINE uintP adaptive_shift_lanes(uintP level, floatP k_exit, uintP k)
{
  floatP room = k_exit - convert_floatP(k) + 1.0f;
  return select((uintP)(0u), min(level, as_uintP((as_intP(room) >> 23) - 127)), room >= 1.0f);
}

/* edge_weight per lane. */
static floatP edge_weight_lanes(floatP rho, floatP delta_i, floatP delta_j)
{
  return clamp((rho + delta_i) / (delta_i + delta_j), 0.0f, 1.0f);
}

/* block_sample on the lanes in `lanes` (the others return 0): lane l's block
   has grid coordinates (bx, by, bz)[l] and table entry fields offset[l] and
   level[l]; its ray's sample k[l] lies at first + k step (L0 voxels). */
static LC_INLINE floatP block_sample_lanes(global const LC_ATLAS_T *atlas, constant lc_FrameParams *fp, intP lanes,
                                           uintP offset, uintP level, intP bx, intP by, intP bz, LanePoint first,
                                           LanePoint step, floatP k)
{
  uintP lv = LC_REF_LEVEL(level);
  floatP inv_scale = as_floatP((127u - lv) << 23); /* brick_ray's 2^-level */
  const int B = (int)fp->block;
  /* brick_ray's first + k step, in the same order */
  LanePoint q = {(first.x - convert_floatP(bx * B)) * inv_scale - 0.5f + k * (step.x * inv_scale),
                 (first.y - convert_floatP(by * B)) * inv_scale - 0.5f + k * (step.y * inv_scale),
                 (first.z - convert_floatP(bz * B)) * inv_scale - 0.5f + k * (step.z * inv_scale)};
  return brick_fetch_lanes(atlas, lanes, offset, as_intP((uintP)fp->block >> lv), q);
}

/* The offset and level fields of table entry index[l] for each lane l in
   `lanes` (the others read entry 0, which is there): the entry's first two
   words, one 8-byte read per lane. */
static LC_INLINE void ref_fields_lanes(global const lc_BrickRef *bricks, intP index, intP lanes, uintP *offset,
                                       uintP *level)
{
  int at[LC_PACKET];
  vstoreP(index & lanes, 0, at);
  uint off[LC_PACKET], lev[LC_PACKET];
#pragma unroll
  for (int l = 0; l < LC_PACKET; l++) {
    uint2 f = vload2(0, (global const uint *)&bricks[at[l]]);
    off[l] = f.x, lev[l] = f.y;
  }
  *offset = vloadP(0, off), *level = vloadP(0, lev);
}

/* ii_sample's blended case on vectors, for the lanes in `lanes` (the others
   return 0): lane l's sample k[l] lies at p[l] = first + k step and its own
   block (grid coordinates ox[l], oy[l], oz[l]) gives own_value[l] there. The
   same weights, sums and fallback as ii_sample, but a block of weight 0 on
   every lane is not sampled, a lane of weight 0 adds nothing, and with the
   shortcuts on, the own block's sample is own_value (the same fetch). */
static floatP ii_blend_lanes(global const LC_ATLAS_T *atlas, global const lc_BrickRef *bricks,
                             constant lc_FrameParams *fp, intP lanes, LanePoint p, LanePoint first, LanePoint step,
                             floatP k, intP ox, intP oy, intP oz, floatP own_value)
{
  const float B = (float)fp->block;
  const int gx = (int)fp->grid[0], gy = (int)fp->grid[1], gz = (int)fp->grid[2];
  const intP own = ox + gx * (oy + gy * oz); /* its table index */
  /* ii_sample's corner and rho: B is a power of two, so its reciprocal is
     exact, and p / B + 1/2 > 0, where truncation is floor */
  const float inv_B = 1.0f / B;
  intP cx = convert_intP(p.x * inv_B + 0.5f), cy = convert_intP(p.y * inv_B + 0.5f);
  intP cz = convert_intP(p.z * inv_B + 0.5f);
  floatP rx = (p.x - convert_floatP(cx) * B) * inv_B, ry = (p.y - convert_floatP(cy) * B) * inv_B;
  floatP rz = (p.z - convert_floatP(cz) * B) * inv_B;
  /* ii_sample's octant, and the blend levels of the 8 blocks in one read per lane */
  intP octant = -((cx > ox) + 2 * (cy > oy) + 4 * (cz > oz));
  int at[LC_PACKET];
  uint groups[LC_PACKET];
  vstoreP(((own * 8 + octant) & lanes), 0, at);
#pragma unroll
  for (int l = 0; l < LC_PACKET; l++) groups[l] = bricks[at[l] >> 3].group_blend[at[l] & 7];
  uintP group = vloadP(0, groups);
  intP bx[8], by[8], bz[8], index[8];
  floatP delta[8];
#pragma unroll
  for (int m = 0; m < 8; m++) {
    bx[m] = clamp(cx - 1 + (m & 1), 0, gx - 1);
    by[m] = clamp(cy - 1 + ((m >> 1) & 1), 0, gy - 1);
    bz[m] = clamp(cz - 1 + (m >> 2), 0, gz - 1);
    index[m] = bx[m] + gx * (by[m] + gy * bz[m]);
    /* ii_sample's 0.5 / (B >> l): a power of two, so a product gives it exactly */
    delta[m] = convert_floatP((uintP)(1u) << (group >> (4 * m) & 15u)) * (0.5f / B);
  }
  floatP e12 = edge_weight_lanes(rx, delta[0], delta[1]), e34 = edge_weight_lanes(rx, delta[2], delta[3]);
  floatP e56 = edge_weight_lanes(rx, delta[4], delta[5]), e78 = edge_weight_lanes(rx, delta[6], delta[7]);
  floatP e13 = edge_weight_lanes(ry, delta[0], delta[2]), e24 = edge_weight_lanes(ry, delta[1], delta[3]);
  floatP e57 = edge_weight_lanes(ry, delta[4], delta[6]), e68 = edge_weight_lanes(ry, delta[5], delta[7]);
  floatP e15 = edge_weight_lanes(rz, delta[0], delta[4]), e26 = edge_weight_lanes(rz, delta[1], delta[5]);
  floatP e37 = edge_weight_lanes(rz, delta[2], delta[6]), e48 = edge_weight_lanes(rz, delta[3], delta[7]);
  floatP w[8];
  w[0] = (1 - e12) * (1 - e13) * (1 - e15);
  w[1] = e12 * (1 - e24) * (1 - e26);
  w[2] = (1 - e34) * e13 * (1 - e37);
  w[3] = e34 * e24 * (1 - e48);
  w[4] = (1 - e56) * (1 - e57) * e15;
  w[5] = e56 * (1 - e68) * e26;
  w[6] = (1 - e78) * e57 * e37;
  w[7] = e78 * e68 * e48;
  /* The blocks that some lane weighs, as bits, visited in order (ii_sample's
     sum): the loop branches once per block used, not on each of the 8, and
     holds one copy of the block fetch. */
  uint used = 0;
#pragma unroll
  for (int m = 0; m < 8; m++) used |= (uint)any_lane(fp->shortcuts ? lanes & (w[m] > 0.0f) : lanes) << m;
  floatP sum = 0.0f, wsum = 0.0f;
  for (uint bits = used; bits; bits &= bits - 1) {
    int m = 31 - clz(bits & (~bits + 1u)); /* the lowest bit */
    intP use = fp->shortcuts ? lanes & (w[m] > 0.0f) : lanes;
    intP fetch = fp->shortcuts ? use & (index[m] != own) : use;
    floatP value = own_value;
    if (any_lane(fetch)) {
      uintP offset, level;
      ref_fields_lanes(bricks, index[m], fetch, &offset, &level);
      value = select(value, block_sample_lanes(atlas, fp, fetch, offset, level, bx[m], by[m], bz[m], first, step, k),
                     fetch);
    }
    sum += select((floatP)(0.0f), w[m] * value, use);
    wsum += select((floatP)(0.0f), w[m], use);
  }
  intP fallback = lanes & ~(wsum > 0.0f);
  floatP blend = sum / wsum;
  if (any_lane(fallback)) {
    uintP offset, level;
    ref_fields_lanes(bricks, index[0], fallback, &offset, &level);
    blend = select(blend, block_sample_lanes(atlas, fp, fallback, offset, level, bx[0], by[0], bz[0], first, step, k),
                   fallback);
  }
  return select((floatP)(0.0f), blend, lanes);
}

kernel void raycast_packet(constant lc_FrameParams *fp, global const LC_ATLAS_T *atlas,
                           global const lc_BrickRef *bricks, global const ulong *skip,
                           global const float4 *tf, global uchar4 *image, global uint *row_samples)
{
  const uint cols = LC_PACKET / LC_PACKET_ROWS;
  uint x0 = get_global_id(0) * cols, y0 = get_global_id(1) * LC_PACKET_ROWS;
  if (x0 >= fp->width || y0 >= fp->height) return;
  PixelRay ray[LC_PACKET];
  CellWalk walk[LC_PACKET];
  /* Per lane, as vectors: the run's brick ray (first, step), brick (offset,
     edge n, level) and the run (k < k_end); on: -1 while the ray marches.
     A lane that is not live keeps a valid brick (at first voxel 0 of edge 1),
     so its reads stay in the atlas, and adds nothing. A new run goes into its
     lane by a select, not a store into an array read back as a vector: a
     vector load over a narrower store that has not yet reached the cache
     waits for it, and most passes start a run. What scalar code reads per
     lane is in arrays too: k and samples. k_exit: where the block ends, for
     adaptive sampling. */
  floatP fx = 0.0f, fy = 0.0f, fz = 0.0f, sx = 0.0f, sy = 0.0f, sz = 0.0f, k_exit = 0.0f;
  uintP offset = 0, level = 0, kv = 0, k_end = 0;
  intP n = 1, on = 0;
  uint k[LC_PACKET], samples[LC_PACKET];
  int in_volume[LC_PACKET];
  /* II: each lane's block (its grid coordinates) and its fast box (empty
     until a run sets it). */
  const int ii = fp->sampling == LC_SAMPLING_II, fast = ii && fp->shortcuts;
  intP uni = 0, own_x = 0, own_y = 0, own_z = 0;
  floatP lox = 1.0f, loy = 1.0f, loz = 1.0f, hix = 0.0f, hiy = 0.0f, hiz = 0.0f;
  float pfx[LC_PACKET], pfy[LC_PACKET], pfz[LC_PACKET], psx[LC_PACKET], psy[LC_PACKET], psz[LC_PACKET];
  uint blended[LC_PACKET];
  for (int l = 0; l < LC_PACKET; l++) {
    uint x = x0 + l % cols, y = y0 + l / cols;
    in_volume[l] = x < fp->width && y < fp->height && pixel_ray(fp, x, y, &ray[l]);
    if (in_volume[l]) walk_start(fp, skip, &ray[l], &walk[l]);
    k[l] = in_volume[l] ? ray[l].k_start : 0u;
    samples[l] = blended[l] = 0;
    pfx[l] = ray[l].p_first.x, pfy[l] = ray[l].p_first.y, pfz[l] = ray[l].p_first.z;
    psx[l] = ray[l].p_step.x, psy[l] = ray[l].p_step.y, psz[l] = ray[l].p_step.z;
  }
  const intP lanes = vloadP(0, lc_lane_ids);
  floatP red = 0.0f, green = 0.0f, blue = 0.0f, alpha = 0.0f;
  intP needs = -vloadP(0, in_volume);
  for (;;) {
    for (uint bits = lane_bits(needs, lanes); bits; bits &= bits - 1) {
      int l = 31 - clz(bits & (~bits + 1u)); /* the lowest bit */
      BlockView v;
      uint kl = k[l], kl_end = 0;
      float kl_exit = 0.0f;
      int ok = samples[l] < fp->max_samples &&
               next_run(fp, bricks, skip, &ray[l], &walk[l], &kl, fp->max_samples - samples[l], &v, &kl_end,
                        &kl_exit);
      intP lane = lanes == l;
      on = select(on, (intP)(ok ? -1 : 0), lane);
      if (!ok) continue;
      kv = select(kv, (uintP)(kl), lane), k_end = select(k_end, (uintP)(kl_end), lane);
      k_exit = select(k_exit, (floatP)(kl_exit), lane);
      fx = select(fx, (floatP)(v.ray.first.x), lane), fy = select(fy, (floatP)(v.ray.first.y), lane);
      fz = select(fz, (floatP)(v.ray.first.z), lane);
      sx = select(sx, (floatP)(v.ray.step.x), lane), sy = select(sy, (floatP)(v.ray.step.y), lane);
      sz = select(sz, (floatP)(v.ray.step.z), lane);
      offset = select(offset, (uintP)(v.offset), lane), level = select(level, (uintP)(v.level), lane);
      n = select(n, (intP)(v.n), lane);
      if (ii) {
        int3 ob = convert_int3(v.lo / (float)fp->block);
        own_x = select(own_x, (intP)(ob.x), lane), own_y = select(own_y, (intP)(ob.y), lane);
        own_z = select(own_z, (intP)(ob.z), lane);
        uni = select(uni, (intP)(v.uniform ? -1 : 0), lane);
        lox = select(lox, (floatP)(v.fast_lo.x), lane), loy = select(loy, (floatP)(v.fast_lo.y), lane);
        loz = select(loz, (floatP)(v.fast_lo.z), lane);
        hix = select(hix, (floatP)(v.fast_hi.x), lane), hiy = select(hiy, (floatP)(v.fast_hi.y), lane);
        hiz = select(hiz, (floatP)(v.fast_hi.z), lane);
      }
    }
    if (!any(on)) break;
    floatP kf = convert_floatP(kv);
    intP nv = n;
    LanePoint q = {fx + kf * sx, fy + kf * sy, fz + kf * sz};
    floatP raw = brick_fetch_lanes(atlas, (intP)(-1), offset, nv, q);
    if (ii) {
      /* ii_sample's fast-box test on vectors (pf + k ps is its p); the other
         live lanes, near a face (or all, shortcuts off), blend blocks. */
      intP slow = on;
      LanePoint first = {vloadP(0, pfx), vloadP(0, pfy), vloadP(0, pfz)};
      LanePoint step = {vloadP(0, psx), vloadP(0, psy), vloadP(0, psz)};
      floatP px_ = first.x + kf * step.x, py_ = first.y + kf * step.y, pz_ = first.z + kf * step.z;
      if (fast) {
        slow &= ~((px_ >= lox) & (py_ >= loy) & (pz_ >= loz) & (px_ <= hix) & (py_ <= hiy) & (pz_ <= hiz));
        /* Uniform blocks (all of L0) near a face: cross_block_trilinear,
           since at L0 most passes have such a lane. With one level all
           around it is the own brick's NB sample and those of the neighbours
           across the faces the sample is within half a voxel of (their
           samples clamp to the face), weighed linearly along each such axis:
           II's weights with equal deltas. So a neighbour's brick is read only
           for the lanes by it, not the table and a voxel per corner for all
           lanes. Along an axis whose neighbour is outside the volume the own
           brick's clamped sample stands, as the grid's cells clamp there. */
        intP cross = slow & uni;
        if (any_lane(cross)) {
          const int gx = (int)fp->grid[0], gy = (int)fp->grid[1], gz = (int)fp->grid[2];
          floatP top = convert_floatP(nv - 1);
          intP ax = (q.x > top) - (q.x < 0.0f), ay = (q.y > top) - (q.y < 0.0f), az = (q.z > top) - (q.z < 0.0f);
          ax = -ax, ay = -ay, az = -az; /* +1 across the upper face, -1 the lower */
          intP on_x = cross & (ax != 0) & (own_x + ax >= 0) & (own_x + ax < gx);
          intP on_y = cross & (ay != 0) & (own_y + ay >= 0) & (own_y + ay < gy);
          intP on_z = cross & (az != 0) & (own_z + az >= 0) & (own_z + az < gz);
          floatP ux = select((floatP)(0.0f), select(-q.x, q.x - top, ax > 0), on_x);
          floatP uy = select((floatP)(0.0f), select(-q.y, q.y - top, ay > 0), on_y);
          floatP uz = select((floatP)(0.0f), select(-q.z, q.z - top, az > 0), on_z);
          floatP sum = (1.0f - ux) * (1.0f - uy) * (1.0f - uz) * raw;
#pragma unroll
          for (int c = 1; c < 8; c++) { /* the neighbour across x (bit 0), y, z and their edges and corner */
            intP by_c = cross & ((c & 1) ? on_x : (intP)(-1)) & ((c & 2) ? on_y : (intP)(-1)) &
                        ((c & 4) ? on_z : (intP)(-1));
            if (!any_lane(by_c)) continue;
            intP bx = own_x + ((c & 1) ? ax : 0), by = own_y + ((c & 2) ? ay : 0), bz = own_z + ((c & 4) ? az : 0);
            floatP w = ((c & 1) ? ux : 1.0f - ux) * ((c & 2) ? uy : 1.0f - uy) * ((c & 4) ? uz : 1.0f - uz);
            uintP offset_c, level_c; /* level_c is the lane's own level: the block is uniform */
            ref_fields_lanes(bricks, bx + gx * (by + gy * bz), by_c, &offset_c, &level_c);
            floatP nbr = block_sample_lanes(atlas, fp, by_c, offset_c, level_c, bx, by, bz, first, step, kf);
            sum += select((floatP)(0.0f), w * nbr, by_c);
          }
          raw = select(raw, sum, cross);
          slow &= ~cross;
        }
      }
      if (any_lane(slow)) {
        LanePoint p = {px_, py_, pz_};
        raw = select(raw, ii_blend_lanes(atlas, bricks, fp, slow, p, first, step, kf, own_x, own_y, own_z, raw), slow);
        vstoreP(vloadP(0, blended) + (as_uintP(slow) & 1u), 0, blended);
      }
    }
    floatP value = raw * fp->value_scale + fp->value_bias;
    /* the table of each lane's step (adaptive: 2^j base steps) */
    uintP shift = fp->adaptive ? adaptive_shift_lanes(level, k_exit, kv) : (uintP)(0u);
    floatP cr, cg, cb, ca;
    tf_lookup_lanes(tf, fp->tf_size, value, shift * fp->tf_size, &cr, &cg, &cb, &ca);
    floatP w = (1.0f - alpha) * select((floatP)(0.0f), ca, on);
    red += w * cr;
    green += w * cg;
    blue += w * cb;
    alpha += w;
    uintP step = as_uintP(on) & ((uintP)(1u) << shift);
    kv += step;
    vstoreP(kv, 0, k);
    vstoreP(vloadP(0, samples) + (as_uintP(on) & 1u), 0, samples);
    on &= alpha < fp->ert;
    needs = on & (kv >= k_end);
  }
  float r[LC_PACKET], g[LC_PACKET], b[LC_PACKET], a[LC_PACKET];
  vstoreP(red, 0, r);
  vstoreP(green, 0, g);
  vstoreP(blue, 0, b);
  vstoreP(alpha, 0, a);
  for (uint row = 0, y = y0; row < LC_PACKET_ROWS && y < fp->height; row++, y++) {
    uint total = 0, mixed = 0, crossing = 0, capped = 0;
    for (uint l = row * cols, x = x0; l < (row + 1) * cols && x < fp->width; l++, x++) {
      image[y * fp->width + x] = pixel_colour(fp, (float3)(r[l], g[l], b[l]), a[l]);
      total += samples[l];
      mixed += blended[l];
      crossing += in_volume[l] ? 1u : 0u;
      capped += samples[l] >= fp->max_samples ? 1u : 0u;
    }
    atomic_add(&row_samples[y], total);
    if (mixed) atomic_add(&row_samples[fp->height + y], mixed);
    atomic_add(&row_samples[2 * fp->height + y], crossing);
    atomic_add(&row_samples[3 * fp->height + y], capped);
  }
}
#endif
