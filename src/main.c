/* lodcast command line: prep, info, export, paths. */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>

#include "brickfile.h"
#include "cli_diff.h"
#include "cli_render.h"
#include "export.h"
#include "info.h"
#include "lua_run.h"
#include "paths.h"
#include "prep.h"
#include "source.h"

#define LODCAST_VERSION "0.1.0"

static const char usage[] =
  "usage: lodcast COMMAND ...\n"
  "  prep INPUT -o OUT.lcv [--block 16] [--bins 32] [--zstd 3] [--threads N] [--quiet]\n"
  "       [--dims X,Y,Z --type u8|i8|u16|i16|u32|i32|f32 --endian little|big\n"
  "        --spacing a,b,c --offset N]   (headerless raw input)\n"
  "       INPUT: .nrrd/.nhdr, .nii/.nii.gz, .mha/.mhd, a raw file, or a generator\n"
  "       gen:marschner-lobb:N, gen:sphere-shells:X,Y,Z, gen:noise:X,Y,Z[:seed],\n"
  "       gen:upscale:FACTOR:FILE\n"
  "  info FILE.lcv [--json] [--block I]\n"
  "  export FILE.lcv --level L -o OUT.nrrd\n"
  "  render FILE.lcv -o OUT.png [--size WxH] [--tf PRESET|FILE.lua] [--eye x,y,z] [--target x,y,z]\n"
  "       [--up x,y,z] [--fov DEG | --ortho H] [--step S] [--sampling nb|ii] [--level L]\n"
  "       [--background r,g,b] [--ert A] [--device SEL] [--reference] [--verbose]\n"
  "  SCRIPT.lua [args...]   run a Lua script (also: script FILE [args...])\n"
  "  diff A.png B.png [--heatmap OUT.png] [--max DE] [--json]\n"
  "  paths      where the kernels and the Lua library are found\n"
  "  version\n";

/* Misuse: one line naming the problem; `lodcast help` has the whole usage. */
static int die_usage(const char *msg)
{
  fprintf(stderr, "lodcast: %s (see 'lodcast help')\n", msg);
  return 2;
}

static int report(const lc_Err *err)
{
  fprintf(stderr, "lodcast: %s\n", err->msg);
  return 1;
}

/* Parses a whole unsigned decimal in [lo, hi]; -1 on anything else. */
static int parse_uint(const char *s, unsigned long long lo, unsigned long long hi, unsigned long long *out)
{
  char *end;
  errno = 0;
  if (!s || !*s || *s == '-') return -1;
  unsigned long long v = strtoull(s, &end, 10);
  if (errno || *end || v < lo || v > hi) return -1;
  *out = v;
  return 0;
}

static int parse_triple_u32(const char *s, uint32_t out[3])
{
  unsigned long long v[3];
  char buf[128], *save = NULL, *tok;
  snprintf(buf, sizeof buf, "%s", s);
  tok = strtok_r(buf, ",", &save);
  for (int a = 0; a < 3; a++, tok = strtok_r(NULL, ",", &save))
    if (parse_uint(tok, 1, LC_MAX_AXIS, &v[a]) != 0) return -1;
  if (tok) return -1;
  for (int a = 0; a < 3; a++) out[a] = (uint32_t)v[a];
  return 0;
}

static int parse_triple_f64(const char *s, double out[3])
{
  char *end;
  for (int a = 0; a < 3; a++) {
    out[a] = strtod(s, &end);
    if (end == s || !(out[a] > 0) || out[a] > 1e9) return -1;
    if (a < 2 && *end != ',') return -1;
    s = end + (a < 2);
  }
  return *end ? -1 : 0;
}

static double peak_rss_mib(void)
{
  struct rusage ru;
  getrusage(RUSAGE_SELF, &ru);
  return (double)ru.ru_maxrss / 1024.0;
}

/* Value of option argv[*i] (its next word), advancing *i; NULL when missing. */
static const char *option_value(int argc, char **argv, int *i)
{
  return *i + 1 < argc ? argv[++*i] : NULL;
}

