#include "lua_run.h"

#include <lauxlib.h>
#include <lualib.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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

/* ---- TF files: data, loaded in a sandbox ---- */

/* A TF file returns a few hundred points at most: these limits are far above
   any real one and bound what a bad one can do (an endless loop, a huge table). */
#define TF_MAX_INSTRUCTIONS 20000000L
#define TF_HOOK_EVERY 10000
#define TF_MAX_BYTES ((size_t)64 << 20)

/* The state's allocator bookkeeping, reached through lua_getallocf (no C globals). */
typedef struct TfLimits {
  size_t used;
  int out_of_memory; /* an allocation was refused for going past TF_MAX_BYTES */
  long hooks;        /* count hooks so far: TF_HOOK_EVERY instructions each */
} TfLimits;

static void *tf_alloc(void *ud, void *ptr, size_t osize, size_t nsize)
{
  TfLimits *m = ud;
  size_t old = ptr ? osize : 0; /* without ptr, osize is the object's type */
  if (nsize == 0) {
    free(ptr);
    m->used -= old;
    return NULL;
  }
  if (nsize > old && nsize - old > TF_MAX_BYTES - m->used) {
    m->out_of_memory = 1;
    return NULL;
  }
  void *p = realloc(ptr, nsize);
  if (p) m->used = m->used - old + nsize;
  return p;
}

/* Past the limit the hook runs on every instruction, so a pcall in the file
   that catches the error cannot keep the loop going: the next instruction of
   its caller raises it again. */
static void tf_count_hook(lua_State *L, lua_Debug *ar)
{
  (void)ar;
  void *ud;
  lua_getallocf(L, &ud);
  TfLimits *m = ud;
  if (++m->hooks <= TF_MAX_INSTRUCTIONS / TF_HOOK_EVERY) return;
  lua_sethook(L, tf_count_hook, LUA_MASKCOUNT, 1);
  luaL_where(L, 0); /* in a hook, level 0 is the Lua function running */
  lua_pushfstring(L, "runs past %d instructions (a TF file returns a list of points; an endless loop?)",
                  (int)TF_MAX_INSTRUCTIONS);
  lua_concat(L, 2);
  lua_error(L);
}

/* An error "FILE:LINE: NAME is not allowed ..." at the caller of the C function. */
static int tf_refuse(lua_State *L, const char *name)
{
  luaL_where(L, 1);
  lua_pushfstring(L, "%s is not allowed in a TF file (TF files are data: no files, processes, modules or output; "
                     "a script can do this)", name);
  lua_concat(L, 2);
  return lua_error(L);
}

/* A refused function; upvalue 1 is its name. */
static int tf_refused_function(lua_State *L) { return tf_refuse(L, lua_tostring(L, lua_upvalueindex(1))); }

/* __index of a refused library (io, os, ...): "io.open is not allowed". */
static int tf_refused_field(lua_State *L)
{
  lua_pushfstring(L, "%s.%s", lua_tostring(L, lua_upvalueindex(1)), luaL_tolstring(L, 2, NULL));
  return tf_refuse(L, lua_tostring(L, -1));
}

/* load(chunk [, name [, mode [, env]]]) for text only: precompiled chunks can
   crash the interpreter. Upvalue 1 is the base library's load. */
static int tf_load_text(lua_State *L)
{
  if (!lua_isnoneornil(L, 3) && strcmp(luaL_checkstring(L, 3), "t") != 0) return tf_refuse(L, "load of binary chunks");
  int n = lua_gettop(L) >= 4 ? 4 : 3; /* load tells an absent env from a nil one */
  lua_settop(L, n);
  lua_pushliteral(L, "t");
  lua_replace(L, 3);
  lua_pushvalue(L, lua_upvalueindex(1));
  lua_insert(L, 1);
  lua_call(L, n, LUA_MULTRET);
  return lua_gettop(L);
}

/* setmetatable(t, mt) without __gc: Lua runs finalizers with hooks off, out of
   the instruction count's reach (and a metatable's __gc only counts when it is
   there at this call). Upvalue 1 is the base library's setmetatable. */
static int tf_setmetatable(lua_State *L)
{
  lua_pushliteral(L, "__gc");
  if (lua_type(L, 2) == LUA_TTABLE && lua_rawget(L, 2) != LUA_TNIL) return tf_refuse(L, "__gc");
  lua_settop(L, 2);
  lua_pushvalue(L, lua_upvalueindex(1));
  lua_insert(L, 1);
  lua_call(L, 2, 1);
  return 1;
}

/* Sets field `name` of the table on top to a refused function. */
static void refuse_function(lua_State *L, const char *name, const char *shown)
{
  lua_pushstring(L, shown);
  lua_pushcclosure(L, tf_refused_function, 1);
  lua_setfield(L, -2, name);
}

/* The base, math, string and table libraries, without what reaches files,
   processes, modules or stdout (each refused by name), load for text only,
   setmetatable without __gc, and string's pattern functions refused too: their
   backtracking runs in C, out of the instruction count's reach. `lodcast`
   holds lodcast.tf alone (the constructor, presets, window, colour maps). */
