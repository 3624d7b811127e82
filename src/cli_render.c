/* `lodcast render`: one frame from the command line, without a script, at one
   level or at the levels a LOD policy selects (what Lua's opts.lod reaches). */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "atomic_file.h"
#include "cli_commands.h"
#include "lodcast.h"
#include "cli_tf.h"
#include "paths.h"

static const char NAME[] = "render";

typedef struct RenderArgs {
  const char *output, *tf, *device;
  lc_RenderOptions opt;
  uint32_t size[2];
  int sampling, reference, verbose;
  int lod, policy; /* lod: a selection picks the levels, with lc_LodPolicy policy */
  int view;        /* lc_View, when --view is given */
  int no_fill;     /* --no-fill: the budget only coarsens the policy's choice */
  double threshold, budget_mb;
  double shade[4];  /* --shade: ambient, diffuse, specular, shininess */
  double gradient_opacity[2];
} RenderArgs;

static int parse_sampling(const char *word, int *out)
{
  if (strcmp(word, "nb") != 0 && strcmp(word, "ii") != 0) return -1;
  *out = strcmp(word, "ii") == 0 ? LC_II : LC_NB;
  return 0;
}

static int parse_policy(const char *word, int *out)
{
  lc_LodPolicy policy;
  if (lc_lod_policy_parse(word, &policy) != 0) return -1;
  *out = (int)policy;
  return 0;
}

static int parse_view(const char *word, int *out)
{
  lc_View view;
  if (lc_view_parse(word, &view) != 0) return -1;
  *out = (int)view;
  return 0;
}

/* The ranges are those the engine enforces (lc_render_check_options,
   lc_camera_check, lc_lod_select), given here too so a bad value is bad usage,
   with its range, before any file is opened. --level's upper end depends on
   the file: run_render checks it once the file is open. */
