/* Running Lua scripts: `lodcast SCRIPT.lua [args...]`, as lua.c runs them. */
#ifndef LC_LUA_RUN_H
#define LC_LUA_RUN_H

/* Runs argv[0] with arg = {[0] = argv[0], argv[1], ...} (and the same as the
   chunk's ...). Errors print "lodcast: message" and a traceback on stderr.
   Returns the process exit status: 0, or 1 when the script failed. */
int lc_run_script(int argc, char **argv);

#include "lodcast.h"

/* Loads a TF file: a Lua chunk returning a list of points {value, r, g, b, a}
   (with `raw = true` in the list for raw input units). Runs in a fresh state
   with the base library only. On failure err names the file and the problem. */
int lc_tf_load_lua(const char *path, lc_TF *tf, lc_Err *err);

#endif
