/* `lodcast prep`: a volume (file or generator) into a brick file. */
#include <stddef.h>
#include <stdio.h>
#include <string.h>
#include <sys/resource.h>

#include "cli_commands.h"
#include "lodcast.h"

static const char NAME[] = "prep";

typedef struct PrepArgs {
  const char *output, *range;
  lc_PrepOptions opt;
  lc_RawOptions raw;
  int quiet, type, big_endian;
} PrepArgs;

static int parse_type(const char *word, int *out)
{
  lc_VoxelType t;
  if (lc_voxel_parse(word, &t) != 0) return -1;
  *out = (int)t;
  return 0;
}

static int parse_endian(const char *word, int *out)
{
  if (strcmp(word, "little") != 0 && strcmp(word, "big") != 0) return -1;
  *out = strcmp(word, "big") == 0;
  return 0;
}

/* The bounds are lc_prep_check_options's, so a bad value gets its range in one
   message; the library checks again (and that --block is a power of two). */
static const lc_CliOption options[] = {
  {.name = "-o", .kind = LC_CLI_STRING, .offset = offsetof(PrepArgs, output), .value = "OUT.lcv",
   .help = "the brick file to write", .required = 1},
  {.name = "--block", .kind = LC_CLI_U32, .offset = offsetof(PrepArgs, opt.block), .value = "B",
   .help = "block edge: 8, 16, 32 or 64 (default 16)", .lo = 8, .hi = 64},
  {.name = "--bins", .kind = LC_CLI_U32, .offset = offsetof(PrepArgs, opt.bins), .value = "N",
   .help = "histogram bins per block (default 32)", .lo = LC_MIN_BINS, .hi = LC_MAX_BINS},
  {.name = "--zstd", .kind = LC_CLI_INT, .offset = offsetof(PrepArgs, opt.zstd_level), .value = "L",
   .help = "zstd level, 1..19 (default 2)", .lo = 1, .hi = 19},
  {.name = "--threads", .kind = LC_CLI_INT, .offset = offsetof(PrepArgs, opt.threads), .value = "N",
   .help = "compression threads (default: one per CPU)", .lo = 1, .hi = 256},
  {.name = "--range", .kind = LC_CLI_STRING, .offset = offsetof(PrepArgs, range), .value = "LO,HI|pA,pB",
   .help = "clamp values to LO..HI, or to the A-th..B-th percentiles, before quantising"},
  {.name = "--quiet", .kind = LC_CLI_FLAG, .offset = offsetof(PrepArgs, quiet), .help = "no progress bars"},
  {.name = "--dims", .kind = LC_CLI_DIMS, .offset = offsetof(PrepArgs, raw.dims), .value = "X,Y,Z",
   .help = "raw input: voxels per axis", .lo = 1, .hi = LC_MAX_AXIS},
  {.name = "--type", .kind = LC_CLI_ENUM, .offset = offsetof(PrepArgs, type), .value = "u8|i8|u16|i16|u32|i32|f32",
   .help = "raw input: voxel type", .parse = parse_type},
  {.name = "--endian", .kind = LC_CLI_ENUM, .offset = offsetof(PrepArgs, big_endian), .value = "little|big",
   .help = "raw input: byte order (default little)", .parse = parse_endian},
  {.name = "--spacing", .kind = LC_CLI_TRIPLE, .offset = offsetof(PrepArgs, raw.spacing), .value = "a,b,c",
   .help = "raw input: mm per voxel (default 1,1,1)", .lo = LC_CLI_POSITIVE, .hi = 1e9},
  {.name = "--offset", .kind = LC_CLI_U64, .offset = offsetof(PrepArgs, raw.offset), .value = "N",
   .help = "raw input: bytes to skip (default 0)"},
  {NULL},
};

static double peak_rss_mib(void)
{
  struct rusage ru;
  getrusage(RUSAGE_SELF, &ru);
  return (double)ru.ru_maxrss / 1024.0;
}