static const lc_CliOption options[] = {
  {.name = "-o", .kind = LC_CLI_STRING, .offset = offsetof(RenderArgs, output), .value = "OUT.png",
   .help = "the image to write", .required = 1},
  {.name = "--size", .kind = LC_CLI_SIZE, .offset = offsetof(RenderArgs, size), .value = "WxH",
   .help = "image size in pixels (default 512x512)", .lo = 1, .hi = LC_MAX_IMAGE_SIDE},
  {.name = "--tf", .kind = LC_CLI_STRING, .offset = offsetof(RenderArgs, tf), .value = "PRESET|FILE.lua",
   .help = "a preset (ct-skin-bone, the default; `lodcast help render` lists them) or a TF file (Lua) returning "
           "{value, r, g, b, a} points or a lodcast.tf"},
  {.name = "--view", .kind = LC_CLI_ENUM, .offset = offsetof(RenderArgs, view),
   .value = "anterior|posterior|left|right|superior|inferior",
   .help = "look from this side of the patient, the whole volume in view (default anterior when the file names its "
           "anatomical space)", .parse = parse_view},
  {.name = "--eye", .kind = LC_CLI_TRIPLE, .offset = offsetof(RenderArgs, opt.camera.eye), .value = "x,y,z",
   .help = "camera position in world mm (default: from --view, else from -y, the whole volume in view)",
   .lo = -LC_CLI_UNBOUNDED, .hi = LC_CLI_UNBOUNDED},
  {.name = "--target", .kind = LC_CLI_TRIPLE, .offset = offsetof(RenderArgs, opt.camera.target), .value = "x,y,z",
   .help = "the point looked at (default: the volume's centre)", .lo = -LC_CLI_UNBOUNDED, .hi = LC_CLI_UNBOUNDED},
  {.name = "--up", .kind = LC_CLI_TRIPLE, .offset = offsetof(RenderArgs, opt.camera.up), .value = "x,y,z",
   .help = "the up direction (default 0,0,1: superior; anterior for --view superior or inferior)",
   .lo = -LC_CLI_UNBOUNDED, .hi = LC_CLI_UNBOUNDED},
  {.name = "--fov", .kind = LC_CLI_DOUBLE, .offset = offsetof(RenderArgs, opt.camera.fov), .value = "DEG",
   .help = "perspective, vertical field of view in degrees (default 30)", .lo = LC_CLI_POSITIVE, .hi = 180,
   .hi_open = 1},
  {.name = "--ortho", .kind = LC_CLI_DOUBLE, .offset = offsetof(RenderArgs, opt.camera.ortho_height), .value = "H",
   .help = "orthographic, view height H mm (the later of --fov and --ortho wins)", .lo = LC_CLI_POSITIVE,
   .hi = LC_CLI_UNBOUNDED},
  {.name = "--step", .kind = LC_CLI_DOUBLE, .offset = offsetof(RenderArgs, opt.step), .value = "S",
   .help = "ray step in voxels of the smallest spacing (default 0.5)", .lo = 1e-3, .hi = 1e3},
  {.name = "--sampling", .kind = LC_CLI_ENUM, .offset = offsetof(RenderArgs, sampling), .value = "nb|ii",
   .help = "nearest block or interblock interpolation across blocks (default ii)", .parse = parse_sampling},
  {.name = "--adaptive", .kind = LC_CLI_FLAG, .offset = offsetof(RenderArgs, opt.adaptive),
   .help = "step 2^level times further in coarse blocks (opacity corrected; thesis eq. 3.26-3.27)"},
  {.name = "--level", .kind = LC_CLI_INT, .offset = offsetof(RenderArgs, opt.level), .value = "L",
   .help = "every block at level L (default 0); with --lod fixed, the level it starts from", .lo = 0,
   .hi = LC_MAX_LEVELS - 1},
  {.name = "--lod", .kind = LC_CLI_ENUM, .offset = offsetof(RenderArgs, policy), .value = "fixed|tf|view|hybrid",
   .help = "select each block's level with this policy for this view, TF and size", .parse = parse_policy},
  {.name = "--threshold", .kind = LC_CLI_DOUBLE, .offset = offsetof(RenderArgs, threshold), .value = "T",
   .help = "the policy's threshold (default: the policy's own, shown in the summary)", .lo = 0,
   .hi = LC_CLI_UNBOUNDED},
  {.name = "--budget", .kind = LC_CLI_DOUBLE, .offset = offsetof(RenderArgs, budget_mb), .value = "MB",
   .help = "fit the selection into MB (2^20 bytes) of voxels, refining past the policy's choice to fill it; "
           "without --lod, the hybrid policy",
   .lo = LC_CLI_POSITIVE, .hi = LC_CLI_UNBOUNDED},
  {.name = "--no-fill", .kind = LC_CLI_FLAG, .offset = offsetof(RenderArgs, no_fill),
   .help = "with --budget: a cap that only coarsens the policy's choice where it is over, never refines it"},
  {.name = "--background", .kind = LC_CLI_TRIPLE, .offset = offsetof(RenderArgs, opt.background), .value = "r,g,b",
   .help = "background colour (default 0,0,0)", .lo = 0, .hi = 1},
  {.name = "--shade", .kind = LC_CLI_QUAD, .offset = offsetof(RenderArgs, shade), .value = "A,D,S,N",
   .help = "light samples: Blinn-Phong by a headlight, ambient A, diffuse D, specular S in 0..1, shininess N "
           "(default VTK's 0.1,0.7,0.2,10; overrides a TF file's shading)", .lo = 0, .hi = 128, .optional_value = 1},
  {.name = "--gradient-opacity", .kind = LC_CLI_PAIR, .offset = offsetof(RenderArgs, gradient_opacity),
   .value = "LO,HI", .help = "opacity times a ramp of the gradient magnitude, 0 at LO, 1 at HI (data units per mm)",
   .lo = 0, .hi = LC_CLI_UNBOUNDED},
  {.name = "--jitter", .kind = LC_CLI_FLAG, .offset = offsetof(RenderArgs, opt.jitter),
   .help = "each pixel's first sample a fixed fraction of a step in, from a hash of the pixel (no wood-grain rings)"},
  {.name = "--preintegrate", .kind = LC_CLI_FLAG, .offset = offsetof(RenderArgs, opt.preintegrate),
   .help = "pre-integrated TF: each sample takes the TF integrated over the values since the previous one, "
           "so features thinner than a step show (256x256 tables)"},
  {.name = "--tf-size", .kind = LC_CLI_U32, .offset = offsetof(RenderArgs, opt.tf_size), .value = "N",
   .help = "TF table entries (default: 8 per narrowest gap between the TF's points, 1024..65536)", .lo = 2,
   .hi = LC_TF_MAX_SIZE},
  {.name = "--ert", .kind = LC_CLI_DOUBLE, .offset = offsetof(RenderArgs, opt.ert), .value = "A",
   .help = "early ray termination at opacity A (default 0.99)", .lo = LC_CLI_POSITIVE, .hi = 1},
  {.name = "--device", .kind = LC_CLI_STRING, .offset = offsetof(RenderArgs, device), .value = "SEL",
   .help = "OpenCL device: index or name substring (default $LODCAST_DEVICE, else the first)"},
  {.name = "--reference", .kind = LC_CLI_FLAG, .offset = offsetof(RenderArgs, reference),
   .help = "the CPU reference instead (double precision, L0, trilinear)"},
  {.name = "--verbose", .kind = LC_CLI_FLAG, .offset = offsetof(RenderArgs, verbose),
   .help = "name the OpenCL device on stderr"},
  {NULL},
};

