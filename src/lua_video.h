/* lodcast.video: H.264 files from a script's frames (video.h does the work;
   this finds the ffmpeg program on $PATH and wraps the handle). */
#ifndef LC_LUA_VIDEO_H
#define LC_LUA_VIDEO_H

#include <lua.h>

/* Registers the lodcast.Video type and sets field `video` ({open = ...}) of
   the module table on top of the stack. */
void lc_lua_open_video(lua_State *L);

#endif
