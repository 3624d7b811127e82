/* The Lua side of the fuzz targets: a state with the lodcast module and a
   small, safe standard library (base without files, output, load or
   finalizers; math), an instruction count and a memory cap, and the input
   read as a Lua expression, `return INPUT`. The expression is built by the
   fuzzer's text, then handed to the lodcast function under test from C. */
#ifndef LC_FUZZ_LUA_H
#define LC_FUZZ_LUA_H

#include <lauxlib.h>
#include <lua.h>
#include <lualib.h>

#include "fuzz_common.h"
#include "lua_api.h"

#define FUZZ_LUA_MAX_BYTES (64u << 20)
#define FUZZ_LUA_MAX_COUNTS 1000 /* hooks of 1000 instructions each */

typedef struct FuzzLuaLimits {
  size_t bytes;
  int counts;
} FuzzLuaLimits;

static inline void *fuzz_lua_alloc(void *ud, void *ptr, size_t osize, size_t nsize)
{
  FuzzLuaLimits *lim = ud;
  size_t old = ptr ? osize : 0;
  if (nsize == 0) {
    lim->bytes -= old;
    free(ptr);
    return NULL;
  }
  if (nsize > old && lim->bytes + (nsize - old) > FUZZ_LUA_MAX_BYTES) return NULL;
  void *p = realloc(ptr, nsize);
  if (p) lim->bytes = lim->bytes - old + nsize;
  return p;
}

/* Past the count every instruction raises, so a pcall cannot keep a loop going. */
static inline void fuzz_lua_hook(lua_State *L, lua_Debug *ar)
{
  (void)ar;
  FuzzLuaLimits *lim;
  lua_getallocf(L, (void **)&lim);
  if (++lim->counts <= FUZZ_LUA_MAX_COUNTS) return;
  lua_sethook(L, fuzz_lua_hook, LUA_MASKCOUNT, 1);
  luaL_error(L, "instruction limit");
}

/* setmetatable (its upvalue) without __gc (finalizers run with hooks off, out of the count's reach). */
static inline int fuzz_setmetatable(lua_State *L)
{
  if (lua_istable(L, 2) && lua_getfield(L, 2, "__gc") != LUA_TNIL) return luaL_error(L, "no __gc here");
  lua_settop(L, 2);
  lua_pushvalue(L, lua_upvalueindex(1));
  lua_insert(L, 1);
  lua_call(L, 2, 1);
  return 1;
}

/* The safe libraries, and the lodcast module at registry["lodcast"]. */
static inline void fuzz_lua_open(lua_State *L)
{
  luaL_requiref(L, LUA_GNAME, luaopen_base, 1);
  luaL_requiref(L, LUA_MATHLIBNAME, luaopen_math, 1);
  lua_pop(L, 2);
  static const char *const unsafe[] = {"dofile", "loadfile", "load", "print", "warn", "collectgarbage", NULL};
  for (int i = 0; unsafe[i]; i++) {
    lua_pushnil(L);
    lua_setglobal(L, unsafe[i]);
  }
  lua_getglobal(L, "setmetatable");
  lua_pushcclosure(L, fuzz_setmetatable, 1);
  lua_setglobal(L, "setmetatable");
  luaL_requiref(L, "lodcast", luaopen_lodcast, 0);
  lua_setfield(L, LUA_REGISTRYINDEX, "lodcast");
}

/* What one run hands its protected main. */
typedef struct FuzzLuaRun {
  const uint8_t *data;
  size_t size;
  const char *name;                /* the lodcast function: "tf", "camera" */
  const char *const *properties;   /* the result's fields to read, NULL-terminated */
  void (*check)(lua_State *L);     /* what else to do with the result at the top, or NULL */
} FuzzLuaRun;

/* In protected mode: `return INPUT` (text only) under the instruction count,
   lodcast.NAME(value), the result's properties, then run->check. Any Lua
   error ends the run. */
static inline int fuzz_lua_main(lua_State *L)
{
  const FuzzLuaRun *run = lua_touserdata(L, 1);
  fuzz_lua_open(L);
  lua_sethook(L, fuzz_lua_hook, LUA_MASKCOUNT, 1000);
  lua_getfield(L, LUA_REGISTRYINDEX, "lodcast");
  lua_getfield(L, -1, run->name);
  luaL_Buffer b;
  luaL_buffinit(L, &b);
  luaL_addstring(&b, "return ");
  luaL_addlstring(&b, (const char *)run->data, run->size);
  luaL_pushresult(&b);
  size_t n;
  const char *chunk = lua_tolstring(L, -1, &n);
  if (luaL_loadbufferx(L, chunk, n, "=fuzz", "t") != LUA_OK) return lua_error(L);
  lua_remove(L, -2);
  lua_call(L, 0, 1);
  lua_call(L, 1, 1);
  for (int i = 0; run->properties[i]; i++) {
    lua_getfield(L, -1, run->properties[i]);
    lua_pop(L, 1);
  }
  if (run->check) run->check(L);
  return 0;
}

/* The whole run of one input, in a fresh state. */
static inline void fuzz_lua_run(const FuzzLuaRun *run)
{
  FuzzLuaLimits lim = {0};
  lua_State *L = lua_newstate(fuzz_lua_alloc, &lim);
  if (!L) return;
  lua_pushcfunction(L, fuzz_lua_main);
  lua_pushlightuserdata(L, (void *)run);
  lua_pcall(L, 1, 0, 0);
  lua_close(L);
}

#endif
