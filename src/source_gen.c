/* Synthetic volumes of any size, computed slice by slice:
     gen:marschner-lobb:N        f32, the Marschner-Lobb test signal on [-1,1]^3
     gen:sphere-shells:X,Y,Z     u16, concentric shells fading outward
     gen:noise:X,Y,Z[:seed]      u16, smooth value noise (two octaves)
     gen:upscale:FACTOR:FILE     a real volume upscaled trilinearly by FACTOR */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "source.h"

typedef enum GenKind { GEN_MARSCHNER_LOBB, GEN_SPHERE_SHELLS, GEN_NOISE, GEN_UPSCALE } GenKind;

typedef struct Generator {
  GenKind kind;
  uint32_t dims[3];
  uint64_t seed;
  uint32_t next_z;
  /* upscale only: the inner source and its two slices around the current output slice */
  lc_Source *inner;
  void *inner_raw;
  double *slab[2];
  int64_t slab_z[2];
} Generator;

static double marschner_lobb(double x, double y, double z)
{
  const double alpha = 0.25, fm = 6.0, pi = 3.14159265358979323846;
  double r = sqrt(x * x + y * y);
  double rho_r = cos(2.0 * pi * fm * cos(pi * r / 2.0));
  return (1.0 - sin(pi * z / 2.0) + alpha * (1.0 + rho_r)) / (2.0 * (1.0 + alpha));
}

static uint64_t mix64(uint64_t x)
{
  x ^= x >> 30;
  x *= UINT64_C(0xbf58476d1ce4e5b9);
  x ^= x >> 27;
  x *= UINT64_C(0x94d049bb133111eb);
  return x ^ (x >> 31);
}

static double lattice_value(uint64_t seed, int64_t i, int64_t j, int64_t k)
{
  uint64_t h = mix64(seed ^ mix64((uint64_t)i * 73856093u ^ mix64((uint64_t)j * 19349663u ^
                                                                   mix64((uint64_t)k * 83492791u))));
  return (double)(h >> 11) / 9007199254740992.0;
}

/* Trilinear value noise on a lattice of the given cell size, in [0,1]. */
static double value_noise(uint64_t seed, double x, double y, double z, double cell)
{
  x /= cell, y /= cell, z /= cell;
  double fx = floor(x), fy = floor(y), fz = floor(z);
  double tx = x - fx, ty = y - fy, tz = z - fz;
  int64_t i = (int64_t)fx, j = (int64_t)fy, k = (int64_t)fz;
  double v = 0;
  for (int c = 0; c < 8; c++) {
    int dx = c & 1, dy = (c >> 1) & 1, dz = c >> 2;
    double w = (dx ? tx : 1 - tx) * (dy ? ty : 1 - ty) * (dz ? tz : 1 - tz);
    v += w * lattice_value(seed, i + dx, j + dy, k + dz);
  }
  return v;
}

static double sphere_shells(const uint32_t d[3], double x, double y, double z)
{
  double half = 0.5 * fmin(d[0], fmin(d[1], d[2]));
  double dx = (x - 0.5 * d[0]) / half, dy = (y - 0.5 * d[1]) / half, dz = (z - 0.5 * d[2]) / half;
  double r = sqrt(dx * dx + dy * dy + dz * dz);
  if (r >= 1.0) return 0.0;
  return 4000.0 * (0.5 + 0.5 * cos(2.0 * 3.14159265358979323846 * 4.0 * r)) * (1.0 - 0.5 * r);
}

static int generate_slices(Generator *g, void *dst, uint32_t nz)
{
  const uint32_t nx = g->dims[0], ny = g->dims[1];
  size_t i = 0;
  for (uint32_t k = g->next_z; k < g->next_z + nz; k++)
    for (uint32_t y = 0; y < ny; y++)
      for (uint32_t x = 0; x < nx; x++, i++) {
        double cx = x + 0.5, cy = y + 0.5, cz = k + 0.5;
        if (g->kind == GEN_MARSCHNER_LOBB) {
          ((float *)dst)[i] = (float)marschner_lobb(2 * cx / nx - 1, 2 * cy / ny - 1, 2 * cz / g->dims[2] - 1);
        } else if (g->kind == GEN_SPHERE_SHELLS) {
          ((uint16_t *)dst)[i] = (uint16_t)lrint(sphere_shells(g->dims, cx, cy, cz));
        } else {
          double v = 0.7 * value_noise(g->seed, cx, cy, cz, 16.0) +
                     0.3 * value_noise(g->seed + 1, cx, cy, cz, 4.0);
          ((uint16_t *)dst)[i] = (uint16_t)lrint(65535.0 * v);
        }
      }
  return LC_OK;
}

/* ---- upscale ---- */