static int cmd_prep(int argc, char **argv)
{
  lc_PrepOptions opt = lc_prep_defaults();
  lc_RawOptions raw = {.type = 0, .spacing = {1, 1, 1}};
  const char *input = NULL, *output = NULL;
  int have_type = 0;
  unsigned long long v;
  static const char *const valued[] = {"-o", "--block", "--bins", "--zstd", "--threads", "--dims",
                                        "--type", "--endian", "--spacing", "--offset"};
  for (int i = 0; i < argc; i++) {
    const char *a = argv[i], *val = NULL;
    if (strcmp(a, "--quiet") == 0) {
      opt.progress = 0;
      continue;
    }
    if (a[0] != '-' || a[1] == '\0') {
      if (input) return die_usage("prep takes one INPUT");
      input = a;
      continue;
    }
    int known = 0;
    for (size_t k = 0; k < sizeof valued / sizeof valued[0]; k++) known |= strcmp(a, valued[k]) == 0;
    if (!known) {
      fprintf(stderr, "lodcast: unknown option %s (see 'lodcast help')\n", a);
      return 2;
    }
    if (!(val = option_value(argc, argv, &i))) {
      fprintf(stderr, "lodcast: %s needs a value\n", a);
      return 2;
    }
    if (strcmp(a, "-o") == 0) output = val;
    else if (strcmp(a, "--block") == 0 && parse_uint(val, 1, 1024, &v) == 0) opt.block = (uint32_t)v;
    else if (strcmp(a, "--bins") == 0 && parse_uint(val, 1, 1 << 20, &v) == 0) opt.bins = (uint32_t)v;
    else if (strcmp(a, "--zstd") == 0 && parse_uint(val, 0, 99, &v) == 0) opt.zstd_level = (int)v;
    else if (strcmp(a, "--threads") == 0 && parse_uint(val, 1, 4096, &v) == 0) opt.threads = (int)v;
    else if (strcmp(a, "--dims") == 0 && parse_triple_u32(val, raw.dims) == 0) raw.has_dims = 1;
    else if (strcmp(a, "--type") == 0 && lc_voxel_parse(val, &raw.type) == 0) have_type = 1;
    else if (strcmp(a, "--endian") == 0 && (strcmp(val, "little") == 0 || strcmp(val, "big") == 0))
      raw.big_endian = strcmp(val, "big") == 0;
    else if (strcmp(a, "--spacing") == 0 && parse_triple_f64(val, raw.spacing) == 0) continue;
    else if (strcmp(a, "--offset") == 0 && parse_uint(val, 0, UINT64_MAX, &v) == 0) raw.offset = v;
    else {
      fprintf(stderr, "lodcast: bad value for %s: %s\n", a, val);
      return 2;
    }
  }
  if (!input || !output) return die_usage("prep needs INPUT and -o OUT.lcv");
  if (raw.has_dims != have_type) return die_usage("raw input needs both --dims and --type");
  lc_Err err = {0};
  if (lc_prep_check_options(&opt, &err) != LC_OK) {
    fprintf(stderr, "lodcast: %s\n", err.msg);
    return 2;
  }
  lc_Source *src = lc_source_open(input, &raw, &err);
  if (!src) return report(&err);
  lc_PrepStats st;
  int rc = lc_prep(src, output, &opt, &st, &err);
  const lc_SourceInfo info = src->info;
  lc_source_close(src);
  if (rc != LC_OK) return report(&err);
  printf("prep: %s -> %s: %ux%ux%u %s, %u blocks of %u^3, %.1f MB in %.2f s (%.1f MB/s input; "
         "scan %.2f s), file %.1f MB (%.2f:1), quantisation step %.9g%s, peak RSS %.1f MiB\n",
         input, output, info.dims[0], info.dims[1], info.dims[2], lc_voxel_name(info.type),
         st.nblocks, opt.block, st.input_bytes / 1e6, st.seconds, st.input_bytes / 1e6 / st.seconds,
         st.scan_seconds, st.file_bytes / 1e6, (double)st.input_bytes / (double)st.file_bytes,
         st.quant.scale, st.quant.exact ? " (exact)" : "", peak_rss_mib());
  return 0;
}

