/* The OpenCL ray caster: a renderer owns a device, its compiled kernels (one
   program per stored voxel type, built on first use) and a residency
   (resident.c) that keeps the atlas across frames; per frame it bakes the TF,
   marks the blocks that are empty under it, fills the frame parameters and
   launches the kernel. */
#include "lodcast.h"

#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../kernels/lc_shared.h"
#include "brickfile.h"
#include "camera.h"
#include "clcontext.h"
#include "clock.h"
#include "progress.h"
#include "render.h"
#include "resident.h"
#include "space.h"
#include "stream.h"
#include "tf.h"

_Static_assert(sizeof(lc_FrameParams) == 6 * 16 + 8 * 4 + 2 * 16 + 12 * 4 + 20 * 4 + 2 * 16, "lc_FrameParams layout");
_Static_assert(offsetof(lc_FrameParams, dims) == 128, "lc_FrameParams.dims offset");
_Static_assert(offsetof(lc_FrameParams, width) == 160, "lc_FrameParams.width offset");
_Static_assert(offsetof(lc_FrameParams, grad_to_world) == 208, "lc_FrameParams.grad_to_world offset");

struct lc_Renderer {
  lc_CLContext cl;
  char device[520];
  char *source;                 /* lc_shared.h + raycast.cl */
  cl_program program[2][2];     /* [plain, gradients] per stored type ([0] uchar, [1] ushort); each
                                   built on first use, so unshaded frames never build the gradient one */
  cl_kernel kernel[2][2];
  cl_kernel packet_kernel[2];   /* raycast_packet per stored type, in program[0][i] when packet > 1 */
  int packet;                   /* rays per work item in NB frames without gradients */
  cl_program preint_program[2][2]; /* -DLC_PREINT builds, [plain, gradients] per stored type, on first
                                   use (one ray per work item: packets look up the plain tables) */
  cl_kernel preint_kernel[2][2];
  lc_Resident *resident;
  lc_StreamConfig stream_cfg;
  lc_Stream *stream;            /* of the volume rendered last, whose brick it retains */
  lc_Brick *streamed;
  lc_StreamStats last;          /* the stream's counters after the previous frame */
  int no_shortcuts;             /* lc_renderer_set_shortcuts(r, 0): the general path (tests) */
  /* what an unchanged frame reuses: the TF tables, and the blocks' upload priorities
     (per row-major block) for the eye at priority_eye in the brick priority_brick */
  lc_TfBake baked;
  double *priority, priority_eye[3];
  uint64_t priority_brick;      /* 0: none */
  uint64_t *skip;               /* the last frame's skip masks (per row-major block), which hold
                                   while its TF tables and resident blocks do */
  uint32_t skip_blocks;         /* their count; 0: none to reuse */
  float visible_lo[3], visible_hi[3]; /* and the box around the blocks they do not skip whole */
  int no_caching;               /* lc_renderer_set_caching(r, 0): nothing reused (tests, benchmarks) */
};

void lc_renderer_set_shortcuts(lc_Renderer *r, int on) { r->no_shortcuts = !on; }
void lc_renderer_set_caching(lc_Renderer *r, int on) { r->no_caching = !on; }

/* Drops the plain programs (the gradient ones never hold the packet kernel). */
static void release_plain_kernels(lc_Renderer *r)
{
  for (int i = 0; i < 2; i++) {
    if (r->packet_kernel[i]) clReleaseKernel(r->packet_kernel[i]);
    if (r->kernel[0][i]) clReleaseKernel(r->kernel[0][i]);
    if (r->program[0][i]) clReleaseProgram(r->program[0][i]);
    r->packet_kernel[i] = r->kernel[0][i] = NULL;
    r->program[0][i] = NULL;
  }
}

/* CPUs get packets: PoCL keeps one ray per work item in scalar registers, while
   a packet's lanes fill its SIMD registers; GPUs already run a work group's
   rays in lockstep, and take one ray per work item. */
static int default_packet(const lc_Renderer *r) { return r->cl.type & CL_DEVICE_TYPE_CPU ? LC_PACKET_CPU : 1; }

/* A packet's tile of pixels, as square as it can be (4x4 for 16): nearby rays
   cross the same blocks and stop at much the same depth, so lanes idle less. */
static int packet_rows(int packet)
{
  int rows = 1;
  while (4 * rows * rows <= packet) rows *= 2;
  return rows;
}

void lc_renderer_set_packet(lc_Renderer *r, int width)
{
  int want = width == 2 || width == 4 || width == 8 || width == 16 ? width : width == 1 ? 1 : default_packet(r);
  if (want == r->packet) return;
  release_plain_kernels(r);
  r->packet = want;
}

