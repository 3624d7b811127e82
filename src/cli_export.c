/* `lodcast export`: one uniform level of a brick file as a raw NRRD. */
#include <stddef.h>

#include "cli_commands.h"
#include "lodcast.h"

static const char NAME[] = "export";

typedef struct ExportArgs {
  const char *output;
  int level;
} ExportArgs;

static const lc_CliOption options[] = {
  {.name = "--level", .kind = LC_CLI_INT, .offset = offsetof(ExportArgs, level), .value = "L",
   .help = "the level to write (0: full resolution)", .lo = 0, .hi = LC_MAX_LEVELS - 1, .required = 1},
  {.name = "-o", .kind = LC_CLI_STRING, .offset = offsetof(ExportArgs, output), .value = "OUT.nrrd",
   .help = "the NRRD to write", .required = 1},
  {NULL},
};

static int run_export(int argc, char **argv)
{
  ExportArgs a = {0};
  lc_CliParsed p;
  int status = lc_cli_parse(&lc_cli_export, argc, argv, &a, &p);
  if (status != LC_CLI_PROCEED) return status;
  lc_Err err = {0};
  lc_Brick *b = lc_brick_open(p.operands[0], &err);
  if (!b) return lc_cli_failure(NAME, "%s", err.msg);
  int rc = lc_export_nrrd(b, a.level, a.output, &err);
  lc_brick_close(b);
  return rc == LC_OK ? 0 : lc_cli_failure(NAME, "%s", err.msg);
}

const lc_CliCommand lc_cli_export = {
  .name = NAME,
  .operands = "FILE.lcv",
  .min_operands = 1,
  .max_operands = 1,
  .summary = "Writes the volume reconstructed at one uniform level as a raw NRRD (at L0: the input's voxels).",
  .options = options,
  .run = run_export,
};
