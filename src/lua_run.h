/* Running Lua scripts: `lodcast SCRIPT.lua [args...]`, as lua.c runs them. */
#ifndef LC_LUA_RUN_H
#define LC_LUA_RUN_H

/* Runs argv[0] with arg = {[0] = argv[0], argv[1], ...} (and the same as the
   chunk's ...). Errors print "lodcast: message" and a traceback on stderr.
   Returns the process exit status: 0, or 1 when the script failed. */
int lc_run_script(int argc, char **argv);

#include "lodcast.h"

/* What a TF file may give besides its points: how the volume is lit. */
typedef struct lc_TfLook {
  lc_Shading shading;                  /* off unless the file says */
  lc_GradientOpacity gradient_opacity; /* likewise */
} lc_TfLook;

/* Loads a TF file: a Lua chunk returning a list of points {value, r, g, b, a}
   (`raw = true` in the list: input units; `raw = false`: fractions of the
   range; neither: the data's own units, settled per volume by
   lc_tf_for_volume) or a lodcast.tf; optionally `shading = {...}` and
   `gradient_opacity = {lo, hi}` beside the points, as render options take
   them, into *look (zeroed first; NULL: taken out and dropped). A TF file is
   data, not a program: it runs in a fresh sandboxed state (the base, math,
   string and table libraries, and `lodcast.tf` with its presets, window and
   colour maps; no io, os, package, debug, dofile, loadfile, require, print,
   binary chunks, string patterns or __gc), stopped after 2 * 10^7
   instructions or 64 MiB.
   Returns LC_OK, or LC_E_FORMAT (LC_E_NOMEM without a state) with err naming
   the file and the problem; on failure *tf is unspecified. */
int lc_tf_load_lua(const char *path, lc_TF *tf, lc_TfLook *look, lc_Err *err);

#endif