static char *read_text(const char *path, lc_Err *err)
{
  FILE *f = fopen(path, "rb");
  if (!f) {
    lc_fail(err, LC_E_IO, "%s: cannot open kernel source", path);
    return NULL;
  }
  fseek(f, 0, SEEK_END);
  long n = ftell(f);
  fseek(f, 0, SEEK_SET);
  char *text = n >= 0 && n < (1 << 24) ? malloc((size_t)n + 1) : NULL;
  if (!text || fread(text, 1, (size_t)n, f) != (size_t)n) {
    free(text);
    fclose(f);
    lc_fail(err, LC_E_IO, "%s: cannot read kernel source", path);
    return NULL;
  }
  text[n] = '\0';
  fclose(f);
  return text;
}

/* The kernel source: the shared header, then the kernel (whose #line keeps
   compiler messages pointing into raycast.cl). */
static char *load_kernel_source(const char *dir, lc_Err *err)
{
  char path[4200];
  if (!dir || !*dir) {
    lc_fail(err, LC_E_USAGE, "no kernels folder given");
    return NULL;
  }
  snprintf(path, sizeof path, "%s/lc_shared.h", dir);
  char *shared = read_text(path, err);
  snprintf(path, sizeof path, "%s/raycast.cl", dir);
  char *kernel = shared ? read_text(path, err) : NULL;
  char *all = kernel ? malloc(strlen(shared) + strlen(kernel) + 2) : NULL;
  if (all) sprintf(all, "%s\n%s", shared, kernel);
  else if (kernel) lc_fail(err, LC_E_NOMEM, "out of memory");
  free(shared);
  free(kernel);
  return all;
}

lc_Renderer *lc_renderer_new(const lc_RendererConfig *cfg, lc_Err *err)
{
  lc_Renderer *r = calloc(1, sizeof *r);
  if (!r) {
    lc_fail(err, LC_E_NOMEM, "out of memory");
    return NULL;
  }
  if (!(r->source = load_kernel_source(cfg->kernel_dir, err))) goto fail;
  if (lc_cl_open(&r->cl, cfg->device, err) != LC_OK) goto fail;
  if (!(r->resident = lc_resident_new(&r->cl))) {
    lc_fail(err, LC_E_NOMEM, "out of memory");
    goto fail;
  }
  r->stream_cfg = lc_stream_defaults();
  if (cfg->cache_mb > 0) r->stream_cfg.cache_bytes = (uint64_t)(cfg->cache_mb * (1 << 20));
  r->stream_cfg.io_threads = cfg->io_threads;
  snprintf(r->device, sizeof r->device, "%s / %s", r->cl.platform_name, r->cl.device_name);
  r->packet = default_packet(r);
  if (cfg->verbose) fprintf(stderr, "lodcast: OpenCL device: %s\n", r->device);
  return r;
fail:
  lc_renderer_free(r);
  return NULL;
}

void lc_renderer_free(lc_Renderer *r)
{
  if (!r) return;
  lc_resident_free(r->resident);
  lc_tf_bake_free(&r->baked);
  free(r->priority);
  free(r->skip);
  lc_stream_free(r->stream);
  lc_brick_close(r->streamed);
  release_plain_kernels(r);
  for (int i = 0; i < 2; i++) {
    if (r->kernel[1][i]) clReleaseKernel(r->kernel[1][i]);
    if (r->program[1][i]) clReleaseProgram(r->program[1][i]);
    for (int g = 0; g < 2; g++) {
      if (r->preint_kernel[g][i]) clReleaseKernel(r->preint_kernel[g][i]);
      if (r->preint_program[g][i]) clReleaseProgram(r->preint_program[g][i]);
    }
  }
  lc_cl_close(&r->cl);
  free(r->source);
  free(r);
}

const char *lc_renderer_device(const lc_Renderer *r) { return r->device; }

/* The pre-integrated kernel for the stored type, with gradients or without. */
static cl_kernel preint_kernel_for(lc_Renderer *r, int i, int g, lc_Err *err)
{
  if (r->preint_kernel[g][i]) return r->preint_kernel[g][i];
  char options[128];
  snprintf(options, sizeof options, "-DLC_ATLAS_T=%s -cl-fast-relaxed-math%s -DLC_PREINT -DLC_PACKET=1",
           i ? "ushort" : "uchar", g ? " -DLC_GRADIENTS" : "");
  if (lc_cl_build(&r->cl, r->source, options, &r->preint_program[g][i], err) != LC_OK) return NULL;
  cl_int status;
  r->preint_kernel[g][i] = clCreateKernel(r->preint_program[g][i], "raycast", &status);
  if (lc_cl_check(status, "clCreateKernel", err) != LC_OK) return NULL;
  return r->preint_kernel[g][i];
}

/* The kernel for the stored type, with gradients (lighting, gradient opacity)
   or without, with pre-integrated TF tables or the plain ones; NB and II
   frames without gradients or pre-integration take the packet kernel when r
   casts packets (*packet: the rays per work item of the kernel returned). */
