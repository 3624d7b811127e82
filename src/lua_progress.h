/* lodcast.progress: a bar "LABEL i/n frames, rate, ETA" on stderr for scripts
   that render many frames, drawn only when stderr is a terminal and the
   program is not quiet (lodcast.quiet, from `lodcast --quiet`). */
#ifndef LC_LUA_PROGRESS_H
#define LC_LUA_PROGRESS_H

#include <lua.h>

/* Registers the lodcast.Progress type and sets fields `progress` (the
   constructor) and `quiet` (from quiet_default) of the module table on top of
   the stack. */
void lc_lua_open_progress(lua_State *L, int quiet_default);

/* 1 when the script asked for quiet (lodcast.quiet is true) or a batch bar
   is on the screen now: a frame's own bar would break its line. */
int lc_lua_frame_progress_off(lua_State *L);

#endif
