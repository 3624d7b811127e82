#include "lua_run.h"

#include <lauxlib.h>
#include <lualib.h>
#include <stdio.h>

#include "lua_api.h"
#include "tf.h"
#include "paths.h"

/* Adds a traceback to error messages (lua.c's msghandler). */
static int msghandler(lua_State *L)
{
  const char *msg = lua_tostring(L, 1);
  if (!msg) {
    if (luaL_callmeta(L, 1, "__tostring") && lua_type(L, -1) == LUA_TSTRING) return 1;
    msg = lua_pushfstring(L, "(error object is a %s value)", luaL_typename(L, 1));
  }
  luaL_traceback(L, L, msg, 1);
  return 1;
}

/* lodcast.NAME for a helper module lua/lodcast/NAME.lua: loaded on first use. */
static int module_index(lua_State *L)
{
  const char *key = luaL_checkstring(L, 2);
  lua_getglobal(L, "package");
  lua_getfield(L, -1, "path");
  const char *search = lua_tostring(L, -1);
  lua_pushfstring(L, "lodcast.%s", key);
  const char *name = lua_tostring(L, -1);
  lua_getglobal(L, "package");
  lua_getfield(L, -1, "searchpath");
  lua_pushstring(L, name);
  lua_pushstring(L, search ? search : "");
  lua_call(L, 2, 1);
  if (lua_isnil(L, -1)) return 1;
  lua_getglobal(L, "require");
  lua_pushstring(L, name);
  lua_call(L, 1, 1);
  lua_pushvalue(L, -1);
  lua_setfield(L, 1, key);
  return 1;
}

/* package.preload.lodcast, with the helper modules reachable as its fields. */
static int open_module(lua_State *L)
{
  luaopen_lodcast(L);
  lua_newtable(L);
  lua_pushcfunction(L, module_index);
  lua_setfield(L, -2, "__index");
  lua_setmetatable(L, -2);
  return 1;
}

static void setup_paths(lua_State *L)
{
  char dir[4096];
  lua_getglobal(L, "package");
  if (lc_data_dir(dir, sizeof dir) == 0) {
    lua_getfield(L, -1, "path");
    lua_pushfstring(L, "%s/lua/?.lua;%s/lua/?/init.lua;%s", dir, dir, lua_tostring(L, -1));
    lua_setfield(L, -3, "path");
    lua_pop(L, 1);
  }
  lua_getfield(L, -1, "preload");
  lua_pushcfunction(L, open_module);
  lua_setfield(L, -2, "lodcast");
  lua_pop(L, 2);
}

static int pmain(lua_State *L)
{
  int argc = (int)lua_tointeger(L, 1);
  char **argv = lua_touserdata(L, 2);
  luaL_openlibs(L);
  setup_paths(L);
  lua_getglobal(L, "require");
  lua_pushliteral(L, "lodcast");
  lua_call(L, 1, 1);
  lua_setglobal(L, "lodcast");

  lua_createtable(L, argc, 1);
  for (int i = 0; i < argc; i++) {
    lua_pushstring(L, argv[i]);
    lua_rawseti(L, -2, i);
  }
  lua_setglobal(L, "arg");

  lua_pushcfunction(L, msghandler);
  int base = lua_gettop(L);
  if (luaL_loadfile(L, argv[0]) != LUA_OK) return lua_error(L);
  for (int i = 1; i < argc; i++) lua_pushstring(L, argv[i]);
  if (lua_pcall(L, argc - 1, 0, base) != LUA_OK) return lua_error(L);
  return 0;
}

int lc_run_script(int argc, char **argv)
{
  lua_State *L = luaL_newstate();
  if (!L) {
    fprintf(stderr, "lodcast: cannot create a Lua state\n");
    return 1;
  }
  lua_pushcfunction(L, pmain);
  lua_pushinteger(L, argc);
  lua_pushlightuserdata(L, argv);
  int status = lua_pcall(L, 2, 0, 0);
  if (status != LUA_OK) {
    const char *msg = lua_tostring(L, -1);
    fprintf(stderr, "lodcast: %s\n", msg ? msg : "(error without a message)");
  }
  lua_close(L);
  return status == LUA_OK ? 0 : 1;
}

/* Reads the points table on top of the stack into a TF (in protected mode). */
static int read_tf_points(lua_State *L)
{
  lc_TF *tf = lua_touserdata(L, 1);
  lc_Err *err = lua_touserdata(L, 2);
  const char *path = lua_tostring(L, 3);
  if (!lua_istable(L, 4)) return luaL_error(L, "%s: must return a table of points, got %s", path, luaL_typename(L, 4));
  int n = (int)luaL_len(L, 4);
  if (n < 1 || n > LC_TF_MAX_POINTS) return luaL_error(L, "%s: needs 1..%d points, got %d", path, LC_TF_MAX_POINTS, n);
  double (*points)[5] = lua_newuserdatauv(L, sizeof(double[5]) * (size_t)n, 0);
  for (int i = 0; i < n; i++) {
    if (lua_geti(L, 4, i + 1) != LUA_TTABLE || luaL_len(L, -1) != 5)
      return luaL_error(L, "%s: point %d must be {value, r, g, b, a}", path, i + 1);
    for (int c = 0; c < 5; c++) {
      lua_geti(L, -1, c + 1);
      if (!lua_isnumber(L, -1)) return luaL_error(L, "%s: point %d component %d is not a number", path, i + 1, c + 1);
      points[i][c] = lua_tonumber(L, -1);
      lua_pop(L, 1);
    }
    lua_pop(L, 1);
  }
  lua_getfield(L, 4, "raw");
  if (lc_tf_init(tf, (const double(*)[5])points, n, lua_toboolean(L, -1), err) != LC_OK)
    return luaL_error(L, "%s: %s", path, err->msg);
  return 0;
}

int lc_tf_load_lua(const char *path, lc_TF *tf, lc_Err *err)
{
  lua_State *L = luaL_newstate();
  if (!L) return lc_fail(err, LC_E_NOMEM, "cannot create a Lua state for %s", path);
  luaL_requiref(L, LUA_GNAME, luaopen_base, 1);
  lua_pop(L, 1);
  int rc = LC_OK;
  if (luaL_loadfile(L, path) != LUA_OK || lua_pcall(L, 0, 1, 0) != LUA_OK) {
    rc = lc_fail(err, LC_E_FORMAT, "%s", lua_tostring(L, -1));
    goto done;
  }
  lua_pushcfunction(L, read_tf_points);
  lua_pushlightuserdata(L, tf);
  lua_pushlightuserdata(L, err);
  lua_pushstring(L, path);
  lua_pushvalue(L, -5);
  if (lua_pcall(L, 4, 0, 0) != LUA_OK) rc = lc_fail(err, LC_E_FORMAT, "%s", lua_tostring(L, -1));
done:
  lua_close(L);
  return rc;
}