static cl_kernel kernel_for(lc_Renderer *r, lc_VoxelType stored, int gradients, int preint, int *packet,
                            lc_Err *err)
{
  int i = stored == LC_U16, g = gradients != 0, packets = !g && r->packet > 1;
  *packet = 1;
  if (preint) return preint_kernel_for(r, i, g, err);
  if (!r->kernel[g][i]) {
    char options[128];
    snprintf(options, sizeof options, "-DLC_ATLAS_T=%s -cl-fast-relaxed-math%s -DLC_PACKET=%d -DLC_PACKET_ROWS=%d",
             i ? "ushort" : "uchar", g ? " -DLC_GRADIENTS" : "", packets ? r->packet : 1, packet_rows(r->packet));
    if (lc_cl_build(&r->cl, r->source, options, &r->program[g][i], err) != LC_OK) return NULL;
    cl_int status;
    r->kernel[g][i] = clCreateKernel(r->program[g][i], "raycast", &status);
    if (lc_cl_check(status, "clCreateKernel", err) != LC_OK) return NULL;
    if (packets) {
      r->packet_kernel[i] = clCreateKernel(r->program[g][i], "raycast_packet", &status);
      if (lc_cl_check(status, "clCreateKernel", err) != LC_OK) return NULL;
    }
  }
  *packet = packets ? r->packet : 1;
  return *packet > 1 ? r->packet_kernel[i] : r->kernel[g][i];
}

static double ms_since(double t) { return 1000.0 * (lc_now() - t); }