/* Makes inner slice z (clamped) available in one of the two cached slabs. */
static int upscale_fetch(Generator *g, int64_t z, double **out, lc_Err *err)
{
  const lc_SourceInfo *in = &g->inner->info;
  z = z < 0 ? 0 : (z >= in->dims[2] ? in->dims[2] - 1 : z);
  for (int s = 0; s < 2; s++)
    if (g->slab_z[s] == z) {
      *out = g->slab[s];
      return LC_OK;
    }
  if (z < g->inner->next_z) {
    int rc = lc_source_rewind(g->inner, err);
    if (rc != LC_OK) return rc;
  }
  int victim = g->slab_z[0] < g->slab_z[1] ? 0 : 1;
  size_t n = (size_t)in->dims[0] * in->dims[1];
  while (g->inner->next_z <= z) {
    int rc = lc_source_read(g->inner, g->inner_raw, 1, err);
    if (rc != LC_OK) return rc;
  }
  for (size_t i = 0; i < n; i++) g->slab[victim][i] = lc_voxel_get(g->inner_raw, in->type, i);
  g->slab_z[victim] = z;
  *out = g->slab[victim];
  return LC_OK;
}

static void store_value(void *dst, lc_VoxelType t, size_t i, double v)
{
  switch (t) {
  case LC_U8: ((uint8_t *)dst)[i] = (uint8_t)lrint(v); break;
  case LC_I8: ((int8_t *)dst)[i] = (int8_t)lrint(v); break;
  case LC_U16: ((uint16_t *)dst)[i] = (uint16_t)lrint(v); break;
  case LC_I16: ((int16_t *)dst)[i] = (int16_t)lrint(v); break;
  case LC_U32: ((uint32_t *)dst)[i] = (uint32_t)llrint(v); break;
  case LC_I32: ((int32_t *)dst)[i] = (int32_t)llrint(v); break;
  case LC_F32: ((float *)dst)[i] = (float)v; break;
  }
}

/* Source coordinate of output cell centre i, clamped to the source's cell centres. */
static void upscale_coord(uint32_t i, uint32_t out_n, uint32_t in_n, int64_t *i0, double *t)
{
  double x = (i + 0.5) * (double)in_n / out_n - 0.5;
  if (x < 0) x = 0;
  if (x > in_n - 1) x = in_n - 1;
  *i0 = (int64_t)floor(x);
  if (*i0 >= (int64_t)in_n - 1) *i0 = in_n > 1 ? in_n - 2 : 0;
  *t = in_n > 1 ? x - *i0 : 0.0;
}

static int upscale_slices(Generator *g, void *dst, uint32_t nz, lc_Err *err)
{
  const lc_SourceInfo *in = &g->inner->info;
  const uint32_t inx = in->dims[0], iny = in->dims[1];
  size_t i = 0;
  for (uint32_t k = g->next_z; k < g->next_z + nz; k++) {
    int64_t z0;
    double tz, *a, *b;
    upscale_coord(k, g->dims[2], in->dims[2], &z0, &tz);
    int rc = upscale_fetch(g, z0, &a, err);
    if (rc == LC_OK) rc = upscale_fetch(g, z0 + 1, &b, err);
    if (rc != LC_OK) return rc;
    for (uint32_t y = 0; y < g->dims[1]; y++) {
      int64_t y0;
      double ty;
      upscale_coord(y, g->dims[1], iny, &y0, &ty);
      int64_t y1 = iny > 1 ? y0 + 1 : y0;
      for (uint32_t x = 0; x < g->dims[0]; x++, i++) {
        int64_t x0;
        double tx;
        upscale_coord(x, g->dims[0], inx, &x0, &tx);
        int64_t x1 = inx > 1 ? x0 + 1 : x0;
        double v = 0;
        for (int s = 0; s < 2; s++) {
          const double *p = s ? b : a;
          double row0 = p[y0 * inx + x0] * (1 - tx) + p[y0 * inx + x1] * tx;
          double row1 = p[y1 * inx + x0] * (1 - tx) + p[y1 * inx + x1] * tx;
          v += (s ? tz : 1 - tz) * (row0 * (1 - ty) + row1 * ty);
        }
        store_value(dst, in->type, i, v);
      }
    }
  }
  return LC_OK;
}

static int gen_read(void *self, void *dst, uint32_t nz, lc_Err *err)
{
  Generator *g = self;
  int rc = g->kind == GEN_UPSCALE ? upscale_slices(g, dst, nz, err) : generate_slices(g, dst, nz);
  if (rc == LC_OK) g->next_z += nz;
  return rc;
}

static int gen_rewind(void *self, lc_Err *err)
{
  (void)err;
  Generator *g = self;
  g->next_z = 0;
  return LC_OK;
}

static void gen_close(void *self)
{
  Generator *g = self;
  if (!g) return;
  lc_source_close(g->inner);
  free(g->inner_raw);
  free(g->slab[0]);
  free(g->slab[1]);
  free(g);
}

static const lc_SourceOps gen_ops = {gen_read, gen_rewind, gen_close};

