/* `lodcast info`: a brick file's header and sizes per level, one block's
   metadata, or the whole volume's histogram, as text or JSON. */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "cli_commands.h"
#include "lodcast.h"

static const char NAME[] = "info";

typedef struct LevelTotals {
  uint64_t raw[LC_MAX_LEVELS], compressed[LC_MAX_LEVELS], raw_all, compressed_all;
} LevelTotals;

/* Raw and compressed bytes per level, over all blocks. */
static void level_totals(const lc_Brick *b, LevelTotals *t)
{
  memset(t, 0, sizeof *t);
  for (uint32_t k = 0; k < lc_brick_header(b)->levels; k++) {
    t->raw[k] = lc_brick_level_bytes(lc_brick_header(b), (int)k) * lc_brick_header(b)->nblocks;
    for (uint32_t i = 0; i < lc_brick_header(b)->nblocks; i++) t->compressed[k] += lc_brick_block(b, i)->csize[k];
    t->raw_all += t->raw[k];
    t->compressed_all += t->compressed[k];
  }
}

/* The index -> world affine (rows of [A | origin], voxel centres) and the world box. */
static void print_text_orientation(FILE *out, const lc_BrickHeader *h)
{
  double lo[3], hi[3];
  lc_brick_world_bounds(h, lo, hi);
  fprintf(out, "space:        %s\n", lc_space_name(h->space));
  for (int r = 0; r < 3; r++)
    fprintf(out, "%s[%12.6g %12.6g %12.6g | %12.6g ]%s\n", r ? "              " : "affine:       ", h->affine[r][0],
            h->affine[r][1], h->affine[r][2], h->origin[r], r ? "" : "  world = A * (i, j, k) + origin, voxel centres");
  fprintf(out, "world box:    %.6g .. %.6g x %.6g .. %.6g x %.6g .. %.6g mm\n", lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]);
}

static void print_text(FILE *out, const lc_Brick *b, const LevelTotals *t)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  uint64_t file_bytes = h->data_offset + h->data_bytes;
  fprintf(out, "file:         %s (%llu bytes)\n", lc_brick_path(b), (unsigned long long)file_bytes);
  fprintf(out, "dims:         %u x %u x %u\n", h->dims[0], h->dims[1], h->dims[2]);
  fprintf(out, "spacing:      %g x %g x %g mm\n", h->spacing[0], h->spacing[1], h->spacing[2]);
  print_text_orientation(out, h);
  fprintf(out, "input type:   %s\n", lc_voxel_name(h->input_type));
  fprintf(out, "stored type:  %s\n", lc_voxel_name(h->stored_type));
  fprintf(out, "value range:  %.9g .. %.9g\n", h->value_min, h->value_max);
  fprintf(out, "units:        %s\n", lc_units_name(lc_volume_units(h)));
  if (h->range.kind != LC_RANGE_ALL) {
    const char *p = h->range.kind == LC_RANGE_PERCENTILES ? "p" : "";
    fprintf(out, "clamp:        %.9g .. %.9g (--range %s%g,%s%g) of input %.9g .. %.9g: %llu voxels below, %llu above\n",
            h->clamp_lo, h->clamp_hi, p, h->range.lo, p, h->range.hi, h->input_min, h->input_max,
            (unsigned long long)h->clamped_below, (unsigned long long)h->clamped_above);
  }
  fprintf(out, "quantisation: value = %.9g + %.9g * stored (step %.9g%s)\n", h->quant_offset,
          h->quant_scale, h->quant_scale, h->quant_scale == 1.0 ? ", exact" : "");
  fprintf(out, "block:        %u (levels L0..L%u)\n", h->block, h->levels - 1);
  fprintf(out, "block grid:   %u x %u x %u = %u blocks\n", h->grid[0], h->grid[1], h->grid[2], h->nblocks);
  fprintf(out, "histogram:    %u bins over stored %u..%u\n", h->bins, h->stored_min, h->stored_max);
  fprintf(out, "level  dims              raw bytes      compressed     ratio\n");
  for (uint32_t k = 0; k < h->levels; k++) {
    uint32_t d[3];
    lc_brick_level_dims(h, (int)k, d);
    fprintf(out, "L%-5u %-5u x %-5u x %-5u %-14llu %-14llu %.2f\n", k, d[0], d[1], d[2],
            (unsigned long long)t->raw[k], (unsigned long long)t->compressed[k],
            t->compressed[k] ? (double)t->raw[k] / (double)t->compressed[k] : 0.0);
  }
  fprintf(out, "compression:  %.2f:1 (all levels), input %llu bytes -> file %llu bytes (%.2f:1)\n",
          (double)t->raw_all / (double)t->compressed_all, (unsigned long long)h->input_bytes,
          (unsigned long long)file_bytes, (double)h->input_bytes / (double)file_bytes);
}