static double dot3(const double a[3], const double b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

/* The camera in voxel units, worked out in double (lc_shared.h, start_dist):
   a far eye is replaced by a start near the volume, so the kernel's float
   positions are as exact at 1e12 voxels as beside the volume. */
static void fill_rays(lc_FrameParams *fp, const lc_BrickHeader *h, const lc_CameraBasis *cam)
{
  double f[3], n[3], eye[3], right[3], up[3], centre[3], half_diagonal = 0;
  lc_Space space; /* world (patient) -> voxel units: any affine, the kernel is linear in them */
  lc_space_from_header(h, &space);
  lc_space_vector_to_cell(&space, cam->f, f);
  lc_space_vector_to_cell(&space, cam->r, right);
  lc_space_vector_to_cell(&space, cam->u, up);
  lc_space_to_cell(&space, cam->eye, eye);
  for (int a = 0; a < 3; a++) {
    fp->forward[a] = (float)f[a];
    fp->right[a] = (float)right[a];
    fp->up[a] = (float)up[a];
    centre[a] = 0.5 * h->dims[a];
    half_diagonal += centre[a] * centre[a];
  }
  const double fn = sqrt(dot3(f, f)), R = sqrt(half_diagonal) + 1.0;
  double from_centre[3];
  for (int a = 0; a < 3; a++) {
    n[a] = f[a] / fn;
    fp->normal[a] = (float)n[a];
    from_centre[a] = eye[a] - centre[a];
  }
  const double dist = -dot3(from_centre, n); /* the eye's distance before the centre, along n */
  for (int a = 0; a < 3; a++)
    fp->start[a] = (float)(dist > R ? centre[a] + (from_centre[a] + dist * n[a]) - R * n[a] : eye[a]);
  fp->start_dist = dist > R ? (float)(dist - R) : 0.0f;
}

/* What the gradient build reads (lc_shared.h); scale is the stored value's to
   the normalised one. */
static void fill_gradients(lc_FrameParams *fp, const lc_BrickHeader *h, const lc_RenderOptions *opt, double scale)
{
  double g[9];
  lc_gradient_to_world(h, g);
  for (int row = 0; row < 3; row++)
    for (int col = 0; col < 3; col++) fp->grad_to_world[4 * row + col] = (float)g[3 * row + col];
  const lc_Shading *sh = &opt->shading;
  fp->lighting = sh->on != 0;
  fp->shading[0] = (float)sh->ambient;
  fp->shading[1] = (float)sh->diffuse;
  fp->shading[2] = (float)sh->specular;
  fp->shading[3] = (float)sh->shininess;
  fp->gradient_opacity = opt->gradient_opacity.on != 0;
  fp->gradient_range[0] = (float)opt->gradient_opacity.lo;
  fp->gradient_range[1] = (float)opt->gradient_opacity.hi;
  fp->data_scale = (float)(scale * (h->value_max - h->value_min));
  fp->step_voxels = (float)opt->step;
}

static void fill_params(lc_FrameParams *fp, const lc_BrickHeader *h, const lc_RenderOptions *opt,
                        const lc_CameraBasis *cam)
{
  memset(fp, 0, sizeof *fp);
  fill_rays(fp, h, cam);
  for (int a = 0; a < 3; a++) {
    fp->background[a] = (float)opt->background[a];
    fp->dims[a] = h->dims[a];
    fp->grid[a] = h->grid[a];
  }
  fp->tan_half_fov = (float)cam->tan_half_fov;
  fp->half_height = (float)cam->half_height;
  fp->aspect = (float)opt->width / (float)opt->height;
  fp->step_world = (float)lc_render_step_world(opt, h);
  fp->ert = (float)opt->ert;
  double scale, bias;
  lc_brick_normalise_coeffs(h, &scale, &bias);
  fp->value_scale = (float)scale;
  fp->value_bias = (float)bias;
  fp->width = opt->width;
  fp->height = opt->height;
  fp->block = h->block;
  fp->ortho = (lc_u32)cam->ortho;
  fp->sampling = opt->sampling == LC_II ? LC_SAMPLING_II : LC_SAMPLING_NB;
  fp->tf_size = opt->preintegrate ? LC_PREINT_SIZE : opt->tf_size;
  fp->shortcuts = 1;
  fp->adaptive = opt->adaptive != 0;
  fp->max_samples = LC_MAX_SAMPLES_PER_RAY;
  fp->jitter = opt->jitter != 0;
  fill_gradients(fp, h, opt, scale);
}

/* Stored value v's index among the header's values, clamped (a damaged brick
   may hold values outside them). */
static uint32_t value_index(const lc_BrickHeader *h, uint32_t values, uint32_t v)
{
  return v <= h->stored_min ? 0 : (v - h->stored_min < values ? v - h->stored_min : values - 1);
}

/* skip[i] bit c = 1 when every baked TF entry that a value reconstruction in
   cell c of block i can mix (lc_resident_cell_reach) has zero opacity; `slack`
   entries on each side cover the interpolation of the table the kernel reads
   (one for the plain one; a pre-integrated one's cell is wider). Per stored
   value, the count of visible entries below the first entry a range from it
   reaches and up to the last one a range to it reaches make each cell two
   lookups. Returns LC_E_NOMEM when the counts cannot be had. */
static int classify_cells(const lc_BrickHeader *h, const lc_Resident *res, const float *table, uint32_t size,
                          int slack, uint64_t *skip, lc_Err *err)
{
  const uint32_t values = h->stored_max - h->stored_min + 1;
  uint32_t *visible = malloc(sizeof *visible * ((size_t)size + 1)); /* visible[e]: entries < e with alpha > 0 */
  uint32_t *below = malloc(sizeof *below * values), *upto = malloc(sizeof *upto * values);
  if (!visible || !below || !upto) {
    free(visible);
    free(below);
    free(upto);
    return lc_fail(err, LC_E_NOMEM, "out of memory");
  }
  visible[0] = 0;
  for (uint32_t e = 0; e < size; e++) visible[e + 1] = visible[e] + (table[4 * e + 3] != 0.0f);
  for (uint32_t v = 0; v < values; v++) {
    const double x = lc_brick_normalise(h, h->stored_min + v) * (size - 1);
    const int first = (int)floor(x) - slack, last = (int)ceil(x) + slack;
    below[v] = visible[first < 0 ? 0 : first];
    upto[v] = visible[(last > (int)size - 1 ? (int)size - 1 : last) + 1];
  }
  const lc_CellRanges *reach = lc_resident_cell_reach(res);
  for (uint32_t i = 0; i < h->nblocks; i++) {
    uint64_t mask = 0;
    for (uint32_t c = 0; c < LC_CELLS; c++)
      mask |= (uint64_t)(upto[value_index(h, values, reach[i].hi[c])] <= below[value_index(h, values, reach[i].lo[c])])
              << c;
    skip[i] = mask;
  }
  free(visible);
  free(below);
  free(upto);
  return LC_OK;
}

void lc_render_visible_box(const lc_BrickHeader *h, const uint64_t *skip, float lo[3], float hi[3])
{
  uint32_t first[3] = {UINT32_MAX, UINT32_MAX, UINT32_MAX}, past[3] = {0, 0, 0};
  for (uint32_t i = 0, z = 0; z < h->grid[2]; z++)
    for (uint32_t y = 0; y < h->grid[1]; y++)
      for (uint32_t x = 0; x < h->grid[0]; x++, i++) {
        if (skip[i] == UINT64_MAX) continue;
        const uint32_t b[3] = {x, y, z};
        for (int a = 0; a < 3; a++) {
          first[a] = b[a] < first[a] ? b[a] : first[a];
          past[a] = b[a] + 1 > past[a] ? b[a] + 1 : past[a];
        }
      }
  for (int a = 0; a < 3; a++) {
    const uint32_t end = past[a] * h->block < h->dims[a] ? past[a] * h->block : h->dims[a];
    lo[a] = first[a] == UINT32_MAX ? 0.0f : (float)(first[a] * h->block);
    hi[a] = first[a] == UINT32_MAX ? 0.0f : (float)end;
  }
}

/* Per-row counts the kernel adds up, ROW_COUNTS rows of height each: all
   samples, the II samples that weighed 8 blocks, the rays that crossed the
   box, those stopped at the sample cap. A row's samples stay below 2^32:
   8192 rays of at most 2^18. */
enum { ROW_COUNTS = 4 };

/* The pixels whose rays can cross the volume's box (all of them with the
   shortcuts off): the others show the background, and no ray is cast for
   them. The box is the volume's, not the visible one, so that the count of
   rays that cross it stays whole. */
static lc_PixelRect volume_pixels(const lc_Renderer *r, const lc_BrickHeader *h, const lc_CameraBasis *cam,
                                  uint32_t width, uint32_t height)
{
  if (r->no_shortcuts) return (lc_PixelRect){0, 0, width, height};
  lc_Space space;
  lc_space_from_header(h, &space);
  double corners[8][3];
  for (int c = 0; c < 8; c++) {
    const double cell[3] = {c & 1 ? h->dims[0] : 0.0, c & 2 ? h->dims[1] : 0.0, c & 4 ? h->dims[2] : 0.0};
    lc_space_to_world(&space, cell, corners[c]);
  }
  return lc_camera_pixel_rect(cam, width, height, (const double(*)[3])corners, 8);
}

/* Casts the pixels of rect with k, one work item per tile of packet pixels
   (packet_rows(packet) rows high, tiles aligned to the image's corner), in
   bands of rows when a progress bar is to be shown (a launch has no progress
   of its own), else in one launch. Packets go in work groups of one: PoCL
   gives every work item of a larger group its own copy of the lane arrays on
   the thread's stack (15 MB for its default 32x128 group, which overflows it). */
static cl_int cast(lc_Renderer *r, cl_kernel k, int packet, lc_PixelRect rect, int progress)
{
  lc_Progress bar;
  lc_progress_begin_count(&bar, "render", "rows", 1.0, progress);
  const uint32_t tile_rows = (uint32_t)packet_rows(packet), tile_cols = (uint32_t)packet / tile_rows;
  const uint32_t bands = bar.enabled ? 16 : 1;
  const uint32_t first_row = rect.y0 / tile_rows * tile_rows, first_tile_col = rect.x0 / tile_cols;
  const uint32_t height = rect.y1 - first_row;
  const uint32_t rows = ((height + bands - 1) / bands + tile_rows - 1) / tile_rows * tile_rows;
  cl_int st = CL_SUCCESS;
  for (uint32_t y = first_row; y < rect.y1 && st == CL_SUCCESS; y += rows) {
    const uint32_t band = y + rows < rect.y1 ? rows : rect.y1 - y;
    size_t offset[2] = {first_tile_col, y / tile_rows};
    size_t global[2] = {(rect.x1 + tile_cols - 1) / tile_cols - first_tile_col, (band + tile_rows - 1) / tile_rows};
    size_t one[2] = {1, 1};
    st = clEnqueueNDRangeKernel(r->cl.queue, k, 2, offset, global, packet > 1 ? one : NULL, 0, NULL, NULL);
    if (st == CL_SUCCESS) st = clFinish(r->cl.queue);
    lc_progress_update(&bar, y + band - first_row, height);
  }
  lc_progress_end(&bar, height);
  return st;
}

/* The image's pixels outside rect: the background, as the kernel's
   pixel_colour makes it for a ray that adds nothing. */
static cl_int fill_background(lc_Renderer *r, cl_mem image, const lc_FrameParams *fp, lc_PixelRect rect)
{
  if (rect.x0 == 0 && rect.y0 == 0 && rect.x1 == fp->width && rect.y1 == fp->height) return CL_SUCCESS;
  uint8_t pixel[4] = {0, 0, 0, 255};
  for (int a = 0; a < 3; a++) {
    float c = fp->background[a] < 0.0f ? 0.0f : fp->background[a] > 1.0f ? 1.0f : fp->background[a];
    pixel[a] = (uint8_t)rintf(c * 255.0f); /* convert_uchar_sat_rte: to nearest, ties to even */
  }
  return clEnqueueFillBuffer(r->cl.queue, image, pixel, sizeof pixel, 0, (size_t)fp->width * fp->height * 4, 0,
                             NULL, NULL);
}

/* Sets the kernel's arguments and runs it (tf_table: tf_floats floats); the
   image and the per-row counts (ROW_COUNTS * height) come back in out and
   row_counts. */
static int run_kernel(lc_Renderer *r, cl_kernel k, int packet, const lc_FrameParams *fp, lc_PixelRect rect,
                      const float *tf_table, size_t tf_floats, const uint64_t *skip, uint32_t nblocks, int progress,
                      lc_Image *out, uint32_t *row_samples, double *ms_render, double *ms_readback, lc_Err *err)
{
  cl_int st = CL_SUCCESS;
  cl_context ctx = r->cl.context;
  cl_mem all[5] = {NULL, NULL, NULL, NULL, NULL};
  cl_mem params = clCreateBuffer(ctx, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, sizeof *fp, (void *)fp, &st);
  cl_mem tf = st == CL_SUCCESS ? clCreateBuffer(ctx, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR,
                                               sizeof(float) * tf_floats, (void *)tf_table, &st)
                                : NULL;
  cl_mem image = st == CL_SUCCESS ? clCreateBuffer(ctx, CL_MEM_WRITE_ONLY, (size_t)fp->width * fp->height * 4, NULL, &st) : NULL;
  cl_mem rows = st == CL_SUCCESS ? clCreateBuffer(ctx, CL_MEM_READ_WRITE | CL_MEM_COPY_HOST_PTR,
                                                 sizeof(uint32_t) * ROW_COUNTS * fp->height, row_samples, &st) : NULL;
  cl_mem skip_buf = st == CL_SUCCESS ? clCreateBuffer(ctx, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, sizeof *skip * nblocks,
                                                 (void *)skip, &st) : NULL;
  all[0] = params, all[1] = tf, all[2] = image, all[3] = rows, all[4] = skip_buf;
  int rc = lc_cl_check(st, "frame buffers", err);
  if (rc != LC_OK) goto done;
  cl_mem args[7] = {params, lc_resident_atlas(r->resident), lc_resident_table(r->resident), skip_buf, tf, image, rows};
  for (cl_uint i = 0; i < 7 && st == CL_SUCCESS; i++) st = clSetKernelArg(k, i, sizeof(cl_mem), &args[i]);
  if ((rc = lc_cl_check(st, "clSetKernelArg", err)) != LC_OK) goto done;
  double t = lc_now();
  if ((rc = lc_cl_check(fill_background(r, image, fp, rect), "clEnqueueFillBuffer", err)) != LC_OK) goto done;
  if (rect.x0 < rect.x1 && rect.y0 < rect.y1 &&
      (rc = lc_cl_check(cast(r, k, packet, rect, progress), "ray casting kernel", err)) != LC_OK)
    goto done;
  *ms_render = ms_since(t);
  t = lc_now();
  st = clEnqueueReadBuffer(r->cl.queue, image, CL_TRUE, 0, (size_t)fp->width * fp->height * 4, out->rgba, 0, NULL, NULL);
  if (st == CL_SUCCESS)
    st = clEnqueueReadBuffer(r->cl.queue, rows, CL_TRUE, 0, sizeof(uint32_t) * ROW_COUNTS * fp->height, row_samples,
                             0, NULL, NULL);
  rc = lc_cl_check(st, "reading the image back", err);
  *ms_readback = ms_since(t);
done:
  for (int i = 0; i < 5; i++)
    if (all[i]) clReleaseMemObject(all[i]);
  return rc;
}

/* The stream of b's bricks: the last one when b is the volume rendered last,
   else a new one (the old one is stopped first: between frames nothing holds
   its cache). The stream keeps a reference to b for its workers. */
static int stream_for(lc_Renderer *r, lc_Brick *b, lc_Err *err)
{
  if (r->streamed && lc_brick_id(r->streamed) == lc_brick_id(b)) return LC_OK;
  lc_stream_free(r->stream);
  lc_brick_close(r->streamed);
  r->stream = NULL;
  r->streamed = NULL;
  if (!(r->stream = lc_stream_new(b, &r->stream_cfg, err))) return err ? err->code : LC_E_NOMEM;
  lc_brick_retain(b);
  r->streamed = b;
  lc_stream_stats(r->stream, &r->last);
  return LC_OK;
}

/* Upload order: nearer blocks first (they cover more of the image). */
static void block_priorities(const lc_BrickHeader *h, const lc_CameraBasis *cam, double *priority)
{
  lc_Space space;
  lc_space_from_header(h, &space);
  for (uint32_t z = 0, i = 0; z < h->grid[2]; z++)
    for (uint32_t y = 0; y < h->grid[1]; y++)
      for (uint32_t x = 0; x < h->grid[0]; x++, i++) {
        const double cell[3] = {(x + 0.5) * h->block, (y + 0.5) * h->block, (z + 0.5) * h->block};
        double centre[3], d2 = 0;
        lc_space_to_world(&space, cell, centre);
        for (int a = 0; a < 3; a++) d2 += (centre[a] - cam->eye[a]) * (centre[a] - cam->eye[a]);
        priority[i] = 1.0 / (1.0 + sqrt(d2));
      }
}

/* The priorities of the frame's blocks, computed when the brick or the eye
   (all they depend on) changed; NULL when out of memory. */
static const double *frame_priorities(lc_Renderer *r, const lc_Brick *b, const lc_CameraBasis *cam)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  if (!r->no_caching && r->priority_brick == lc_brick_id(b) && memcmp(r->priority_eye, cam->eye, sizeof cam->eye) == 0)
    return r->priority;
  free(r->priority);
  r->priority_brick = 0;
  if (!(r->priority = malloc(sizeof *r->priority * h->nblocks))) return NULL;
  block_priorities(h, cam, r->priority);
  r->priority_brick = lc_brick_id(b);
  memcpy(r->priority_eye, cam->eye, sizeof cam->eye);
  return r->priority;
}

