/* `lodcast diff`: the error of one rendering against another, and with
   --fail-above a gate on it for scripts and CI (exit status 3). */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>

#include "atomic_file.h"
#include "cli_commands.h"
#include "lodcast.h"

static const char NAME[] = "diff";

/* The exit status of a comparison whose error is over --fail-above: apart
   from 1 (a file could not be read) and 2 (bad usage), so a gate can tell
   "too different" from "could not compare". */
enum { EXIT_OVER_LIMIT = 3 };

typedef struct DiffArgs {
  const char *heatmap;
  double scale_max;
  int json;
  double fail_above; /* --fail-above: the largest CIE76 Delta E that passes */
  int p99;           /* gate on the 99th percentile instead of the mean */
} DiffArgs;

static const lc_CliOption options[] = {
  {.name = "--heatmap", .kind = LC_CLI_STRING, .offset = offsetof(DiffArgs, heatmap), .value = "OUT.png",
   .help = "write a CIE76 Delta E heat map with a legend"},
  {.name = "--max", .kind = LC_CLI_DOUBLE, .offset = offsetof(DiffArgs, scale_max), .value = "DE",
   .help = "the heat map's top Delta E (default 10)", .lo = LC_CLI_POSITIVE, .hi = LC_CLI_UNBOUNDED},
  {.name = "--json", .kind = LC_CLI_FLAG, .offset = offsetof(DiffArgs, json),
   .help = "one JSON object instead of text"},
  {.name = "--fail-above", .kind = LC_CLI_DOUBLE, .offset = offsetof(DiffArgs, fail_above), .value = "DE",
   .help = "exit with status 3 when the mean CIE76 Delta E is above DE", .lo = 0, .hi = LC_CLI_UNBOUNDED},
  {.name = "--p99", .kind = LC_CLI_FLAG, .offset = offsetof(DiffArgs, p99),
   .help = "with --fail-above: gate on the 99th percentile of the CIE76 Delta E instead of the mean"},
  {NULL},
};

/* A JSON number, or null for infinity (JSON has no inf). */
static void print_json_number(double v)
{
  if (isfinite(v)) printf("%.9g", v);
  else fputs("null", stdout);
}

static void print_stats(const lc_DiffStats *st, int json)
{
  if (json) {
    printf("{\"width\": %u, \"height\": %u, ", st->width, st->height);
    printf("\"de76\": {\"mean\": %.9g, \"p99\": %.9g, \"max\": %.9g}, ", st->de76_mean,
           st->de76_p99, st->de76_max);
    printf("\"de2000\": {\"mean\": %.9g, \"p99\": %.9g, \"max\": %.9g}, ", st->de2000_mean,
           st->de2000_p99, st->de2000_max);
    printf("\"rmse\": %.9g, \"psnr\": ", st->rmse);
    print_json_number(st->psnr);
    printf("}\n");
    return;
  }
  printf("size     %ux%u\n", st->width, st->height);
  printf("dE76     mean %9.4f  p99 %9.4f  max %9.4f\n", st->de76_mean, st->de76_p99, st->de76_max);
  printf("dE2000   mean %9.4f  p99 %9.4f  max %9.4f\n", st->de2000_mean, st->de2000_p99,
         st->de2000_max);
  printf("rmse          %9.4f\n", st->rmse);
  if (isfinite(st->psnr)) printf("psnr          %9.4f dB\n", st->psnr);
  else printf("psnr          %9s\n", "inf");
}

/* The CIE76 heat map of the per-pixel Delta E de (w x h) into *heat, written to
   args->heatmap. LC_OK, or a status with err set (*heat may be set: the caller frees it). */
static int write_heatmap(const float *de, uint32_t w, uint32_t h, const DiffArgs *args, lc_Image **heat, lc_Err *err)
{
  if (!(*heat = lc_heatmap(de, w, h, args->scale_max, err))) return err->code;
  return lc_image_save_png(*heat, args->heatmap, err);
}

static int run_diff(int argc, char **argv)
{
  DiffArgs args = {.scale_max = 10.0};
  lc_CliParsed p;
  int status = lc_cli_parse(&lc_cli_diff, argc, argv, &args, &p);
  if (status != LC_CLI_PROCEED) return status;
  int gate = lc_cli_given(&lc_cli_diff, &p, "--fail-above");
  if (args.p99 && !gate) return lc_cli_usage_error(NAME, "--p99 goes with --fail-above DE");
  const char *pa = p.operands[0], *pb = p.operands[1];
  lc_Err err = {0};
  lc_Image *a = NULL, *b = NULL, *heat = NULL;
  float *de = NULL;
  lc_DiffStats st;
  status = 1;
  if (args.heatmap && (lc_atomic_check_not_input(args.heatmap, pa, &err) != LC_OK ||
                       lc_atomic_check_not_input(args.heatmap, pb, &err) != LC_OK))
    goto fail;
  if (!(a = lc_image_load_png(pa, &err)) || !(b = lc_image_load_png(pb, &err))) goto fail;
  if (a->width != b->width || a->height != b->height) {
    lc_fail(&err, LC_E_USAGE, "cannot compare %s (%ux%u) with %s (%ux%u): sizes differ", pa, a->width, a->height,
            pb, b->width, b->height);
    goto fail;
  }
  if (args.heatmap && !(de = malloc((size_t)a->width * a->height * sizeof *de))) {
    lc_fail(&err, LC_E_NOMEM, "out of memory for the heat map of %s", pa);
    goto fail;
  }
  if (lc_image_diff(a, b, &st, de, &err) != LC_OK) goto fail;
  if (args.heatmap && write_heatmap(de, a->width, a->height, &args, &heat, &err) != LC_OK) goto fail;
  print_stats(&st, args.json);
  if (args.heatmap && !args.json)
    printf("heatmap  %s (%ux%u, dE76 0..%g)\n", args.heatmap, heat->width, heat->height, args.scale_max);
  status = 0;
  double gated = args.p99 ? st.de76_p99 : st.de76_mean;
  if (gate && gated > args.fail_above) {
    fprintf(stderr, "lodcast: %s: %s and %s differ: dE76 %s %.4f is above %g\n", NAME, pa, pb,
            args.p99 ? "p99" : "mean", gated, args.fail_above);
    status = EXIT_OVER_LIMIT;
  }
fail:
  if (status == 1) lc_cli_failure(NAME, "%s", err.msg);
  lc_image_free(a);
  lc_image_free(b);
  lc_image_free(heat);
  free(de);
  return status;
}

const lc_CliCommand lc_cli_diff = {
  .name = NAME,
  .operands = "A.png B.png",
  .min_operands = 2,
  .max_operands = 2,
  .summary = "Compares two images: CIE76 and CIEDE2000 Delta E (mean, p99, max), RMSE and PSNR; alpha is ignored.",
  .options = options,
  .notes = "Exit status: 0 compared (and within --fail-above), 1 a file could not be read or the sizes differ,\n"
           "2 bad usage, 3 the mean (--p99: 99th percentile) CIE76 Delta E is above --fail-above DE.\n",
  .run = run_diff,
};