static int cmd_info(int argc, char **argv)
{
  const char *path = NULL;
  int json = 0, have_block = 0;
  unsigned long long block = 0;
  for (int i = 0; i < argc; i++) {
    if (strcmp(argv[i], "--json") == 0) json = 1;
    else if (strcmp(argv[i], "--block") == 0) {
      const char *val = option_value(argc, argv, &i);
      if (parse_uint(val, 0, UINT32_MAX, &block) != 0) return die_usage("--block needs an index");
      have_block = 1;
    } else if (!path && argv[i][0] != '-') path = argv[i];
    else return die_usage("bad info argument");
  }
  if (!path) return die_usage("info needs FILE.lcv");
  lc_Err err = {0};
  lc_Brick *b = lc_brick_open(path, &err);
  if (!b) return report(&err);
  int rc = have_block ? lc_info_print_block(stdout, b, (uint32_t)block, json, &err) : LC_OK;
  if (!have_block) lc_info_print(stdout, b, json);
  lc_brick_close(b);
  return rc == LC_OK ? 0 : report(&err);
}

static int cmd_export(int argc, char **argv)
{
  const char *path = NULL, *output = NULL;
  unsigned long long level = 0;
  int have_level = 0;
  for (int i = 0; i < argc; i++) {
    if (strcmp(argv[i], "-o") == 0) {
      output = option_value(argc, argv, &i);
    } else if (strcmp(argv[i], "--level") == 0) {
      if (parse_uint(option_value(argc, argv, &i), 0, LC_MAX_LEVELS - 1, &level) != 0)
        return die_usage("--level needs a level number");
      have_level = 1;
    } else if (!path && argv[i][0] != '-') path = argv[i];
    else return die_usage("bad export argument");
  }
  if (!path || !output || !have_level) return die_usage("export needs FILE.lcv --level L -o OUT.nrrd");
  lc_Err err = {0};
  lc_Brick *b = lc_brick_open(path, &err);
  if (!b) return report(&err);
  int rc = lc_export_nrrd(b, (int)level, output, &err);
  lc_brick_close(b);
  return rc == LC_OK ? 0 : report(&err);
}

static int cmd_paths(void)
{
  char dir[4096];
  if (lc_data_dir(dir, sizeof dir) != 0) {
    fprintf(stderr, "lodcast: cannot find the kernels and Lua library (set LODCAST_DATA)\n");
    return 1;
  }
  printf("kernels: %s/kernels\nlua: %s/lua\n", dir, dir);
  return 0;
}

int main(int argc, char **argv)
{
  if (argc < 2) return die_usage("no command");
  const char *cmd = argv[1];
  if (strcmp(cmd, "prep") == 0) return cmd_prep(argc - 2, argv + 2);
  if (strcmp(cmd, "info") == 0) return cmd_info(argc - 2, argv + 2);
  if (strcmp(cmd, "export") == 0) return cmd_export(argc - 2, argv + 2);
  size_t len = strlen(cmd);
  if (len > 4 && strcmp(cmd + len - 4, ".lua") == 0) return lc_run_script(argc - 1, argv + 1);
  if (strcmp(cmd, "script") == 0 && argc > 2) return lc_run_script(argc - 2, argv + 2);
  if (strcmp(cmd, "render") == 0) return lc_cmd_render(argc - 2, argv + 2);
  if (strcmp(cmd, "paths") == 0) return cmd_paths();
  if (strcmp(cmd, "diff") == 0) return lc_cmd_diff(argc - 2, argv + 2);
  if (strcmp(cmd, "version") == 0 || strcmp(cmd, "--version") == 0) {
    printf("lodcast %s\n", LODCAST_VERSION);
    return 0;
  }
  if (strcmp(cmd, "help") == 0 || strcmp(cmd, "--help") == 0 || strcmp(cmd, "-h") == 0) {
    fputs(usage, stdout);
    return 0;
  }
  fprintf(stderr, "lodcast: unknown command '%s' (see 'lodcast help')\n", cmd);
  return 2;
}
