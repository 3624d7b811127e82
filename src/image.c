/* 8-bit RGBA images in memory and their PNG form. This module alone talks to
   libpng; its errors are translated into lc_Err here. */
#include "lodcast.h"

#include <errno.h>
#include <math.h>
#include <png.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "atomic_file.h"

/* Fixed so that output bytes depend on the pixels only. */
enum { PNG_ZLIB_LEVEL = 6 };

/* What one libpng run and its callbacks share. */
typedef struct PngJob {
  png_structp png;
  png_infop info;
  const char *name;  /* the file (or "PNG encoder") that messages name */
  const char *what;  /* how libpng's own errors read: "corrupt PNG", ... */
  int code;          /* status a libpng failure reports */
  int own_msg;       /* msg was written by png_abort, not by libpng */
  char msg[400];
  FILE *file;        /* reading */
  lc_Image *img;     /* reading: the result, freed by the caller on failure */
  const lc_Image *src; /* writing */
  uint8_t *buf;      /* writing: the encoded bytes */
  size_t len, cap;
} PngJob;

static int side_ok(uint32_t n)
{
  return n >= 1 && n <= LC_MAX_IMAGE_SIDE;
}

lc_Image *lc_image_new(uint32_t w, uint32_t h, lc_Err *err)
{
  lc_Image *img = NULL;
  if (!side_ok(w) || !side_ok(h)) {
    lc_fail(err, LC_E_RANGE, "image size %ux%u is outside 1..%u per side", w, h, LC_MAX_IMAGE_SIDE);
    return NULL;
  }
  img = calloc(1, sizeof *img);
  if (!img) goto fail;
  img->rgba = calloc((size_t)w * h, 4);
  if (!img->rgba) goto fail;
  img->width = w;
  img->height = h;
  return img;
fail:
  free(img);
  lc_fail(err, LC_E_NOMEM, "out of memory for a %ux%u image", w, h);
  return NULL;
}

void lc_image_free(lc_Image *img)
{
  if (!img) return;
  free(img->rgba);
  free(img);
}

/* ---- libpng glue: every libpng error becomes an lc_Err in png_guarded. ---- */

static void on_png_error(png_structp png, png_const_charp msg)
{
  PngJob *job = png_get_error_ptr(png);
  if (!job->own_msg) snprintf(job->msg, sizeof job->msg, "%s (libpng: %s)", job->what, msg);
  png_longjmp(png, 1);
}

static void on_png_warning(png_structp png, png_const_charp msg)
{
  (void)png;
  (void)msg;
}

/* A failure found by our own code inside a libpng run: records it and unwinds
   through libpng like one of its errors. Does not return. */
__attribute__((format(printf, 3, 4))) _Noreturn static void png_abort(PngJob *job, int code,
                                                                      const char *fmt, ...)
{
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(job->msg, sizeof job->msg, fmt, ap);
  va_end(ap);
  job->code = code;
  job->own_msg = 1;
  png_error(job->png, job->msg);
}

/* Runs body with libpng's jump buffer set: the one place its errors (and
   png_abort's) are turned into a status and a message naming the file. */
static int png_guarded(PngJob *job, void (*body)(PngJob *), lc_Err *err)
{
  if (setjmp(png_jmpbuf(job->png))) return lc_fail(err, job->code, "%s: %s", job->name, job->msg);
  body(job);
  return LC_OK;
}

static int png_job_start(PngJob *job, int writing, lc_Err *err)
{
  job->png = writing ? png_create_write_struct(PNG_LIBPNG_VER_STRING, job, on_png_error, on_png_warning)
                     : png_create_read_struct(PNG_LIBPNG_VER_STRING, job, on_png_error, on_png_warning);
  if (job->png) job->info = png_create_info_struct(job->png);
  if (!job->info) return lc_fail(err, LC_E_NOMEM, "%s: out of memory starting libpng", job->name);
  return LC_OK;
}

static void png_job_end(PngJob *job, int writing)
{
  if (!job->png) return;
  if (writing) png_destroy_write_struct(&job->png, &job->info);
  else png_destroy_read_struct(&job->png, &job->info, NULL);
}

/* ---- encoding ---- */

static void write_to_buffer(png_structp png, png_bytep data, size_t n)
{
  PngJob *job = png_get_io_ptr(png);
  if (n > job->cap - job->len) {
    size_t cap = job->cap ? job->cap : 4096;
    while (cap - job->len < n) {
      if (cap > SIZE_MAX / 2) png_abort(job, LC_E_NOMEM, "PNG larger than memory allows");
      cap *= 2;
    }
    uint8_t *grown = realloc(job->buf, cap);
    if (!grown) png_abort(job, LC_E_NOMEM, "out of memory encoding the PNG");
    job->buf = grown;
    job->cap = cap;
  }
  memcpy(job->buf + job->len, data, n);
  job->len += n;
}

static void flush_nothing(png_structp png)
{
  (void)png;
}

static int all_opaque(const lc_Image *img)
{
  const size_t n = (size_t)img->width * img->height;
  for (size_t i = 0; i < n; i++)
    if (img->rgba[4 * i + 3] != 255) return 0;
  return 1;
}