/* Requests for the frames to come, each frame below the one before it and all
   below the current frame's (whose priorities are in (0, 1]); a level the
   current frame wants anyway is not asked for twice. At most nblocks. */
static uint32_t prefetch_requests(const lc_Brick *b, const lc_RenderOptions *opt, const uint8_t *levels,
                                  double *scratch, lc_StreamRequest *out, lc_Err *err)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  uint32_t n = 0;
  for (uint32_t k = 0; k < opt->nprefetch && n < h->nblocks; k++) {
    const lc_Prefetch *p = &opt->prefetch[k];
    lc_CameraBasis cam;
    if (lc_camera_basis(&p->camera, &cam, err) != LC_OK) return UINT32_MAX;
    block_priorities(h, &cam, scratch);
    for (uint32_t i = 0; i < h->nblocks && n < h->nblocks; i++) {
      uint8_t l = p->levels[i];
      if (l >= h->levels || l == levels[i]) continue; /* culled (LC_LEVEL_CULLED), or wanted now */
      out[n++] = (lc_StreamRequest){{lc_brick_entry_of(b, i), l}, scratch[i] - 1.0 - (double)k};
    }
  }
  return n;
}

/* What the frame cost the stream: counter differences since the previous frame. */
static void stream_frame_stats(lc_Renderer *r, const lc_ResidentStats *rs, uint32_t nblocks, lc_StreamFrameStats *out)
{
  lc_StreamStats now;
  lc_stream_stats(r->stream, &now);
  *out = (lc_StreamFrameStats){
      .bytes_read = now.bytes_read - r->last.bytes_read,
      .cache_hits = now.cache.hits - r->last.cache.hits,
      .cache_misses = now.cache.misses - r->last.cache.misses,
      .blocks_uploaded = rs->blocks_uploaded,
      .upload_writes = rs->writes,
      .bytes_uploaded = rs->bytes_uploaded,
      .table_writes = rs->table_writes,
      .ms_wait_io = now.ms_wait - r->last.ms_wait,
      .atlas_fill = rs->atlas_bytes ? (double)rs->atlas_used / (double)rs->atlas_bytes : 0,
      .atlas_fragmentation = rs->fragmentation,
      .bricks_moved = rs->bricks_moved,
      .bytes_moved = rs->bytes_moved,
      .wanted_fraction = nblocks ? (double)rs->at_wanted / nblocks : 1,
      .cache_bytes = now.cache.bytes + now.pinned_bytes};
  r->last = now;
}