/* ", clamped to LO..HI (--range SPEC: B below, A above)", or nothing without --range. */
static void print_clamp(const lc_Quant *q)
{
  if (q->range.kind == LC_RANGE_ALL) return;
  const char *p = q->range.kind == LC_RANGE_PERCENTILES ? "p" : "";
  printf(", clamped to %.9g .. %.9g (--range %s%g,%s%g: %llu below, %llu above)", q->clamp_lo, q->clamp_hi, p,
         q->range.lo, p, q->range.hi, (unsigned long long)q->clamped_below, (unsigned long long)q->clamped_above);
}

static void print_summary(const char *input, const PrepArgs *a, const lc_SourceInfo *info, const lc_PrepStats *st)
{
  printf("prep: %s -> %s: %ux%ux%u %s, %u blocks of %u^3, %.1f MB in %.2f s (%.1f MB/s input; "
         "scan %.2f s), file %.1f MB (%.2f:1), quantisation step %.9g%s",
         input, a->output, info->dims[0], info->dims[1], info->dims[2], lc_voxel_name(info->type), st->nblocks,
         a->opt.block, st->input_bytes / 1e6, st->seconds, st->input_bytes / 1e6 / st->seconds, st->scan_seconds,
         st->file_bytes / 1e6, (double)st->input_bytes / (double)st->file_bytes, st->quant.scale,
         st->quant.exact ? " (exact)" : "");
  print_clamp(&st->quant);
  printf(", peak RSS %.1f MiB\n", peak_rss_mib());
}

static int run_prep(int argc, char **argv)
{
  PrepArgs a = {.opt = lc_prep_defaults(), .raw = {.spacing = {1, 1, 1}}};
  lc_CliParsed p;
  int status = lc_cli_parse(&lc_cli_prep, argc, argv, &a, &p);
  if (status != LC_CLI_PROCEED) return status;
  a.opt.progress = !a.quiet && !lc_cli_quiet();
  a.raw.has_dims = lc_cli_given(&lc_cli_prep, &p, "--dims") != 0;
  a.raw.type = (lc_VoxelType)a.type;
  a.raw.big_endian = a.big_endian;
  if (a.raw.has_dims != (lc_cli_given(&lc_cli_prep, &p, "--type") != 0))
    return lc_cli_usage_error(NAME, "raw input needs both --dims and --type");
  lc_Err err = {0};
  if (a.range && lc_prep_parse_range(a.range, &a.opt.range, &err) != LC_OK)
    return lc_cli_usage_error(NAME, "%s", err.msg);
  if (lc_prep_check_options(&a.opt, &err) != LC_OK) return lc_cli_usage_error(NAME, "%s", err.msg);
  lc_Source *src = lc_source_open(p.operands[0], &a.raw, &err);
  if (!src) return lc_cli_failure(NAME, "%s", err.msg);
  lc_PrepStats st;
  int rc = lc_prep(src, a.output, &a.opt, &st, &err);
  const lc_SourceInfo info = *lc_source_info(src);
  lc_source_close(src);
  if (rc != LC_OK) return lc_cli_failure(NAME, "%s", err.msg);
  print_summary(p.operands[0], &a, &info, &st);
  return 0;
}

static const char notes[] =
  "INPUT: .nrrd/.nhdr, .nii/.nii.gz, .mha/.mhd, a headerless raw file (with --dims and --type),\n"
  "or a generator: gen:marschner-lobb:N, gen:sphere-shells:X,Y,Z, gen:noise:X,Y,Z[:seed],\n"
  "gen:upscale:FACTOR:FILE\n";

const lc_CliCommand lc_cli_prep = {
  .name = NAME,
  .operands = "INPUT",
  .min_operands = 1,
  .max_operands = 1,
  .summary = "Cuts a volume into blocks with a resolution pyramid and writes the brick file (.lcv).",
  .options = options,
  .notes = notes,
  .run = run_prep,
};
