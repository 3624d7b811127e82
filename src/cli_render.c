#include "cli_render.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "brickfile.h"
#include "image.h"
#include "lua_run.h"
#include "paths.h"
#include "raycast.h"
#include "reference.h"
#include "render.h"

typedef struct RenderArgs {
  const char *input, *output, *tf, *device;
  int have_eye, have_target, have_up, reference, verbose;
  lc_RenderOptions opt;
} RenderArgs;

static int usage_error(const char *what, const char *value)
{
  fprintf(stderr, "lodcast: render: %s%s%s (see 'lodcast help')\n", what, value ? ": " : "", value ? value : "");
  return 2;
}

static int parse_vec3(const char *s, double out[3])
{
  char *end;
  for (int a = 0; a < 3; a++) {
    out[a] = strtod(s, &end);
    if (end == s || !isfinite(out[a]) || (a < 2 && *end != ',')) return -1;
    s = end + (a < 2);
  }
  return *end ? -1 : 0;
}

static int parse_number(const char *s, double lo, double hi, double *out)
{
  char *end;
  double v = s ? strtod(s, &end) : 0;
  if (!s || end == s || *end || !(v >= lo && v <= hi)) return -1;
  *out = v;
  return 0;
}

/* The default view when none is given: from -y with z up, the whole volume in
   a 30 degree view (index space: orientation matrices in headers are not applied). */
static void default_camera(const lc_BrickHeader *h, RenderArgs *a)
{
  lc_Camera *c = &a->opt.camera;
  double radius = 0;
  for (int i = 0; i < 3; i++) {
    double half = 0.5 * h->dims[i] * h->spacing[i];
    if (!a->have_target) c->target[i] = half;
    radius += half * half;
  }
  radius = sqrt(radius);
  double fov = c->ortho ? 30.0 : c->fov;
  double dist = radius / sin(fov * 3.14159265358979323846 / 360.0);
  if (!a->have_eye) {
    c->eye[0] = c->target[0];
    c->eye[1] = c->target[1] - dist;
    c->eye[2] = c->target[2];
  }
  if (!a->have_up) c->up[0] = 0, c->up[1] = 0, c->up[2] = 1;
  if (c->ortho && c->ortho_height <= 0) c->ortho_height = 2 * radius;
}

static int parse_args(int argc, char **argv, RenderArgs *a)
{
  lc_RenderOptions *o = &a->opt;
  o->camera.fov = 30;
  for (int i = 0; i < argc; i++) {
    const char *k = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
    double num;
    if (strcmp(k, "--reference") == 0) a->reference = 1;
    else if (strcmp(k, "--verbose") == 0) a->verbose = 1;
    else if (k[0] != '-') {
      if (a->input) return usage_error("more than one input", k);
      a->input = k;
    } else if (!v) return usage_error("option needs a value", k);
    else {
      i++;
      if (strcmp(k, "-o") == 0) a->output = v;
      else if (strcmp(k, "--tf") == 0) a->tf = v;
      else if (strcmp(k, "--device") == 0) a->device = v;
      else if (strcmp(k, "--size") == 0) {
        unsigned w, h;
        char tail;
        if (sscanf(v, "%ux%u%c", &w, &h, &tail) != 2) return usage_error("--size wants WxH", v);
        o->width = w, o->height = h;
      } else if (strcmp(k, "--eye") == 0 && parse_vec3(v, o->camera.eye) == 0) a->have_eye = 1;
      else if (strcmp(k, "--target") == 0 && parse_vec3(v, o->camera.target) == 0) a->have_target = 1;
      else if (strcmp(k, "--up") == 0 && parse_vec3(v, o->camera.up) == 0) a->have_up = 1;
      else if (strcmp(k, "--fov") == 0 && parse_number(v, 1e-3, 179.9, &o->camera.fov) == 0) o->camera.ortho = 0;
      else if (strcmp(k, "--ortho") == 0 && parse_number(v, 1e-9, 1e12, &o->camera.ortho_height) == 0)
        o->camera.ortho = 1;
      else if (strcmp(k, "--step") == 0 && parse_number(v, 1e-3, 1e3, &o->step) == 0) continue;
      else if (strcmp(k, "--ert") == 0 && parse_number(v, 1e-6, 1, &o->ert) == 0) continue;
      else if (strcmp(k, "--level") == 0 && parse_number(v, 0, LC_MAX_LEVELS - 1, &num) == 0 && num == floor(num))
        o->level = (int)num;
      else if (strcmp(k, "--sampling") == 0 && (strcmp(v, "nb") == 0 || strcmp(v, "ii") == 0))
        o->sampling = strcmp(v, "ii") == 0 ? LC_II : LC_NB;
      else if (strcmp(k, "--background") == 0 && parse_vec3(v, o->background) == 0) continue;
      else return usage_error("unknown option or bad value", k);
    }
  }
  if (!a->input || !a->output) return usage_error("needs FILE.lcv and -o OUT.png", NULL);
  return 0;
}

int lc_cmd_render(int argc, char **argv)
{
  RenderArgs a = {.opt = lc_render_defaults()};
  int status = parse_args(argc, argv, &a);
  if (status != 0) return status;
  lc_Err err = {0};
  lc_TF tf;
  const char *tf_name = a.tf ? a.tf : "ct-skin-bone";
  size_t len = strlen(tf_name);
  if (len > 4 && strcmp(tf_name + len - 4, ".lua") == 0) {
    if (lc_tf_load_lua(tf_name, &tf, &err) != LC_OK) {
      fprintf(stderr, "lodcast: render: %s\n", err.msg);
      return 1;
    }
  } else if (lc_tf_preset(&tf, tf_name, &err) != LC_OK) {
    fprintf(stderr, "lodcast: render: %s\n", err.msg);
    return 2;
  }
  a.opt.tf = &tf;
  lc_Brick *b = lc_brick_open(a.input, &err);
  lc_Renderer *r = NULL;
  lc_Reference *ref = NULL;
  lc_Image *img = NULL;
  lc_RenderStats st;
  int rc = b ? LC_OK : LC_E_IO;
  if (b) {
    default_camera(lc_brick_header(b), &a);
    if (a.reference) {
      ref = lc_reference_new(b, &err);
      rc = ref ? lc_reference_render(ref, &a.opt, &img, &st, &err) : LC_E_NOMEM;
    } else {
      lc_RendererConfig cfg;
      char kernels[4200];
      if (lc_frontend_renderer_config(a.device, a.verbose, kernels, sizeof kernels, &cfg) != 0)
        lc_fail(&err, LC_E_IO, "cannot find the kernels folder (set LODCAST_DATA to the folder holding kernels/)");
      else
        r = lc_renderer_new(&cfg, &err);
      rc = r ? lc_render(r, b, &a.opt, &img, &st, &err) : LC_E_IO;
    }
  }
  if (rc == LC_OK) rc = lc_image_save_png(img, a.output, &err);
  if (rc == LC_OK)
    printf("render: %s -> %s: %ux%u, %s, %.1f ms (render %.1f ms), %llu samples, atlas %llu bytes\n", a.input,
           a.output, a.opt.width, a.opt.height, a.reference ? "reference" : (a.opt.sampling == LC_II ? "ii" : "nb"),
           st.ms_total, st.ms_render, (unsigned long long)st.samples, (unsigned long long)st.atlas_bytes);
  else
    fprintf(stderr, "lodcast: %s\n", err.msg);
  lc_image_free(img);
  lc_reference_free(ref);
  lc_renderer_free(r);
  lc_brick_close(b);
  return rc == LC_OK ? 0 : 1;
}
