/* The --tf option of the commands that take one (render, tfplot): a preset
   name or a TF file, made for the volume once it is open. */
#ifndef LC_CLI_TF_H
#define LC_CLI_TF_H

#include "lodcast.h"
#include "lua_run.h"

/* Checks --tf NAME before any file is opened: a TF file (FILE.lua) is loaded
   into tf, and its shading and gradient opacity into *look (zeroed for a
   preset; look may be NULL), a preset name only checked (lc_cli_tf_for_volume
   makes it). 0; 2 after a usage line for an unknown preset; 1 after a line
   for a bad file; both lines start "lodcast: CMD: ". */
int lc_cli_load_tf(const char *cmd, const char *name, lc_TF *tf, lc_TfLook *look);

/* The TF as it is for b: preset NAME made for b (lc_tf_preset_for: its units,
   its histogram), or the file's points loaded by lc_cli_load_tf with their
   units settled (lc_tf_for_volume). LC_OK, or LC_E_USAGE with err set. */
int lc_cli_tf_for_volume(const char *name, const lc_Brick *b, lc_TF *tf, lc_Err *err);

#endif