static void open_tf_sandbox(lua_State *L)
{
  static const luaL_Reg libs[] = {{LUA_GNAME, luaopen_base}, {LUA_MATHLIBNAME, luaopen_math},
                                  {LUA_STRLIBNAME, luaopen_string}, {LUA_TABLIBNAME, luaopen_table}};
  for (size_t i = 0; i < sizeof libs / sizeof libs[0]; i++) {
    luaL_requiref(L, libs[i].name, libs[i].func, 1);
    lua_pop(L, 1);
  }
  lua_pushglobaltable(L);
  static const char *const functions[] = {"dofile", "loadfile", "require", "print", "warn"};
  for (size_t i = 0; i < sizeof functions / sizeof functions[0]; i++) refuse_function(L, functions[i], functions[i]);
  static const char *const tables[] = {"io", "os", "package", "debug"};
  for (size_t i = 0; i < sizeof tables / sizeof tables[0]; i++) {
    lua_newtable(L);
    lua_newtable(L);
    lua_pushstring(L, tables[i]);
    lua_pushcclosure(L, tf_refused_field, 1);
    lua_setfield(L, -2, "__index");
    lua_setmetatable(L, -2);
    lua_setfield(L, -2, tables[i]);
  }
  lua_getfield(L, -1, "load");
  lua_pushcclosure(L, tf_load_text, 1);
  lua_setfield(L, -2, "load");
  lua_getfield(L, -1, "setmetatable");
  lua_pushcclosure(L, tf_setmetatable, 1);
  lua_setfield(L, -2, "setmetatable");
  lua_getfield(L, -1, LUA_STRLIBNAME);
  static const char *const patterns[] = {"find", "match", "gmatch", "gsub"};
  char shown[32];
  for (size_t i = 0; i < sizeof patterns / sizeof patterns[0]; i++) {
    snprintf(shown, sizeof shown, "string.%s", patterns[i]);
    refuse_function(L, patterns[i], shown);
  }
  lua_pop(L, 2);
  lua_newtable(L);
  lc_lua_push_tf_table(L);
  lua_setfield(L, -2, "tf");
  lua_setglobal(L, "lodcast");
}

/* The message handler of TF files: the error as one line, no traceback. */
static int tf_message(lua_State *L)
{
  if (lua_type(L, 1) == LUA_TSTRING) return 1;
  if (luaL_callmeta(L, 1, "__tostring") && lua_type(L, -1) == LUA_TSTRING) return 1;
  lua_pushfstring(L, "(error object is a %s value)", luaL_typename(L, 1));
  return 1;
}

/* shading= and gradient_opacity= of the TF file's table on top into look,
   then taken out of it: the rest is the point list lodcast.tf takes. */
static void tf_take_look(lua_State *L, const char *path, lc_TfLook *look)
{
  if (!lua_istable(L, -1)) return;
  lc_lua_read_shading(L, -1, path, &look->shading);
  lc_lua_read_gradient_opacity(L, -1, path, &look->gradient_opacity);
  lua_pushnil(L);
  lua_setfield(L, -2, "shading");
  lua_pushnil(L);
  lua_setfield(L, -2, "gradient_opacity");
}

/* tf_pmain(path, tf, look), in protected mode: the sandbox, the chunk (text
   only) under the instruction count, its points into *tf and its look. */
static int tf_pmain(lua_State *L)
{
  const char *path = lua_touserdata(L, 1);
  lc_TF *tf = lua_touserdata(L, 2);
  lc_TfLook *look = lua_touserdata(L, 3);
  open_tf_sandbox(L);
  lua_sethook(L, tf_count_hook, LUA_MASKCOUNT, TF_HOOK_EVERY);
  lua_pushcfunction(L, tf_message);
  int base = lua_gettop(L);
  if (luaL_loadfilex(L, path, "t") != LUA_OK) return lua_error(L);
  if (lua_pcall(L, 0, 1, base) != LUA_OK) return lua_error(L);
  tf_take_look(L, path, look);
  lc_lua_read_tf(L, -1, path, tf);
  return 0;
}

int lc_tf_load_lua(const char *path, lc_TF *tf, lc_TfLook *look, lc_Err *err)
{
  lc_TfLook dropped;
  if (!look) look = &dropped;
  *look = (lc_TfLook){0};
  TfLimits limits = {0};
  lua_State *L = lua_newstate(tf_alloc, &limits);
  if (!L) return lc_fail(err, LC_E_NOMEM, "cannot create a Lua state for %s", path);
  lua_pushcfunction(L, tf_message);
  lua_pushcfunction(L, tf_pmain);
  lua_pushlightuserdata(L, (void *)path);
  lua_pushlightuserdata(L, tf);
  lua_pushlightuserdata(L, look);
  int rc = LC_OK, status = lua_pcall(L, 3, 0, 1);
  if (status != LUA_OK) {
    const char *msg = lua_tostring(L, -1);
    size_t len = strlen(path);
    if (status == LUA_ERRMEM && limits.out_of_memory)
      rc = lc_fail(err, LC_E_FORMAT, "%s: needs more than %d MiB (a TF file returns a list of points)", path,
                   (int)(TF_MAX_BYTES >> 20));
    else if (msg && strncmp(msg, path, len) == 0) /* "PATH:LINE: ..." names the file already */
      rc = lc_fail(err, LC_E_FORMAT, "%s", msg);
    else rc = lc_fail(err, LC_E_FORMAT, "%s: %s", path, msg ? msg : "not enough memory");
  }
  lua_close(L);
  return rc;
}