/* Parses "X,Y,Z" (or one N for a cube when cube is set); returns the characters used or -1. */
static int parse_dims(const char *s, int cube, uint64_t d[3])
{
  unsigned long long a, b, c;
  int used = 0;
  if (sscanf(s, "%llu,%llu,%llu%n", &a, &b, &c, &used) == 3) {
    d[0] = a, d[1] = b, d[2] = c;
    return used;
  }
  if (cube && sscanf(s, "%llu%n", &a, &used) == 1) {
    d[0] = d[1] = d[2] = a;
    return used;
  }
  return -1;
}

static int open_upscale(const char *spec, const char *args, Generator *g, lc_SourceInfo *info,
                        lc_Err *err)
{
  char *end;
  double factor = strtod(args, &end);
  if (end == args || *end != ':' || !(factor >= 1.0 && factor <= 64.0))
    return lc_fail(err, LC_E_USAGE, "%s: expected gen:upscale:FACTOR:FILE with FACTOR in 1..64", spec);
  g->inner = lc_source_open(end + 1, NULL, err);
  if (!g->inner) return err ? err->code : LC_E_IO;
  const lc_SourceInfo *in = &g->inner->info;
  uint64_t d[3];
  for (int a = 0; a < 3; a++) d[a] = (uint64_t)llround(in->dims[a] * factor);
  int rc = lc_check_dims(spec, d, err);
  if (rc != LC_OK) return rc;
  size_t n = (size_t)in->dims[0] * in->dims[1];
  g->inner_raw = malloc(lc_source_slice_bytes(in));
  g->slab[0] = malloc(n * sizeof(double));
  g->slab[1] = malloc(n * sizeof(double));
  if (!g->inner_raw || !g->slab[0] || !g->slab[1]) return lc_fail(err, LC_E_NOMEM, "%s: out of memory", spec);
  g->slab_z[0] = g->slab_z[1] = -1;
  info->type = in->type;
  info->value_scale = in->value_scale;
  info->value_offset = in->value_offset;
  for (int a = 0; a < 3; a++) {
    g->dims[a] = (uint32_t)d[a];
    info->spacing[a] = in->spacing[a] * in->dims[a] / (double)d[a];
  }
  /* the same box in world: each axis's step shrinks, voxel 0's centre moves toward the corner */
  info->oriented = in->oriented;
  info->space = in->space;
  for (int r = 0; r < 3; r++) {
    info->origin[r] = in->origin[r];
    for (int a = 0; a < 3; a++) {
      info->affine[r][a] = in->affine[r][a] * in->dims[a] / (double)d[a];
      info->origin[r] += 0.5 * (info->affine[r][a] - in->affine[r][a]);
    }
  }
  return LC_OK;
}

lc_Source *lc_source_open_generator(const char *spec, lc_Err *err)
{
  Generator *g = calloc(1, sizeof *g);
  lc_Source *s = calloc(1, sizeof *s);
  lc_SourceInfo info = {.value_scale = 1.0, .spacing = {1, 1, 1}};
  snprintf(info.name, sizeof info.name, "%s", spec);
  snprintf(info.format, sizeof info.format, "generator");
  if (!g || !s) {
    lc_fail(err, LC_E_NOMEM, "%s: out of memory", spec);
    goto fail;
  }
  const char *body = spec + 4;
  uint64_t d[3] = {0, 0, 0};
  int used;
  if (strncmp(body, "upscale:", 8) == 0) {
    g->kind = GEN_UPSCALE;
    if (open_upscale(spec, body + 8, g, &info, err) != LC_OK) goto fail;
  } else {
    if (strncmp(body, "marschner-lobb:", 15) == 0) {
      g->kind = GEN_MARSCHNER_LOBB, info.type = LC_F32;
      used = parse_dims(body + 15, 1, d);
      body += 15;
    } else if (strncmp(body, "sphere-shells:", 14) == 0) {
      g->kind = GEN_SPHERE_SHELLS, info.type = LC_U16;
      used = parse_dims(body + 14, 0, d);
      body += 14;
    } else if (strncmp(body, "noise:", 6) == 0) {
      g->kind = GEN_NOISE, info.type = LC_U16;
      used = parse_dims(body + 6, 0, d);
      body += 6;
    } else {
      lc_fail(err, LC_E_USAGE, "%s: unknown generator (marschner-lobb:N, sphere-shells:X,Y,Z, "
              "noise:X,Y,Z[:seed], upscale:FACTOR:FILE)", spec);
      goto fail;
    }
    unsigned long long seed = 1;
    if (used < 0 || (body[used] != '\0' &&
                     !(g->kind == GEN_NOISE && sscanf(body + used, ":%llu", &seed) == 1))) {
      lc_fail(err, LC_E_USAGE, "%s: bad generator size", spec);
      goto fail;
    }
    if (lc_check_dims(spec, d, err) != LC_OK) goto fail;
    g->seed = seed;
    for (int a = 0; a < 3; a++) g->dims[a] = (uint32_t)d[a];
  }
  memcpy(info.dims, g->dims, sizeof info.dims);
  s->info = info;
  s->ops = &gen_ops;
  s->self = g;
  return s;
fail:
  gen_close(g);
  free(s);
  return NULL;
}
