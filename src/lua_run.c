#include "lua_run.h"

#include <lauxlib.h>
#include <lualib.h>
#include <stdio.h>

#include "lua_api.h"
#include "lua_aux.h"
#include "paths.h"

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

  lua_pushcfunction(L, lc_lua_msghandler);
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

/* read_tf_points(tf, path, points), in protected mode: the points into *tf. */
static int read_tf_points(lua_State *L)
{
  lc_lua_read_tf(L, 3, lua_tostring(L, 2), lua_touserdata(L, 1));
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
  lua_pushstring(L, path);
  lua_pushvalue(L, -4);
  if (lua_pcall(L, 3, 0, 0) != LUA_OK) rc = lc_fail(err, LC_E_FORMAT, "%s", lua_tostring(L, -1));
done:
  lua_close(L);
  return rc;
}