/* Makes the frame's levels resident, reading through the stream. */
static int make_resident(lc_Renderer *r, lc_Brick *b, const lc_RenderOptions *opt, const lc_CameraBasis *cam,
                         const uint8_t *levels, const uint8_t *culled, lc_RenderStats *st, lc_Err *err)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  const double *priority = frame_priorities(r, b, cam);
  double *scratch = opt->nprefetch ? malloc(sizeof *scratch * h->nblocks) : NULL;
  lc_StreamRequest *ahead = opt->nprefetch ? malloc(sizeof *ahead * h->nblocks) : NULL;
  int rc = priority && ((scratch && ahead) || !opt->nprefetch) ? stream_for(r, b, err)
                                                               : lc_fail(err, LC_E_NOMEM, "out of memory");
  uint32_t nahead = rc == LC_OK ? prefetch_requests(b, opt, levels, scratch, ahead, err) : 0;
  lc_ResidentStats rs = {0};
  if (nahead == UINT32_MAX) rc = err ? err->code : LC_E_USAGE;
  if (rc == LC_OK) {
    const lc_ResidentFrame frame = {.wanted = levels, .culled = culled, .priority = priority, .progressive = opt->mode == LC_PROGRESSIVE,
                                    .prefetch = ahead, .nprefetch = nahead,
                                    .atlas_cap = opt->atlas_mb > 0 ? (uint64_t)(opt->atlas_mb * 1048576.0) : 0};
    rc = lc_resident_update(r->resident, b, r->stream, &frame, &rs, err);
  }
  free(scratch);
  free(ahead);
  if (rc != LC_OK) return rc;
  stream_frame_stats(r, &rs, h->nblocks, &st->stream);
  st->atlas_bytes = rs.atlas_bytes;
  st->atlas_rebuilt = rs.rebuilt;
  st->atlas_compacted = rs.compacted;
  st->atlas_reused = !rs.rebuilt && rs.blocks_uploaded == 0 && rs.table_writes == 0;
  return LC_OK;
}

