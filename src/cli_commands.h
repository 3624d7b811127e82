/* The commands of the lodcast program, one per src/cli_<name>.c: each is its
   option table and the function that runs it (cli_options.h). cli_main.c
   dispatches to them by name and prints their usage. Every run function
   returns the process exit status: 0 on success; 1 after one line
   "lodcast: NAME: ..." on stderr naming the file and the problem when the world
   fails (a missing or bad file, a device); 2 after one such line for bad usage.
   Results go to stdout, nothing else does. */
#ifndef LC_CLI_COMMANDS_H
#define LC_CLI_COMMANDS_H

#include "cli_options.h"

/* `prep INPUT -o OUT.lcv [options]`: preprocesses a volume into a brick file and
   prints one summary line. On failure nothing is left at OUT.lcv (nor its OUT.lcv.tmp.XXXXXX). */
extern const lc_CliCommand lc_cli_prep;

/* `info FILE.lcv [--json] [--block I | --histogram [--bins N]]`: prints a brick
   file's header and sizes per level, one block's metadata, or the whole
   volume's histogram and percentiles, as text or as one JSON object. */
extern const lc_CliCommand lc_cli_info;

/* `export FILE.lcv --level L -o OUT.nrrd`: writes the volume at one uniform level
   as a raw NRRD. On failure nothing is left at OUT.nrrd. */
extern const lc_CliCommand lc_cli_export;

/* `render FILE.lcv -o OUT.png [options]`: draws one frame (OpenCL, or the CPU
   reference), at one level or at the levels a LOD policy selects, and prints one
   summary line. On failure nothing is left at OUT.png. */
extern const lc_CliCommand lc_cli_render;

/* `diff A.png B.png [--heatmap OUT.png] [--max DE] [--json]`: the error of one
   rendering against another (CIE76 and CIEDE2000 Delta E, RMSE, PSNR) as aligned
   text or one JSON object, and with --heatmap a CIE76 heat map scaled 0..DE.
   Sizes that differ are a failure of the world (1). On failure nothing is left
   at OUT.png. */
extern const lc_CliCommand lc_cli_diff;

/* `tfplot FILE.lcv --tf T -o OUT.png [--size WxH] [--bins N] [--range LO,HI]`:
   draws a TF over the whole volume's histogram as a PNG and prints one line.
   On failure nothing is left at OUT.png. */
extern const lc_CliCommand lc_cli_tfplot;

#endif
