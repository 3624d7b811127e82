#include "lua_aux.h"

#include <lauxlib.h>
#include <string.h>

int lc_lua_msghandler(lua_State *L)
{
  const char *msg = lua_tostring(L, 1);
  if (!msg) {
    if (luaL_callmeta(L, 1, "__tostring") && lua_type(L, -1) == LUA_TSTRING) return 1;
    msg = lua_pushfstring(L, "(error object is a %s value)", luaL_typename(L, 1));
  }
  luaL_traceback(L, L, msg, 1);
  return 1;
}

/* ---- strict option tables ---- */

static int is_known(lua_State *L, int key, const char *const known[], lua_Unsigned sequence_len)
{
  if (lua_type(L, key) == LUA_TSTRING) {
    const char *k = lua_tostring(L, key);
    for (int i = 0; known[i]; i++)
      if (strcmp(k, known[i]) == 0) return 1;
    return 0;
  }
  return lua_isinteger(L, key) && lua_tointeger(L, key) >= 1 && (lua_Unsigned)lua_tointeger(L, key) <= sequence_len;
}

static void raise_unknown(lua_State *L, int key, const char *fname, const char *const known[], int level)
{
  /* the key in words first: luaL_tolstring pushes, which a buffer must not see */
  if (lua_type(L, key) == LUA_TSTRING) lua_pushfstring(L, "'%s'", lua_tostring(L, key));
  else lua_pushfstring(L, "[%s]", luaL_tolstring(L, key, NULL));
  int shown = lua_gettop(L);
  luaL_Buffer b;
  luaL_buffinit(L, &b);
  luaL_where(L, level);
  luaL_addvalue(&b);
  luaL_addstring(&b, fname);
  luaL_addstring(&b, ": unknown option ");
  lua_pushvalue(L, shown);
  luaL_addvalue(&b);
  luaL_addstring(&b, " (known:");
  for (int i = 0; known[i]; i++) {
    luaL_addstring(&b, i ? ", " : " ");
    luaL_addstring(&b, known[i]);
  }
  luaL_addstring(&b, ")");
  luaL_pushresult(&b);
  lua_error(L);
}

void lc_lua_check_options_at(lua_State *L, int t, const char *fname, const char *const known[], int sequence,
                             int level)
{
  t = lua_absindex(L, t);
  lua_Unsigned len = sequence ? lua_rawlen(L, t) : 0;
  lua_pushnil(L);
  while (lua_next(L, t)) {
    lua_pop(L, 1);
    if (!is_known(L, lua_gettop(L), known, len)) raise_unknown(L, lua_gettop(L), fname, known, level);
  }
}

void lc_lua_check_options(lua_State *L, int t, const char *fname, const char *const known[], int sequence)
{
  lc_lua_check_options_at(L, t, fname, known, sequence, 1);
}

enum { MAX_KNOWN = 64 };

int lc_lua_check_options_function(lua_State *L)
{
  luaL_checktype(L, 1, LUA_TTABLE);
  luaL_checktype(L, 2, LUA_TTABLE);
  const char *fname = luaL_checkstring(L, 3);
  lua_Integer level = luaL_optinteger(L, 4, 1);
  luaL_argcheck(L, level >= 0 && level <= 100, 4, "level must be 0..100");
  lua_Integer n = (lua_Integer)lua_rawlen(L, 2);
  luaL_argcheck(L, n < MAX_KNOWN, 2, "at most 63 option names");
  /* the names stay alive in the list, which stays on the stack */
  const char *known[MAX_KNOWN];
  for (lua_Integer i = 0; i < n; i++) {
    if (lua_rawgeti(L, 2, i + 1) != LUA_TSTRING) luaL_argerror(L, 2, "the option names must be strings");
    known[i] = lua_tostring(L, -1);
    lua_pop(L, 1);
  }
  known[n] = NULL;
  lua_getfield(L, 2, "sequence");
  int sequence = lua_toboolean(L, -1);
  lua_pop(L, 1);
  lc_lua_check_options_at(L, 1, fname, known, sequence, (int)level);
  return 0;
}

/* ---- typed readers ---- */

/* Pushes t[key]; returns 0 when it is nil, 1 when it has `type`, and raises
   otherwise. */
static int opt_field(lua_State *L, int t, const char *key, int type)
{
  int got = lua_getfield(L, t, key);
  if (got == LUA_TNIL) return 0;
  if (got != type) luaL_error(L, "option '%s' must be a %s, got %s", key, lua_typename(L, type), luaL_typename(L, -1));
  return 1;
}

double lc_lua_opt_number(lua_State *L, int t, const char *key, double def)
{
  double v = opt_field(L, t, key, LUA_TNUMBER) ? lua_tonumber(L, -1) : def;
  lua_pop(L, 1);
  return v;
}

/* Checked here because casting an out-of-range double to an unsigned field is
   undefined behaviour. */
lua_Integer lc_lua_opt_integer(lua_State *L, int t, const char *key, lua_Integer def, lua_Integer lo, lua_Integer hi)
{
  lua_Integer v = def;
  if (lua_getfield(L, t, key) != LUA_TNIL) {
    int isint = 0;
    if (lua_type(L, -1) == LUA_TNUMBER) v = lua_tointegerx(L, -1, &isint);
    if (!isint || v < lo || v > hi)
      luaL_error(L, "option '%s' must be an integer in %I..%I, got %s", key, lo, hi, luaL_tolstring(L, -1, NULL));
  }
  lua_pop(L, 1);
  return v;
}