static int given(const lc_CliParsed *p, const char *name) { return lc_cli_given(&lc_cli_render, p, name); }

/* What --lod, --threshold and --budget ask for: a selection (a->lod) with the
   policy's default threshold unless one is given. LC_CLI_PROCEED, or 2 after a
   message for options that contradict each other. */
static int resolve_lod(RenderArgs *a, const lc_CliParsed *p)
{
  a->lod = given(p, "--lod") || given(p, "--threshold") || given(p, "--budget");
  if (a->reference && (a->lod || given(p, "--level")))
    return lc_cli_usage_error(NAME, "--reference draws every block at L0: no --level, --lod, --threshold or --budget");
  if (a->no_fill && !given(p, "--budget")) return lc_cli_usage_error(NAME, "--no-fill needs --budget MB");
  if (!a->lod) return LC_CLI_PROCEED;
  if (!given(p, "--lod")) a->policy = LC_LOD_HYBRID; /* Lua's opts.lod default */
  if (given(p, "--level") && a->policy != LC_LOD_FIXED)
    return lc_cli_usage_error(NAME, "--level goes with --lod fixed, not with --lod %s (it chooses the levels)",
                              lc_lod_policy_name(a->policy));
  if (given(p, "--threshold") && a->policy == LC_LOD_FIXED)
    return lc_cli_usage_error(NAME, "--threshold does not apply to --lod fixed");
  if (!given(p, "--threshold")) a->threshold = lc_lod_default_threshold(a->policy);
  return LC_CLI_PROCEED;
}

/* Lighting and gradient opacity: the TF file's, unless the options say. */
static void resolve_look(RenderArgs *a, const lc_CliParsed *p, const lc_TfLook *look)
{
  a->opt.shading = look->shading;
  a->opt.gradient_opacity = look->gradient_opacity;
  if (given(p, "--shade"))
    a->opt.shading = (lc_Shading){.on = 1, .ambient = a->shade[0], .diffuse = a->shade[1],
                                  .specular = a->shade[2], .shininess = a->shade[3]};
  if (given(p, "--gradient-opacity"))
    a->opt.gradient_opacity = (lc_GradientOpacity){.on = 1, .lo = a->gradient_opacity[0],
                                                   .hi = a->gradient_opacity[1]};
}

/* Parses argv into a and loads the TF into tf (a->opt.tf points at it), checking
   everything that needs no file. LC_CLI_PROCEED, or the exit status. */
static int read_args(int argc, char **argv, RenderArgs *a, lc_TF *tf, lc_CliParsed *p)
{
  int status = lc_cli_parse(&lc_cli_render, argc, argv, a, p);
  if (status != LC_CLI_PROCEED) return status;
  a->opt.width = a->size[0];
  a->opt.height = a->size[1];
  a->opt.sampling = (lc_Sampling)a->sampling;
  a->opt.camera.ortho = given(p, "--ortho") > given(p, "--fov");
  if ((status = resolve_lod(a, p)) != LC_CLI_PROCEED) return status;
  lc_TfLook look;
  if ((status = lc_cli_load_tf(NAME, a->tf, tf, &look)) != 0) return status;
  a->opt.tf = tf;
  resolve_look(a, p, &look);
  lc_Err err = {0};
  if (lc_render_check_options(&a->opt, &err) != LC_OK) return lc_cli_usage_error(NAME, "%s", err.msg);
  return LC_CLI_PROCEED;
}

/* The default view, for what the options leave out: with --view, or when the
   file names its anatomical space, from that side (anterior by default, as 3D
   Slicer opens a volume; lc_camera_frame); otherwise from -y with z up. Either
   way the whole volume is in a 30 degree view around its world centre, and a
   given --target moves the view with it. */
