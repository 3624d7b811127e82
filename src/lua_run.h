/* Running Lua scripts: `lodcast SCRIPT.lua [args...]`, as lua.c runs them. */
#ifndef LC_LUA_RUN_H
#define LC_LUA_RUN_H

/* Runs argv[0] with arg = {[0] = argv[0], argv[1], ...} (and the same as the
   chunk's ...). Errors print "lodcast: message" and a traceback on stderr.
   Returns the process exit status: 0, or 1 when the script failed. */
int lc_run_script(int argc, char **argv);

#endif