int lc_render(lc_Renderer *r, lc_Brick *b, const lc_RenderOptions *asked, lc_Image **out,
              lc_RenderStats *stats, lc_Err *err)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  lc_RenderOptions sized = *asked; /* with the TF table's size for this volume */
  sized.tf_size = asked->tf ? lc_render_tf_size(asked, h) : asked->tf_size;
  const lc_RenderOptions *opt = &sized;
  lc_RenderStats st = {0};
  lc_CameraBasis cam;
  uint8_t *levels = NULL, *culled = NULL;
  uint32_t *row_samples = NULL;
  lc_Image *img = NULL;
  double t_start = lc_now(), t = t_start;
  *out = NULL;
  int rc = lc_render_check_options(opt, err);
  if (rc == LC_OK) rc = lc_render_check_step(opt, h, err);
  if (rc == LC_OK) rc = lc_camera_basis(&opt->camera, &cam, err);
  if (rc != LC_OK) return rc;
  int packet;
  cl_kernel k = kernel_for(r, h->stored_type, lc_render_needs_gradients(opt), opt->preintegrate, &packet,
                           err);
  if (!k) return err ? err->code : LC_E_IO;

  levels = malloc(h->nblocks);
  culled = malloc(h->nblocks);
  if (r->skip_blocks != h->nblocks) {
    free(r->skip);
    r->skip = malloc(sizeof *r->skip * h->nblocks);
    r->skip_blocks = 0;
  }
  uint64_t *skip = r->skip;
  const int tables = opt->adaptive ? (int)h->levels : 1;
  row_samples = calloc(ROW_COUNTS * (size_t)opt->height, sizeof *row_samples);
  img = lc_image_new(opt->width, opt->height, err);
  if (!levels || !culled || !skip || !row_samples || !img) {
    rc = img ? lc_fail(err, LC_E_NOMEM, "out of memory") : (err ? err->code : LC_E_NOMEM);
    goto done;
  }
  /* Culled blocks blend in II as a block at L0 would, and are skipped like transparent ones. */
  if ((rc = lc_render_levels(opt, b, levels, culled, st.blocks_per_level, &st.culled, err)) != LC_OK) goto done;
  st.ms_select = ms_since(t);

  t = lc_now();
  if ((rc = make_resident(r, b, opt, &cam, levels, culled, &st, err)) != LC_OK) goto done;
  /* Adaptive steps of 2^j base steps take table j, baked for that length;
     the plain tables also tell empty space under a pre-integrated frame (a
     segment between two transparent values of one interval is transparent). */
  if (r->no_caching) lc_tf_bake_free(&r->baked);
  const uint32_t preint_size = opt->preintegrate ? LC_PREINT_SIZE : 0;
  if ((rc = lc_tf_bake_cached(&r->baked, opt->tf, h->value_min, h->value_max, opt->step, opt->tf_size,
                              (uint32_t)tables, preint_size, &st.tf_reused, err)) != LC_OK)
    goto done;
  const float *tf_table = r->baked.table;
  /* The masks depend on the TF tables and on the resident blocks alone. */
  const int reuse = r->skip_blocks == h->nblocks && st.tf_reused && st.atlas_reused && !r->no_caching &&
                    !r->no_shortcuts;
  r->skip_blocks = 0;
  if (!reuse) {
    if (r->no_shortcuts) memset(skip, 0, sizeof *skip * h->nblocks);
    else if ((rc = classify_cells(h, r->resident, tf_table, opt->tf_size,
                                  preint_size ? (int)ceil((opt->tf_size - 1.0) / (preint_size - 1.0)) + 1 : 1, skip,
                                  err)) != LC_OK)
      goto done;
    /* Pre-integrated frames skip whole blocks only: a segment mixes the values
       between its two samples, and with cells of a quarter block that let
       pixels of the thin-shell test move by up to 24 dE76 against skipping
       nothing (whole blocks: none). */
    for (uint32_t i = 0; i < h->nblocks; i++)
      skip[i] = culled[i] || skip[i] == UINT64_MAX ? UINT64_MAX : preint_size ? 0 : skip[i];
    lc_render_visible_box(h, skip, r->visible_lo, r->visible_hi);
  }
  r->skip_blocks = r->no_shortcuts ? 0 : h->nblocks;
  st.ms_upload = ms_since(t);

  lc_FrameParams fp;
  fill_params(&fp, h, opt, &cam);
  fp.shortcuts = !r->no_shortcuts;
  memcpy(fp.visible_lo, r->visible_lo, sizeof r->visible_lo);
  memcpy(fp.visible_hi, r->visible_hi, sizeof r->visible_hi);
  const float *kernel_tf = preint_size ? r->baked.preint : tf_table;
  const size_t kernel_tf_floats = 4 * (size_t)tables * (preint_size ? preint_size * preint_size : opt->tf_size);
  rc = run_kernel(r, k, packet, &fp, volume_pixels(r, h, &cam, opt->width, opt->height), kernel_tf, kernel_tf_floats,
                  skip, h->nblocks, opt->progress, img, row_samples, &st.ms_render, &st.ms_readback, err);
  for (uint32_t y = 0; y < opt->height; y++) {
    st.samples += row_samples[y];
    st.samples_blended += row_samples[opt->height + y];
    st.rays_in_volume += row_samples[2 * opt->height + y];
    st.rays_capped += row_samples[3 * opt->height + y];
  }
  st.ms_total = ms_since(t_start);
done:
  free(levels);
  free(culled);
  free(row_samples);
  if (rc != LC_OK) {
    lc_image_free(img);
    return rc;
  }
  *out = img;
  if (stats) *stats = st;
  return LC_OK;
}