static void print_json_string(FILE *out, const char *s)
{
  fputc('"', out);
  for (; *s; s++) {
    if (*s == '"' || *s == '\\') fprintf(out, "\\%c", *s);
    else if ((unsigned char)*s < 0x20) fprintf(out, "\\u%04x", (unsigned char)*s);
    else fputc(*s, out);
  }
  fputc('"', out);
}

/* A number as JSON has it: JSON has no inf or nan, so those are null (a
   header value can be infinite: only value_min <= value_max is checked). */
static void print_json_number(FILE *out, const char *before, double v, const char *fmt)
{
  fputs(before, out);
  if (isfinite(v)) fprintf(out, fmt, v);
  else fputs("null", out);
}

/* prep's --range as a JSON object, or null for a file without one. */
static void print_json_clamp(FILE *out, const lc_BrickHeader *h)
{
  if (h->range.kind == LC_RANGE_ALL) {
    fputs("null", out);
    return;
  }
  fprintf(out, "{\"by\": \"%s\"", h->range.kind == LC_RANGE_PERCENTILES ? "percentiles" : "values");
  print_json_number(out, ", \"asked\": [", h->range.lo, "%.17g");
  print_json_number(out, ", ", h->range.hi, "%.17g");
  print_json_number(out, "], \"range\": [", h->clamp_lo, "%.17g");
  print_json_number(out, ", ", h->clamp_hi, "%.17g");
  print_json_number(out, "], \"input_range\": [", h->input_min, "%.17g");
  print_json_number(out, ", ", h->input_max, "%.17g");
  fprintf(out, "], \"below\": %llu, \"above\": %llu}", (unsigned long long)h->clamped_below,
          (unsigned long long)h->clamped_above);
}

static void print_json(FILE *out, const lc_Brick *b, const LevelTotals *t)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  fprintf(out, "{\"file\": ");
  print_json_string(out, lc_brick_path(b));
  fprintf(out, ", \"file_bytes\": %llu, \"dims\": [%u, %u, %u], ",
          (unsigned long long)(h->data_offset + h->data_bytes), h->dims[0], h->dims[1], h->dims[2]);
  for (int a = 0; a < 3; a++) print_json_number(out, a ? ", " : "\"spacing\": [", h->spacing[a], "%.17g");
  fprintf(out, "], \"version\": %u, \"space\": \"%s\", \"affine\": [", h->version, lc_space_name(h->space));
  for (int r = 0; r < 3; r++)
    for (int c = 0; c < 3; c++) print_json_number(out, c ? ", " : r ? "], [" : "[", h->affine[r][c], "%.17g");
  for (int r = 0; r < 3; r++) print_json_number(out, r ? ", " : "]], \"origin\": [", h->origin[r], "%.17g");
  double lo[3], hi[3];
  lc_brick_world_bounds(h, lo, hi);
  for (int r = 0; r < 3; r++) print_json_number(out, r ? ", " : "], \"bounds\": [[", lo[r], "%.17g");
  for (int r = 0; r < 3; r++) print_json_number(out, r ? ", " : "], [", hi[r], "%.17g");
  fprintf(out, "]], \"input_type\": \"%s\", \"stored_type\": \"%s\", ", lc_voxel_name(h->input_type),
          lc_voxel_name(h->stored_type));
  print_json_number(out, "\"range\": [", h->value_min, "%.17g");
  print_json_number(out, ", ", h->value_max, "%.17g");
  fputs("], \"clamp\": ", out);
  print_json_clamp(out, h);
  print_json_number(out, ", \"quant_offset\": ", h->quant_offset, "%.17g");
  print_json_number(out, ", \"quant_step\": ", h->quant_scale, "%.17g");
  fprintf(out, ", \"stored_range\": [%u, %u], ", h->stored_min, h->stored_max);
  fprintf(out, "\"block\": %u, \"levels\": %u, \"bins\": %u, \"grid\": [%u, %u, %u], \"blocks\": %u, ",
          h->block, h->levels, h->bins, h->grid[0], h->grid[1], h->grid[2], h->nblocks);
  fprintf(out, "\"input_bytes\": %llu, \"level_bytes\": [", (unsigned long long)h->input_bytes);
  for (uint32_t k = 0; k < h->levels; k++)
    fprintf(out, "%s{\"level\": %u, \"raw\": %llu, \"compressed\": %llu}", k ? ", " : "", k,
            (unsigned long long)t->raw[k], (unsigned long long)t->compressed[k]);
  print_json_number(out, "], \"compression_ratio\": ", (double)t->raw_all / (double)t->compressed_all, "%.6g");
  fprintf(out, "}\n");
}

