/* What the Lua front end (lua_api.c, lua_lod.c, lua_run.c) shares: strict
   option tables and their typed readers, failure results `nil, msg, code`, the
   traceback message handler and the reading of TF point lists. Every function
   that raises does so with luaL_error (a longjmp): callers keep what they own
   in userdata on the stack, never in C locals. */
#ifndef LC_LUA_AUX_H
#define LC_LUA_AUX_H

#include <lauxlib.h>
#include <lua.h>

#include "lodcast.h"

/* lua.c's message handler for lua_pcall: adds a traceback to the message (a
   non-string error object becomes its __tostring or a description). */
int lc_lua_msghandler(lua_State *L);

/* Raises "FNAME: unknown option 'KEY' (known: a, b, ...)", with the position at
   `level` as error() gives it, for the first key of the table at t that is not
   in known (NULL-terminated); with `sequence`, the integer keys 1..#t are known
   too. Returns when every key is known. */
void lc_lua_check_options_at(lua_State *L, int t, const char *fname, const char *const known[], int sequence,
                             int level);

/* lc_lua_check_options_at at level 1 (the caller of the running C function). */
void lc_lua_check_options(lua_State *L, int t, const char *fname, const char *const known[], int sequence);

/* lodcast.check_options(opts, known, fname [, level]): the above for Lua, with
   known a list of names (and known.sequence = true for the list part). */
int lc_lua_check_options_function(lua_State *L);

/* Typed readers of option t[key]: the default when it is nil, else the value,
   raising "option 'KEY' must be ..." when it has another type (or, for
   integers, a value outside lo..hi). A string stays alive in the table. */
double lc_lua_opt_number(lua_State *L, int t, const char *key, double def);
lua_Integer lc_lua_opt_integer(lua_State *L, int t, const char *key, lua_Integer def, lua_Integer lo, lua_Integer hi);
const char *lc_lua_opt_string(lua_State *L, int t, const char *key, const char *def);
int lc_lua_opt_boolean(lua_State *L, int t, const char *key, int def);

/* The stable name of a status code for Lua ("io", "format", "truncated",
   "unsupported", "nomem", "range", "corrupt", "usage"; "other" for any other). */
const char *lc_lua_status_name(int code);

/* A failure of the world: pushes nil, err->msg and lc_lua_status_name(code);
   returns 3, the count of results. */
int lc_lua_fail(lua_State *L, int code, const lc_Err *err);

/* The metatable name of TF userdata (an lc_TF each). */
#define LC_LUA_TF "lodcast.TF"

/* Reads the TF at t into tf: a lodcast.tf (copied), or a point list
   ({value, r, g, b, a} entries and raw = true|false, nothing else; raw absent
   is LC_TF_DATA_UNITS); raises "WHAT: ..." naming the point on any error. */
void lc_lua_read_tf(lua_State *L, int t, const char *what, lc_TF *tf);

/* Registers the metatable of type `name`: the metamethods in meta, and
   __index over the methods, then the properties (functions of the object),
   which are also its `methods` and `properties` fields (what the docs test walks). */
void lc_lua_new_type(lua_State *L, const char *name, const luaL_Reg *meta, const luaL_Reg *methods,
                     const luaL_Reg *properties);

#endif