static void encode_body(PngJob *job)
{
  const lc_Image *img = job->src;
  const int opaque = all_opaque(img);
  png_set_write_fn(job->png, job, write_to_buffer, flush_nothing);
  png_set_compression_level(job->png, PNG_ZLIB_LEVEL);
  png_set_filter(job->png, PNG_FILTER_TYPE_BASE, PNG_ALL_FILTERS);
  png_set_IHDR(job->png, job->info, img->width, img->height, 8,
               opaque ? PNG_COLOR_TYPE_RGB : PNG_COLOR_TYPE_RGB_ALPHA, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(job->png, job->info);
  /* For RGB output libpng drops the fourth byte of each pixel as it writes. */
  if (opaque) png_set_filler(job->png, 0, PNG_FILLER_AFTER);
  for (uint32_t y = 0; y < img->height; y++)
    png_write_row(job->png, img->rgba + (size_t)y * img->width * 4);
  png_write_end(job->png, NULL);
}

static int encode(const lc_Image *img, const char *name, uint8_t **out, size_t *len, lc_Err *err)
{
  PngJob job = {.name = name, .what = "PNG encoding failed", .code = LC_E_IO, .src = img};
  *out = NULL;
  *len = 0;
  if (!img || !img->rgba || !side_ok(img->width) || !side_ok(img->height))
    return lc_fail(err, LC_E_USAGE, "%s: not a valid image to encode", name);
  int rc = png_job_start(&job, 1, err);
  if (rc == LC_OK) rc = png_guarded(&job, encode_body, err);
  png_job_end(&job, 1);
  if (rc != LC_OK) {
    free(job.buf);
    return rc;
  }
  *out = job.buf;
  *len = job.len;
  return LC_OK;
}

int lc_image_encode_png(const lc_Image *img, uint8_t **out, size_t *len, lc_Err *err)
{
  return encode(img, "PNG encoder", out, len, err);
}

int lc_image_save_png(const lc_Image *img, const char *path, lc_Err *err)
{
  uint8_t *bytes = NULL;
  size_t len = 0;
  lc_AtomicFile *af = NULL;
  int rc = encode(img, path, &bytes, &len, err);
  if (rc == LC_OK) rc = lc_atomic_open(path, &af, err);
  if (rc != LC_OK) goto done;
  if (fwrite(bytes, 1, len, lc_atomic_stream(af)) != len) {
    rc = lc_fail(err, LC_E_IO, "%s: write failed: %s", lc_atomic_temp_path(af), strerror(errno));
    lc_atomic_abort(af);
    goto done;
  }
  rc = lc_atomic_commit(af, err);
done:
  free(bytes);
  return rc;
}

/* ---- decoding ---- */

static void read_from_file(png_structp png, png_bytep data, size_t n)
{
  PngJob *job = png_get_io_ptr(png);
  if (fread(data, 1, n, job->file) == n) return;
  if (ferror(job->file)) png_abort(job, LC_E_IO, "read failed: %s", strerror(errno));
  png_abort(job, LC_E_TRUNCATED, "truncated PNG: the file ends before the image does");
}

static void decode_body(PngJob *job)
{
  png_structp png = job->png;
  png_set_read_fn(png, job, read_from_file);
  png_set_sig_bytes(png, 8);
  png_read_info(png, job->info);
  const uint32_t w = png_get_image_width(png, job->info), h = png_get_image_height(png, job->info);
  if (!side_ok(w) || !side_ok(h))
    png_abort(job, LC_E_RANGE, "image is %ux%u pixels, more than the %u per side allowed", w, h,
              LC_MAX_IMAGE_SIDE);
  png_set_expand(png); /* palette -> RGB, grey below 8 bits -> 8, tRNS -> alpha */
  png_set_scale_16(png);
  png_set_gray_to_rgb(png);
  png_set_add_alpha(png, 0xff, PNG_FILLER_AFTER); /* only where there is no alpha yet */
  const int passes = png_set_interlace_handling(png);
  png_read_update_info(png, job->info);
  if (png_get_rowbytes(png, job->info) != (size_t)w * 4)
    png_abort(job, LC_E_UNSUPPORTED, "cannot convert this PNG's pixels to RGBA8");
  job->img = lc_image_new(w, h, NULL);
  if (!job->img) png_abort(job, LC_E_NOMEM, "out of memory for a %ux%u image", w, h);
  for (int pass = 0; pass < passes; pass++)
    for (uint32_t y = 0; y < h; y++) png_read_row(png, job->img->rgba + (size_t)y * w * 4, NULL);
  png_read_end(png, NULL);
}

lc_Image *lc_image_load_png(const char *path, lc_Err *err)
{
  PngJob job = {.name = path, .what = "corrupt PNG", .code = LC_E_CORRUPT};
  unsigned char sig[8];
  job.file = fopen(path, "rb");
  if (!job.file) {
    lc_fail(err, LC_E_IO, "%s: cannot open: %s", path, strerror(errno));
    return NULL;
  }
  size_t got = fread(sig, 1, sizeof sig, job.file);
  if (ferror(job.file)) {
    lc_fail(err, LC_E_IO, "%s: read failed: %s", path, strerror(errno));
    goto fail;
  }
  if (got == 0 || png_sig_cmp(sig, 0, got) != 0) {
    lc_fail(err, LC_E_FORMAT, "%s: not a PNG file (%s)", path,
            got == 0 ? "it is empty" : "no PNG signature");
    goto fail;
  }
  if (got < sizeof sig) {
    lc_fail(err, LC_E_TRUNCATED, "%s: truncated PNG: the file ends inside the signature", path);
    goto fail;
  }
  if (png_job_start(&job, 0, err) != LC_OK || png_guarded(&job, decode_body, err) != LC_OK)
    goto fail;
  png_job_end(&job, 0);
  fclose(job.file);
  return job.img;
fail:
  png_job_end(&job, 0);
  fclose(job.file);
  lc_image_free(job.img);
  return NULL;
}

/* ---- drawing ---- */

/* Intersects [*a, *a + *n) with [0, limit); returns 0 when nothing is left. */
static int clip_span(int64_t *a, int64_t *n, int64_t limit)
{
  if (*a < 0) {
    *n += *a;
    *a = 0;
  }
  if (*a + *n > limit) *n = limit - *a;
  return *n > 0;
}

void lc_image_blit(lc_Image *dst, const lc_Image *src, int x, int y)
{
  int64_t dx = x, dy = y, w = src->width, h = src->height;
  if (!clip_span(&dx, &w, dst->width) || !clip_span(&dy, &h, dst->height)) return;
  const int64_t sx = dx - x, sy = dy - y;
  for (int64_t r = 0; r < h; r++)
    memcpy(dst->rgba + ((size_t)(dy + r) * dst->width + (size_t)dx) * 4,
           src->rgba + ((size_t)(sy + r) * src->width + (size_t)sx) * 4, (size_t)w * 4);
}

void lc_image_fill_rect(lc_Image *img, int x, int y, int w, int h, const uint8_t rgba[4])
{
  int64_t x0 = x, y0 = y, nw = w, nh = h;
  if (w <= 0 || h <= 0) return;
  if (!clip_span(&x0, &nw, img->width) || !clip_span(&y0, &nh, img->height)) return;
  for (int64_t r = 0; r < nh; r++) {
    uint8_t *p = img->rgba + ((size_t)(y0 + r) * img->width + (size_t)x0) * 4;
    for (int64_t c = 0; c < nw; c++, p += 4) memcpy(p, rgba, 4);
  }
}

/* Liang-Barsky: clips the segment to [lo, hi] on both axes (t along p0->p1). */
static int clip_segment(double *x0, double *y0, double *x1, double *y1, double xlo, double xhi, double ylo, double yhi)
{
  double t0 = 0, t1 = 1, dx = *x1 - *x0, dy = *y1 - *y0;
  const double p[4] = {-dx, dx, -dy, dy}, q[4] = {*x0 - xlo, xhi - *x0, *y0 - ylo, yhi - *y0};
  for (int i = 0; i < 4; i++) {
    if (p[i] == 0) {
      if (q[i] < 0) return 0;
    } else {
      double t = q[i] / p[i];
      if (p[i] < 0 && t > t0) t0 = t;
      if (p[i] > 0 && t < t1) t1 = t;
    }
  }
  if (t0 > t1) return 0;
  double ax = *x0 + t0 * dx, ay = *y0 + t0 * dy, bx = *x0 + t1 * dx, by = *y0 + t1 * dy;
  *x0 = ax, *y0 = ay, *x1 = bx, *y1 = by;
  return 1;
}

void lc_image_draw_line(lc_Image *img, int x0, int y0, int x1, int y1, const uint8_t rgba[4])
{
  /* Clip to a one-pixel margin first, so the work is bounded by the image size
     whatever the endpoints; Bresenham then runs on the clipped endpoints and
     skips the margin's pixels. */
  double ax = x0, ay = y0, bx = x1, by = y1;
  if (!clip_segment(&ax, &ay, &bx, &by, -1, img->width, -1, img->height)) return;
  int64_t px = (int64_t)lround(ax), py = (int64_t)lround(ay), qx = (int64_t)lround(bx), qy = (int64_t)lround(by);
  int64_t dx = qx > px ? qx - px : px - qx, dy = qy > py ? py - qy : qy - py;
  int64_t sx = px < qx ? 1 : -1, sy = py < qy ? 1 : -1, e = dx + dy;
  for (;;) {
    if (px >= 0 && py >= 0 && px < (int64_t)img->width && py < (int64_t)img->height)
      memcpy(img->rgba + ((size_t)py * img->width + (size_t)px) * 4, rgba, 4);
    if (px == qx && py == qy) break;
    int64_t e2 = 2 * e;
    if (e2 >= dy) {
      e += dy;
      px += sx;
    }
    if (e2 <= dx) {
      e += dx;
      py += sy;
    }
  }
}
