#include "cli_diff.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "image.h"
#include "metrics.h"

typedef struct DiffArgs {
  const char *a, *b, *heatmap;
  double scale_max;
  int json;
} DiffArgs;

/* Bad usage: one "lodcast: ..." line; returns the exit status 2. */
__attribute__((format(printf, 1, 2))) static int usage_error(const char *fmt, ...)
{
  va_list ap;
  va_start(ap, fmt);
  fputs("lodcast: ", stderr);
  vfprintf(stderr, fmt, ap);
  fputs(" (see 'lodcast help')\n", stderr);
  va_end(ap);
  return 2;
}

/* Fills args from argv; returns 0, or the exit status 2 after a message. */
static int parse_args(int argc, char **argv, DiffArgs *args)
{
  *args = (DiffArgs){.scale_max = 10.0};
  for (int i = 0; i < argc; i++) {
    const char *a = argv[i];
    if (strcmp(a, "--json") == 0) {
      args->json = 1;
    } else if (strcmp(a, "--heatmap") == 0 || strcmp(a, "--max") == 0) {
      if (i + 1 >= argc) return usage_error("%s needs a value", a);
      const char *val = argv[++i];
      if (strcmp(a, "--heatmap") == 0) {
        args->heatmap = val;
        continue;
      }
      char *end;
      args->scale_max = strtod(val, &end);
      if (end == val || *end || !(args->scale_max > 0) || !isfinite(args->scale_max))
        return usage_error("bad value for --max: %s (a positive Delta E)", val);
    } else if (a[0] == '-' && a[1] != '\0') {
      return usage_error("unknown option %s", a);
    } else if (!args->a) {
      args->a = a;
    } else if (!args->b) {
      args->b = a;
    } else {
      return usage_error("diff takes two images; extra argument %s", a);
    }
  }
  if (!args->b) return usage_error("diff needs two images: diff A.png B.png");
  return 0;
}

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

int lc_cmd_diff(int argc, char **argv)
{
  DiffArgs args;
  int status = parse_args(argc, argv, &args);
  if (status != 0) return status;
  lc_Err err = {0};
  lc_Image *a = NULL, *b = NULL, *heat = NULL;
  float *de = NULL;
  lc_DiffStats st;
  status = 1;
  if (!(a = lc_image_load_png(args.a, &err)) || !(b = lc_image_load_png(args.b, &err))) goto fail;
  if (a->width != b->width || a->height != b->height) {
    lc_fail(&err, LC_E_USAGE, "cannot compare %s (%ux%u) with %s (%ux%u): sizes differ", args.a,
            a->width, a->height, args.b, b->width, b->height);
    goto fail;
  }
  if (args.heatmap && !(de = malloc((size_t)a->width * a->height * sizeof *de))) {
    lc_fail(&err, LC_E_NOMEM, "out of memory for the heat map of %s", args.a);
    goto fail;
  }
  if (lc_image_diff(a, b, &st, de, &err) != LC_OK) goto fail;
  if (args.heatmap) {
    if (!(heat = lc_heatmap(de, a->width, a->height, args.scale_max, &err))) goto fail;
    if (lc_image_save_png(heat, args.heatmap, &err) != LC_OK) goto fail;
  }
  print_stats(&st, args.json);
  if (args.heatmap && !args.json)
    printf("heatmap  %s (%ux%u, dE76 0..%g)\n", args.heatmap, heat->width, heat->height,
           args.scale_max);
  if (fflush(stdout) != 0) {
    lc_fail(&err, LC_E_IO, "cannot write the results to stdout");
    goto fail;
  }
  status = 0;
fail:
  if (status != 0) fprintf(stderr, "lodcast: %s\n", err.msg);
  lc_image_free(a);
  lc_image_free(b);
  lc_image_free(heat);
  free(de);
  return status;
}