static int default_camera(const lc_BrickHeader *h, const RenderArgs *a, const lc_CliParsed *p, lc_Camera *c,
                          lc_Err *err)
{
  lc_Camera framed;
  lc_FrameOptions fo = lc_frame_defaults(given(p, "--view") ? (lc_View)a->view : LC_VIEW_ANTERIOR);
  fo.fov = c->ortho ? 30.0 : c->fov;
  if (given(p, "--view") || h->space != LC_SPACE_UNKNOWN) {
    fo.aspect = (double)a->opt.width / a->opt.height;
    int rc = lc_camera_frame(h, &fo, &framed, err);
    if (rc != LC_OK) return rc;
  } else {
    double lo[3], hi[3], radius = 0;
    lc_brick_world_bounds(h, lo, hi);
    for (int i = 0; i < 3; i++) {
      framed.target[i] = 0.5 * (lo[i] + hi[i]);
      radius += 0.25 * (hi[i] - lo[i]) * (hi[i] - lo[i]);
      framed.eye[i] = framed.target[i];
      framed.up[i] = i == 2;
    }
    framed.eye[1] -= sqrt(radius) / sin(fo.fov * 3.14159265358979323846 / 360.0);
  }
  for (int i = 0; i < 3; i++) {
    if (!given(p, "--target")) c->target[i] = framed.target[i];
    if (!given(p, "--eye")) c->eye[i] = c->target[i] + framed.eye[i] - framed.target[i];
    if (!given(p, "--up")) c->up[i] = framed.up[i];
  }
  return LC_OK;
}

/* Selects the levels a->opt is drawn with into sel. LC_OK, or a status with
   err set and sel->levels NULL. */
static int select_levels(const RenderArgs *a, const lc_Brick *b, lc_Selection *sel, lc_Err *err)
{
  const lc_RenderOptions *o = &a->opt;
  lc_LodOptions lo = {.policy = (lc_LodPolicy)a->policy, .threshold = a->threshold, .level = o->level,
                      .budget_mb = a->budget_mb, .budget_no_fill = a->no_fill, .tf = o->tf, .camera = o->camera,
                      .width = o->width, .height = o->height};
  return lc_lod_select(b, &lo, sel, err);
}

/* Draws a->opt of b with the CPU reference or the OpenCL renderer; *img is
   new on success (the caller frees it), NULL on failure with err set. */
static int draw(const RenderArgs *a, lc_Brick *b, lc_Image **img, lc_RenderStats *st, lc_Err *err)
{
  int rc;
  if (a->reference) {
    lc_Reference *ref = lc_reference_new(b, err);
    rc = ref ? lc_reference_render(ref, &a->opt, img, st, err) : LC_E_NOMEM;
    lc_reference_free(ref);
    return rc;
  }
  lc_RendererConfig cfg;
  char kernels[4200];
  if ((rc = lc_frontend_renderer_config(a->device, a->verbose, kernels, sizeof kernels, &cfg, err)) != LC_OK)
    return rc;
  lc_Renderer *r = lc_renderer_new(&cfg, err);
  rc = r ? lc_render(r, b, &a->opt, img, st, err) : LC_E_IO;
  lc_renderer_free(r);
  return rc;
}

/* One line: sizes, times, the atlas, blocks per level and, with --lod, the
   selection's policy, threshold, bytes and data reduction. */
static void print_summary(const RenderArgs *a, const char *input, const lc_BrickHeader *h, const lc_RenderStats *st,
                          const lc_Selection *sel)
{
  const char *how = a->reference ? "reference" : a->opt.sampling == LC_II ? "ii" : "nb";
  printf("render: %s -> %s: %ux%u, %s, %.1f ms (render %.1f ms), %llu samples, atlas %llu bytes, blocks per level ",
         input, a->output, a->opt.width, a->opt.height, how, st->ms_total, st->ms_render,
         (unsigned long long)st->samples, (unsigned long long)st->atlas_bytes);
  for (uint32_t k = 0; k < h->levels; k++) printf("%s%u", k ? "/" : "", st->blocks_per_level[k]);
  printf(" (%u culled)", st->culled);
  if (a->opt.shading.on) printf(", lit");
  if (a->opt.gradient_opacity.on) printf(", gradient opacity");
  if (a->opt.jitter) printf(", jittered");
  if (a->opt.preintegrate) printf(", pre-integrated");
  if (a->lod) {
    printf(", lod %s", lc_lod_policy_name((lc_LodPolicy)a->policy));
    if (a->policy != LC_LOD_FIXED) printf(" threshold %g", a->threshold);
    if (a->budget_mb > 0) printf(" budget %g MB%s", a->budget_mb, a->no_fill ? " (no fill)" : "");
    printf(": %llu of %llu bytes, data reduction %.2f:1", (unsigned long long)sel->bytes,
           (unsigned long long)sel->full_bytes, sel->data_reduction);
  }
  putchar('\n');
}

