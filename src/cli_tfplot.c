/* `lodcast tfplot`: a TF drawn over a brick file's whole-volume histogram, as
   a PNG (lc_tf_plot), where users design TFs. */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>

#include "atomic_file.h"
#include "cli_commands.h"
#include "cli_tf.h"
#include "lodcast.h"

static const char NAME[] = "tfplot";

typedef struct TfPlotArgs {
  const char *output, *tf, *range;
  uint32_t size[2];
  uint32_t bins;
} TfPlotArgs;

static const lc_CliOption options[] = {
  {.name = "-o", .kind = LC_CLI_STRING, .offset = offsetof(TfPlotArgs, output), .value = "OUT.png",
   .help = "the image to write", .required = 1},
  {.name = "--tf", .kind = LC_CLI_STRING, .offset = offsetof(TfPlotArgs, tf), .value = "PRESET|FILE.lua",
   .help = "the TF, as render takes it (default ct-skin-bone)"},
  {.name = "--size", .kind = LC_CLI_SIZE, .offset = offsetof(TfPlotArgs, size), .value = "WxH",
   .help = "image size in pixels (default 640x360, at least 240x140)", .lo = 1, .hi = LC_MAX_IMAGE_SIDE},
  {.name = "--bins", .kind = LC_CLI_U32, .offset = offsetof(TfPlotArgs, bins), .value = "N",
   .help = "histogram bins, 1..the file's bins per block (the default)", .lo = 1, .hi = LC_MAX_BINS},
  {.name = "--range", .kind = LC_CLI_STRING, .offset = offsetof(TfPlotArgs, range), .value = "LO,HI",
   .help = "the values plotted, input units (default: the volume's range)"},
  {NULL},
};

/* "LO,HI" into lo < hi, both finite: 0, or -1. */
static int parse_range(const char *s, double *lo, double *hi)
{
  char *end;
  *lo = strtod(s, &end);
  if (end == s || *end != ',') return -1;
  const char *second = end + 1;
  *hi = strtod(second, &end);
  return end != second && *end == '\0' && isfinite(*lo) && isfinite(*hi) && *lo < *hi ? 0 : -1;
}

static int run_tfplot(int argc, char **argv)
{
  TfPlotArgs a = {.tf = "ct-skin-bone"};
  lc_TfPlotOptions opt = lc_tf_plot_defaults();
  a.size[0] = opt.width, a.size[1] = opt.height;
  lc_CliParsed p;
  int status = lc_cli_parse(&lc_cli_tfplot, argc, argv, &a, &p);
  if (status != LC_CLI_PROCEED) return status;
  opt.width = a.size[0], opt.height = a.size[1], opt.bins = a.bins;
  if (a.range && parse_range(a.range, &opt.lo, &opt.hi) != 0)
    return lc_cli_usage_error(NAME, "--range %s: needs LO,HI, two finite numbers with LO < HI", a.range);
  opt.has_range = a.range != NULL;
  lc_TF tf;
  if ((status = lc_cli_load_tf(NAME, a.tf, &tf, NULL)) != 0) return status;
  const char *input = p.operands[0];
  char title[1200];
  snprintf(title, sizeof title, "%s: --tf %s", input, a.tf);
  opt.title = title;
  lc_Err err = {0};
  lc_Image *img = NULL;
  lc_Brick *b = NULL;
  status = 1;
  if (lc_atomic_check_not_input(a.output, input, &err) != LC_OK || !(b = lc_brick_open(input, &err))) goto fail;
  if (lc_cli_tf_for_volume(a.tf, b, &tf, &err) != LC_OK) {
    status = 2;
    goto fail;
  }
  if (!(img = lc_tf_plot(b, &tf, &opt, &err))) {
    status = err.code == LC_E_NOMEM ? 1 : 2;
    goto fail;
  }
  if (lc_image_save_png(img, a.output, &err) != LC_OK) goto fail;
  printf("tfplot: %s -> %s: %ux%u, --tf %s over %s's histogram\n", input, a.output, img->width, img->height, a.tf,
         input);
  status = 0;
fail:
  if (status == 2) lc_cli_usage_error(NAME, "%s", err.msg);
  else if (status == 1) lc_cli_failure(NAME, "%s", err.msg);
  lc_image_free(img);
  lc_brick_close(b);
  return status;
}

const lc_CliCommand lc_cli_tfplot = {
  .name = NAME,
  .operands = "FILE.lcv",
  .min_operands = 1,
  .max_operands = 1,
  .summary = "Draws a TF over the volume's histogram (log counts, opacity curve, colour bar) as a PNG.",
  .options = options,
  .notes = "The histogram is summed from the file's block histograms (no voxel is read); the value axis is in\n"
           "input units, HU for a CT in HU. --tf takes what render takes, made for this volume.\n",
  .run = run_tfplot,
};
