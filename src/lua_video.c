#include "lua_video.h"

#include <lauxlib.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "lua_aux.h"
#include "video.h"

#define VIDEO "lodcast.Video"
#define IMAGE "lodcast.Image"

/* A NULL handle is a closed video; path stays for messages and v.path. */
typedef struct LVideo { lc_Video *video; } LVideo;

#define tovideo(L, i) ((LVideo *)luaL_checkudata(L, i, VIDEO))

static lc_Video *checkvideo(lua_State *L, int i)
{
  LVideo *v = tovideo(L, i);
  if (!v->video) luaL_error(L, "attempt to use a closed " VIDEO);
  return v->video;
}

/* name itself when it holds a '/', else the first executable `name` in a
   directory of $PATH, into buf. 0, or -1 when there is none. */
static int find_program(const char *name, char *buf, size_t size)
{
  if (strchr(name, '/')) {
    snprintf(buf, size, "%s", name);
    return access(buf, X_OK) == 0 ? 0 : -1;
  }
  const char *dirs = getenv("PATH");
  for (const char *d = dirs && *dirs ? dirs : "/usr/bin:/bin"; *d;) {
    size_t n = strcspn(d, ":");
    if ((size_t)snprintf(buf, size, "%.*s/%s", (int)(n ? n : 1), n ? d : ".", name) < size && access(buf, X_OK) == 0)
      return 0;
    d += n;
    d += *d == ':';
  }
  return -1;
}

/* lodcast.video.open(path [, {fps=, crf=, ffmpeg=}]): a video, or nil, msg, code. */
static int l_video_open(lua_State *L)
{
  static const char *const options[] = {"fps", "crf", "ffmpeg", NULL};
  const char *path = luaL_checkstring(L, 1);
  if (lua_isnoneornil(L, 2)) {
    lua_settop(L, 1);
    lua_newtable(L);
  }
  luaL_checktype(L, 2, LUA_TTABLE);
  lc_lua_check_options(L, 2, "video.open", options, 0);
  lc_VideoOptions opt = {.fps = lc_lua_opt_number(L, 2, "fps", 24),
                         .crf = (int)lc_lua_opt_integer(L, 2, "crf", 18, 0, 51)};
  luaL_argcheck(L, opt.fps > 0 && opt.fps <= 1000, 2, "option 'fps' must be in (0, 1000]");
  const char *ffmpeg = lc_lua_opt_string(L, 2, "ffmpeg", "ffmpeg");
  LVideo *v = lua_newuserdatauv(L, sizeof *v, 0);
  v->video = NULL;
  luaL_setmetatable(L, VIDEO);
  lc_Err err = {0};
  char program[4096];
  if (find_program(ffmpeg, program, sizeof program) != 0) {
    lc_fail(&err, LC_E_IO, "video %s: cannot find the ffmpeg program '%s'%s (install it: apt-get install ffmpeg, "
            "or scripts/deps.sh)", path, ffmpeg, strchr(ffmpeg, '/') ? "" : " on PATH");
    return lc_lua_fail(L, err.code, &err);
  }
  opt.ffmpeg = program;
  int rc = lc_video_open(path, &opt, &v->video, &err);
  if (rc == LC_E_USAGE) return luaL_error(L, "%s", err.msg);
  if (rc != LC_OK) return lc_lua_fail(L, rc, &err);
  return 1;
}

/* v:add(img): true, or nil, msg, code when ffmpeg fails (the video is then
   only good for close, which removes it). */
static int video_add(lua_State *L)
{
  lc_Video *v = checkvideo(L, 1);
  lc_Image *img = *(lc_Image **)luaL_checkudata(L, 2, IMAGE); /* lua_api.c's LImage: the handle first */
  if (!img) return luaL_error(L, "attempt to use a closed " IMAGE);
  lc_Err err = {0};
  int rc = lc_video_add(v, img, &err);
  if (rc == LC_E_USAGE) return luaL_error(L, "%s", err.msg);
  if (rc != LC_OK) return lc_lua_fail(L, rc, &err);
  lua_pushboolean(L, 1);
  return 1;
}

/* v:close(): the file put in place; true, or nil, msg, code (nothing is left
   at the path then). A closed video closes again to true. */
static int video_close(lua_State *L)
{
  LVideo *v = tovideo(L, 1);
  lc_Video *video = v->video;
  v->video = NULL;
  lc_Err err = {0};
  if (video && lc_video_finish(video, &err) != LC_OK) return lc_lua_fail(L, err.code, &err);
  lua_pushboolean(L, 1);
  return 1;
}

/* A to-be-closed video: a block left by an error removes the file (the video
   is not finished); left normally, it is finished, and a failure of that is
   an error. */
static int video_close_scope(lua_State *L)
{
  LVideo *v = tovideo(L, 1);
  if (!lua_isnoneornil(L, 2)) {
    lc_video_abort(v->video);
    v->video = NULL;
    return 0;
  }
  lua_settop(L, 1);
  if (video_close(L) != 1) return luaL_error(L, "%s", lua_tostring(L, -2));
  return 0;
}

/* The collector finishes a video left open, as it flushes a file; a failure
   can only be a warning there. */
static int video_gc(lua_State *L)
{
  lua_settop(L, 1);
  if (video_close(L) != 1) {
    lua_warning(L, "lodcast: ", 1);
    lua_warning(L, lua_tostring(L, -2), 0);
  }
  return 0;
}

static int video_frames(lua_State *L)
{
  LVideo *v = tovideo(L, 1);
  lua_pushinteger(L, v->video ? (lua_Integer)lc_video_frames(v->video) : 0);
  return 1;
}

static int video_closed(lua_State *L)
{
  lua_pushboolean(L, tovideo(L, 1)->video == NULL);
  return 1;
}

static int video_tostring(lua_State *L)
{
  LVideo *v = tovideo(L, 1);
  if (!v->video) lua_pushliteral(L, VIDEO " (closed)");
  else lua_pushfstring(L, VIDEO " (%d frames)", (int)lc_video_frames(v->video));
  return 1;
}

/* __index over methods, then properties (called with the object), as
   lua_api.c's types do. */
void lc_lua_open_video(lua_State *L)
{
  static const luaL_Reg meta[] = {{"__gc", video_gc}, {"__close", video_close_scope},
                                  {"__tostring", video_tostring}, {NULL, NULL}};
  static const luaL_Reg methods[] = {{"add", video_add}, {"close", video_close}, {NULL, NULL}};
  static const luaL_Reg properties[] = {{"frames", video_frames}, {"closed", video_closed}, {NULL, NULL}};
  lc_lua_new_type(L, VIDEO, meta, methods, properties);
  lua_newtable(L);
  lua_pushcfunction(L, l_video_open);
  lua_setfield(L, -2, "open");
  lua_setfield(L, -2, "video");
}
