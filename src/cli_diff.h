/* `lodcast diff A.png B.png [--heatmap OUT.png] [--max DE] [--json]`: the error of
   one rendering against another (CIE76 and CIEDE2000 Delta E, RMSE, PSNR). */
#ifndef LC_CLI_DIFF_H
#define LC_CLI_DIFF_H

/* Runs the command on the words after "diff". Prints the statistics to stdout
   (aligned text, or one JSON object with --json) and with --heatmap writes a CIE76
   heat map scaled 0..DE (--max, default 10). Returns the exit status: 0 on success,
   1 after one "lodcast: ..." line on stderr for a failure of the world (missing or
   bad PNG, sizes that differ, unwritable output), 2 after one such line for bad
   usage. Nothing is left behind at OUT.png on failure. */
int lc_cmd_diff(int argc, char **argv);

#endif