/* The summary of b, as text or as one JSON object. */
static void print_file(FILE *out, const lc_Brick *b, int json)
{
  LevelTotals t;
  level_totals(b, &t);
  if (json) print_json(out, b, &t);
  else print_text(out, b, &t);
}

/* Table entry `block` of b (its position, range, mean, RMS per level, frame
   sizes, histogram), as text or as one JSON object. */
static void print_block(FILE *out, const lc_Brick *b, uint32_t block, int json)
{
  const lc_BrickHeader *h = lc_brick_header(b);
  const lc_BlockMeta *m = lc_brick_block(b, block);
  const uint32_t *hist = lc_brick_histogram(b, block);
  uint32_t ext[3];
  lc_brick_block_extent(h, m->pos, ext);
  if (json) {
    fprintf(out, "{\"block\": %u, \"grid\": [%u, %u, %u], \"extent\": [%u, %u, %u], \"min\": %u, "
            "\"max\": %u", block, m->pos[0], m->pos[1], m->pos[2], ext[0], ext[1], ext[2], m->min, m->max);
    print_json_number(out, ", \"mean\": ", m->mean, "%.9g");
    for (uint32_t k = 0; k < h->levels; k++) print_json_number(out, k ? ", " : ", \"rms\": [", m->rms[k], "%.9g");
    fprintf(out, "], \"frame_bytes\": [");
    for (uint32_t k = 0; k < h->levels; k++) fprintf(out, "%s%u", k ? ", " : "", m->csize[k]);
    fprintf(out, "], \"histogram\": [");
    for (uint32_t i = 0; i < h->bins; i++) fprintf(out, "%s%u", i ? ", " : "", hist[i]);
    fprintf(out, "]}\n");
    return;
  }
  fprintf(out, "block %u at grid (%u, %u, %u), %u x %u x %u real voxels\n", block, m->pos[0],
          m->pos[1], m->pos[2], ext[0], ext[1], ext[2]);
  fprintf(out, "stored min %u, max %u, mean %.6g\n", m->min, m->max, m->mean);
  for (uint32_t k = 0; k < h->levels; k++)
    fprintf(out, "L%u  rms %-12.6g frame %u bytes\n", k, m->rms[k], m->csize[k]);
  fprintf(out, "histogram:");
  for (uint32_t i = 0; i < h->bins; i++) fprintf(out, " %u", hist[i]);
  fprintf(out, "\n");
}

/* The percentiles --histogram prints. */
static const double shown_percentiles[] = {0.1, 1, 5, 25, 50, 75, 95, 99, 99.9};
enum { SHOWN_PERCENTILES = sizeof shown_percentiles / sizeof shown_percentiles[0] };

/* The whole-volume histogram of b (from the block histograms) and its
   percentiles, as text (a row per bin with a bar) or as one JSON object. */
