/* `lodcast render`: one frame from the command line, without a script. */
#ifndef LC_CLI_RENDER_H
#define LC_CLI_RENDER_H

/* Runs `lodcast render FILE.lcv -o OUT.png [options]` (argv after "render");
   returns the process exit status (0, 1 for a failure, 2 for bad usage). */
int lc_cmd_render(int argc, char **argv);

#endif