/* What the summary's figures would hide: rays cut short, or a volume in view
   that no sample reached. */
static void warn_about_rays(const lc_RenderStats *st)
{
  if (st->rays_capped)
    fprintf(stderr, "lodcast: %s: warning: %llu rays stopped at %u samples each (the step is very fine against the "
            "volume's extent)\n", NAME, (unsigned long long)st->rays_capped, LC_MAX_SAMPLES_PER_RAY);
  if (st->rays_in_volume && !st->samples)
    fprintf(stderr, "lodcast: %s: warning: %llu rays cross the volume but no sample was taken: everything they "
            "cross is empty under this TF or culled\n", NAME, (unsigned long long)st->rays_in_volume);
}

static int run_render(int argc, char **argv)
{
  RenderArgs a = {.opt = lc_render_defaults(), .tf = "ct-skin-bone"};
  a.opt.progress = !lc_cli_quiet(); /* shown only for a frame over a second, on a terminal */
  a.opt.camera.fov = 30;
  a.size[0] = a.opt.width;
  a.size[1] = a.opt.height;
  a.sampling = a.opt.sampling;
  const lc_Shading vtk = lc_shading_defaults();
  const double shade[4] = {vtk.ambient, vtk.diffuse, vtk.specular, vtk.shininess};
  memcpy(a.shade, shade, sizeof shade);
  lc_TF tf;
  lc_CliParsed p;
  int status = read_args(argc, argv, &a, &tf, &p);
  if (status != LC_CLI_PROCEED) return status;
  const char *input = p.operands[0], *about = NULL; /* about: a file the message must name */
  lc_Err err = {0};
  lc_Selection sel = {0};
  lc_Image *img = NULL;
  lc_RenderStats st;
  status = 1;
  lc_Brick *b = NULL;
  if (lc_atomic_check_not_input(a.output, input, &err) != LC_OK) goto fail;
  if (!(b = lc_brick_open(input, &err))) goto fail;
  if (lc_cli_tf_for_volume(a.tf, b, &tf, &err) != LC_OK) {
    status = 2;
    goto fail;
  }
  uint32_t levels = lc_brick_header(b)->levels;
  if ((uint32_t)a.opt.level >= levels) {
    lc_fail(&err, LC_E_RANGE, "--level %d: %s has levels 0..%u", a.opt.level, input, levels - 1);
    goto fail;
  }
  if (default_camera(lc_brick_header(b), &a, &p, &a.opt.camera, &err) != LC_OK ||
      lc_camera_check(&a.opt.camera, &err) != LC_OK) {
    status = 2;
    goto fail;
  }
  if (a.lod && select_levels(&a, b, &sel, &err) != LC_OK) {
    about = input; /* selection messages name no file */
    goto fail;
  }
  a.opt.levels = sel.levels;
  a.opt.atlas_mb = a.budget_mb;
  if (draw(&a, b, &img, &st, &err) != LC_OK || lc_image_save_png(img, a.output, &err) != LC_OK) goto fail;
  print_summary(&a, input, lc_brick_header(b), &st, &sel);
  warn_about_rays(&st);
  status = 0;
fail:
  if (status == 2) lc_cli_usage_error(NAME, "%s", err.msg);
  else if (status == 1) lc_cli_failure(NAME, "%s%s%s", about ? about : "", about ? ": " : "", err.msg);
  lc_image_free(img);
  lc_selection_free(&sel);
  lc_brick_close(b);
  return status;
}

const lc_CliCommand lc_cli_render = {
  .name = NAME,
  .operands = "FILE.lcv",
  .min_operands = 1,
  .max_operands = 1,
  .summary = "Draws one frame of a brick file with OpenCL (or the CPU reference) and writes it as a PNG.",
  .options = options,
  .notes = "Positions are world (patient) mm, where the file's header puts the volume (`lodcast info` shows its\n"
           "affine and world box; a file without orientation has the box [0, N * spacing]). --lod, --threshold and --budget pick\n"
           "each block's level as Lua's opts.lod does; without them every block is at --level.\n"
           "Presets: ct-skin, ct-bone, ct-skin-bone (in HU on a CT in HU, else fractions of the range), mri;\n"
           "ct-soft-tissue, ct-lung, ct-vessels (a CT in HU only); auto-skin, auto-bone, auto-skin-bone, auto-mri\n"
           "(the fraction presets between the 1st and 99.9th percentiles of the volume's histogram). TF points\n"
           "without raw= are in HU on a CT in HU, fractions of the range elsewhere (docs/LUA.md).\n",
  .run = run_render,
};