static void print_histogram(FILE *out, const lc_Brick *b, const lc_Histogram *hist, int json)
{
  const char *units = lc_units_name(lc_volume_units(lc_brick_header(b)));
  if (json) {
    fprintf(out, "{\"file\": ");
    print_json_string(out, lc_brick_path(b));
    fprintf(out, ", \"units\": \"%s\", \"bins\": %u, \"voxels\": %llu", units, hist->bins,
            (unsigned long long)hist->total);
    for (uint32_t i = 0; i <= hist->bins; i++) print_json_number(out, i ? ", " : ", \"edges\": [", hist->edges[i], "%.17g");
    fputs("], \"counts\": [", out);
    for (uint32_t i = 0; i < hist->bins; i++) fprintf(out, "%s%llu", i ? ", " : "", (unsigned long long)hist->counts[i]);
    fputs("], \"percentiles\": {", out);
    for (int i = 0; i < SHOWN_PERCENTILES; i++) {
      fprintf(out, "%s\"%g\": ", i ? ", " : "", shown_percentiles[i]);
      print_json_number(out, "", lc_histogram_percentile(hist, shown_percentiles[i]), "%.17g");
    }
    fputs("}}\n", out);
    return;
  }
  uint64_t most = 1;
  for (uint32_t i = 0; i < hist->bins; i++) most = hist->counts[i] > most ? hist->counts[i] : most;
  fprintf(out, "histogram of %s: %u bins, %llu voxels, values in input units (units: %s); bar: log count\n",
          lc_brick_path(b), hist->bins, (unsigned long long)hist->total, units);
  fprintf(out, "%14s %14s %14s %8s\n", "from", "to (excl.)", "count", "share");
  for (uint32_t i = 0; i < hist->bins; i++) {
    const uint64_t c = hist->counts[i];
    const int bar = c ? 1 + (int)lround(39.0 * log((double)c) / log((double)most > 1 ? (double)most : 2.0)) : 0;
    fprintf(out, "%14.6g %14.6g %14llu %7.3f%% %.*s\n", hist->edges[i], hist->edges[i + 1], (unsigned long long)c,
            hist->total ? 100.0 * (double)c / (double)hist->total : 0.0, bar,
            "########################################");
  }
  fputs("percentiles:", out);
  for (int i = 0; i < SHOWN_PERCENTILES; i++)
    fprintf(out, "  p%g %.6g", shown_percentiles[i], lc_histogram_percentile(hist, shown_percentiles[i]));
  fputs("\n", out);
}

typedef struct InfoArgs {
  int json;
  uint32_t block;
  int histogram;
  uint32_t bins;
} InfoArgs;

static const lc_CliOption options[] = {
  {.name = "--json", .kind = LC_CLI_FLAG, .offset = offsetof(InfoArgs, json),
   .help = "one JSON object instead of text"},
  {.name = "--block", .kind = LC_CLI_U32, .offset = offsetof(InfoArgs, block), .value = "I",
   .help = "one block's metadata (table entry I, Z-order)", .lo = 0, .hi = UINT32_MAX},
  {.name = "--histogram", .kind = LC_CLI_FLAG, .offset = offsetof(InfoArgs, histogram),
   .help = "the whole volume's histogram (summed from the block histograms) and its percentiles"},
  {.name = "--bins", .kind = LC_CLI_U32, .offset = offsetof(InfoArgs, bins), .value = "N",
   .help = "--histogram's bins, 1..the file's bins per block (the default): whole file bins merged", .lo = 1,
   .hi = LC_MAX_BINS},
  {NULL},
};

static int run_info(int argc, char **argv)
{
  InfoArgs a = {0};
  lc_CliParsed p;
  int status = lc_cli_parse(&lc_cli_info, argc, argv, &a, &p);
  if (status != LC_CLI_PROCEED) return status;
  if (lc_cli_given(&lc_cli_info, &p, "--bins") && !a.histogram)
    return lc_cli_usage_error(NAME, "--bins goes with --histogram");
  if (a.histogram && lc_cli_given(&lc_cli_info, &p, "--block"))
    return lc_cli_usage_error(NAME, "--histogram is the whole volume's: not with --block");
  lc_Err err = {0};
  lc_Brick *b = lc_brick_open(p.operands[0], &err);
  if (!b) return lc_cli_failure(NAME, "%s", err.msg);
  const lc_BrickHeader *h = lc_brick_header(b);
  status = 0;
  if (a.histogram) {
    lc_Histogram hist;
    if (lc_brick_volume_histogram(b, a.bins, &hist, &err) != LC_OK) status = lc_cli_failure(NAME, "%s", err.msg);
    else print_histogram(stdout, b, &hist, a.json);
    lc_histogram_free(&hist);
  } else if (!lc_cli_given(&lc_cli_info, &p, "--block")) print_file(stdout, b, a.json);
  else if (a.block < h->nblocks) print_block(stdout, b, a.block, a.json);
  else status = lc_cli_failure(NAME, "--block %u: %s has blocks 0..%u", a.block, lc_brick_path(b), h->nblocks - 1);
  lc_brick_close(b);
  return status;
}

const lc_CliCommand lc_cli_info = {
  .name = NAME,
  .operands = "FILE.lcv",
  .min_operands = 1,
  .max_operands = 1,
  .summary = "Prints a brick file's header, sizes per level and compression, one block's metadata, or the whole "
             "volume's histogram.",
  .options = options,
  .run = run_info,
};