const char *lc_lua_opt_string(lua_State *L, int t, const char *key, const char *def)
{
  const char *v = opt_field(L, t, key, LUA_TSTRING) ? lua_tostring(L, -1) : def;
  lua_pop(L, 1);
  return v;
}

int lc_lua_opt_boolean(lua_State *L, int t, const char *key, int def)
{
  int v = opt_field(L, t, key, LUA_TBOOLEAN) ? lua_toboolean(L, -1) : def;
  lua_pop(L, 1);
  return v;
}

/* ---- failures of the world ---- */

const char *lc_lua_status_name(int code)
{
  switch (code) {
  case LC_E_IO: return "io";
  case LC_E_FORMAT: return "format";
  case LC_E_TRUNCATED: return "truncated";
  case LC_E_UNSUPPORTED: return "unsupported";
  case LC_E_NOMEM: return "nomem";
  case LC_E_RANGE: return "range";
  case LC_E_CORRUPT: return "corrupt";
  case LC_E_USAGE: return "usage";
  default: return "other";
  }
}

int lc_lua_fail(lua_State *L, int code, const lc_Err *err)
{
  luaL_pushfail(L);
  lua_pushstring(L, err->msg);
  lua_pushstring(L, lc_lua_status_name(code));
  return 3;
}

/* ---- TF point lists ---- */

void lc_lua_read_tf(lua_State *L, int t, const char *what, lc_TF *tf)
{
  static const char *const options[] = {"raw", NULL};
  t = lua_absindex(L, t);
  const lc_TF *made = luaL_testudata(L, t, LC_LUA_TF);
  if (made) {
    *tf = *made;
    return;
  }
  if (!lua_istable(L, t))
    luaL_error(L, "%s: expected a table of points {value, r, g, b, a} or a lodcast.tf, got %s", what,
               luaL_typename(L, t));
  lc_lua_check_options(L, t, what, options, 1);
  int n = (int)luaL_len(L, t);
  if (n < 1 || n > LC_TF_MAX_POINTS) luaL_error(L, "%s: needs 1..%d points, got %d", what, LC_TF_MAX_POINTS, n);
  double (*points)[5] = lua_newuserdatauv(L, sizeof(double[5]) * (size_t)n, 0); /* scratch, collected */
  for (int i = 0; i < n; i++) {
    if (lua_geti(L, t, i + 1) != LUA_TTABLE)
      luaL_error(L, "%s: point %d must be a table {value, r, g, b, a}", what, i + 1);
    if (luaL_len(L, -1) != 5) luaL_error(L, "%s: point %d must have 5 numbers {value, r, g, b, a}", what, i + 1);
    for (int c = 0; c < 5; c++) {
      if (lua_geti(L, -1, c + 1) != LUA_TNUMBER)
        luaL_error(L, "%s: point %d component %d must be a number", what, i + 1, c + 1);
      points[i][c] = lua_tonumber(L, -1);
      lua_pop(L, 1);
    }
    lua_pop(L, 1);
  }
  /* raw = true: input units; raw = false: fractions of the range; absent: the
     data's own units where it has any (settled per volume). */
  lc_TfUnits units = LC_TF_DATA_UNITS;
  if (lua_getfield(L, t, "raw") != LUA_TNIL) units = lc_lua_opt_boolean(L, t, "raw", 0) ? LC_TF_INPUT : LC_TF_NORMALISED;
  lua_pop(L, 1);
  lc_Err err = {0};
  if (lc_tf_init(tf, (const double(*)[5])points, n, units, &err) != LC_OK) luaL_error(L, "%s: %s", what, err.msg);
  lua_pop(L, 1);
}

/* Every type's __index: its method table first, then the getter of the
   property (called with the object); nil for any other key. */
static int index_methods_then_properties(lua_State *L)
{
  lua_pushvalue(L, 2);
  if (lua_rawget(L, lua_upvalueindex(1)) != LUA_TNIL) return 1;
  lua_pushvalue(L, 2);
  if (lua_rawget(L, lua_upvalueindex(2)) == LUA_TNIL) return 1;
  lua_pushvalue(L, 1);
  lua_call(L, 1, 1);
  return 1;
}

/* The metatable of type `name`: the metamethods in meta, and __index over the
   methods and properties tables, which are also its `methods` and
   `properties` fields (what the docs test walks). */
void lc_lua_new_type(lua_State *L, const char *name, const luaL_Reg *meta, const luaL_Reg *methods,
                     const luaL_Reg *properties)
{
  luaL_newmetatable(L, name);
  luaL_setfuncs(L, meta, 0);
  lua_newtable(L);
  luaL_setfuncs(L, methods, 0);
  lua_pushvalue(L, -1);
  lua_setfield(L, -3, "methods");
  lua_newtable(L);
  luaL_setfuncs(L, properties, 0);
  lua_pushvalue(L, -1);
  lua_setfield(L, -4, "properties");
  lua_pushcclosure(L, index_methods_then_properties, 2);
  lua_setfield(L, -2, "__index");
  lua_pop(L, 1);
}
