#include "lua_lod.h"

#include <lauxlib.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "lua_aux.h"

/* A Lua function policy; the stack indices stay valid during the selection.
   The argument tables are reused from block to block (the policy reads them, it
   does not keep or change them); `shown` mirrors the histogram table's counts.
   `error` holds the policy's error with its traceback, which lc_Err's fixed
   message could cut short. */
typedef struct LuaPolicy {
  lua_State *L;
  int handler, fn, block, ctx, hist, rms, position, centre, error;
  int nlevels;
  uint32_t shown[LC_MAX_BINS];
} LuaPolicy;

/* Raw sets: a metatable the policy put on its argument cannot raise an error
   here, where a longjmp would leak the selection's buffers. */
static void set_num(lua_State *L, int t, const char *key, double v)
{
  lua_pushstring(L, key);
  lua_pushnumber(L, v);
  lua_rawset(L, t);
}

static void set_int(lua_State *L, int t, const char *key, lua_Integer v)
{
  lua_pushstring(L, key);
  lua_pushinteger(L, v);
  lua_rawset(L, t);
}

/* The value at index i in words, without calling any metamethod (__tostring
   could raise an error). */
static const char *describe(lua_State *L, int i, char *buf, size_t size)
{
  switch (lua_type(L, i)) {
  case LUA_TNUMBER:
    if (lua_isinteger(L, i)) snprintf(buf, size, "%lld", (long long)lua_tointeger(L, i));
    else snprintf(buf, size, "%.14g", lua_tonumber(L, i));
    break;
  case LUA_TSTRING: snprintf(buf, size, "the string \"%.60s\"", lua_tostring(L, i)); break;
  case LUA_TBOOLEAN: snprintf(buf, size, "%s", lua_toboolean(L, i) ? "true" : "false"); break;
  default: snprintf(buf, size, "a %s", luaL_typename(L, i)); break;
  }
  return buf;
}

static void fill_triple(lua_State *L, int t, const double v[3])
{
  for (int k = 0; k < 3; k++) {
    lua_pushnumber(L, v[k]);
    lua_rawseti(L, t, k + 1);
  }
}

static const char *class_name(lc_TfClass c)
{
  return c == LC_TF_TRANSPARENT ? "transparent" : (c == LC_TF_HOMOGENEOUS ? "homogeneous" : "varying");
}

/* Fills the reused block table (cheaper than a new table per block). */
static void fill_block(LuaPolicy *p, const lc_BlockInfo *bi)
{
  lua_State *L = p->L;
  set_int(L, p->block, "index", (lua_Integer)bi->index + 1);
  for (int k = 0; k < 3; k++) {
    lua_pushinteger(L, (lua_Integer)bi->pos[k]);
    lua_rawseti(L, p->position, k + 1);
  }
  fill_triple(L, p->centre, bi->centre);
  set_num(L, p->block, "min", bi->min);
  set_num(L, p->block, "max", bi->max);
  set_num(L, p->block, "mean", bi->mean);
  set_num(L, p->block, "distance", bi->distance);
  set_num(L, p->block, "screen_size", bi->screen_size);
  set_num(L, p->block, "zeta", bi->zeta);
  lua_pushstring(L, "in_view");
  lua_pushboolean(L, bi->in_view);
  lua_rawset(L, p->block);
  lua_pushstring(L, "class");
  lua_pushstring(L, class_name(bi->tf_class));
  lua_rawset(L, p->block);
  /* only the counts that differ from the last block's: most bins of a block are
     empty, and at 256 bins rewriting them all costs more than the call itself */
  for (uint32_t i = 0; i < bi->bins; i++) {
    if (bi->hist[i] == p->shown[i]) continue;
    p->shown[i] = bi->hist[i];
    lua_pushinteger(L, bi->hist[i]);
    lua_rawseti(L, p->hist, (lua_Integer)i + 1);
  }
  for (int k = 0; k < bi->levels; k++) {
    lua_pushnumber(L, bi->rms[k]);
    lua_rawseti(L, p->rms, k);
  }
}

static int call_policy(void *ctx, const lc_BlockInfo *bi, int *level, lc_Err *err)
{
  LuaPolicy *p = ctx;
  lua_State *L = p->L;
  fill_block(p, bi);
  lua_pushvalue(L, p->fn);
  lua_pushvalue(L, p->block);
  lua_pushvalue(L, p->ctx);
  /* The message is a string whatever failed: the handler's (or, when the
     handler itself fails, Lua's own). */
  if (lua_pcall(L, 2, 1, p->handler) != LUA_OK) {
    lua_pushfstring(L, "policy function failed at block %d: %s", (int)bi->index + 1, lua_tostring(L, -1));
    lua_replace(L, p->error);
    lua_settop(L, p->error);
    return lc_fail(err, LC_E_USAGE, "%s", lua_tostring(L, p->error));
  }
  /* A level is a number with an integral value (2.0 is level 2); a string is
     not a level, even one that reads as a number. */
  int isint = 0;
  lua_Integer l = lua_type(L, -1) == LUA_TNUMBER ? lua_tointegerx(L, -1, &isint) : 0;
  int rc = LC_OK;
  if (!lua_toboolean(L, -1)) *level = -1;
  else if (isint && l >= 0 && l < p->nlevels) *level = (int)l;
  else {
    char what[96];
    rc = lc_fail(err, LC_E_USAGE,
                 "policy function returned %s for block %u (levels are 0..%d, or nil or false to cull)",
                 describe(L, -1, what, sizeof what), bi->index + 1, p->nlevels - 1);
  }
  lua_settop(L, p->error);
  return rc;
}

static int new_table_at_top(lua_State *L, const char *field, int parent)
{
  lua_newtable(L);
  lua_pushvalue(L, -1);
  lua_setfield(L, parent, field);
  return lua_gettop(L);
}

/* budget = MB or {mb = MB, fill = true|false}, or budget_mb = MB (fill): the
   atlas budget and whether what the policy leaves of it is spent refining. */
static void read_budget(lua_State *L, int t, lc_LodOptions *o)
{
  static const char *const options[] = {"mb", "fill", NULL};
  int has_mb = lua_getfield(L, t, "budget_mb") != LUA_TNIL, type = lua_getfield(L, t, "budget");
  lua_pop(L, 2);
  if (has_mb && type != LUA_TNIL) luaL_error(L, "lod: set budget or budget_mb, not both");
  o->budget_mb = lc_lua_opt_number(L, t, "budget_mb", 0);
  o->budget_no_fill = 0;
  if (type == LUA_TNUMBER) {
    o->budget_mb = lc_lua_opt_number(L, t, "budget", 0);
  } else if (type == LUA_TTABLE) {
    lua_getfield(L, t, "budget");
    int bt = lua_gettop(L);
    lc_lua_check_options(L, bt, "lod budget", options, 0);
    if (lua_getfield(L, bt, "mb") != LUA_TNUMBER) luaL_error(L, "lod: budget needs mb = a number of MB");
    lua_pop(L, 1);
    o->budget_mb = lc_lua_opt_number(L, bt, "mb", 0);
    o->budget_no_fill = !lc_lua_opt_boolean(L, bt, "fill", 1);
    lua_pop(L, 1);
  } else if (type != LUA_TNIL) {
    luaL_error(L, "lod: budget must be a number of MB or {mb = MB, fill = true|false}, got %s", lua_typename(L, type));
  }
}

void lc_lua_lod_options(lua_State *L, int t, const lc_Brick *b, lc_LodOptions *o)
{
  luaL_checktype(L, t, LUA_TTABLE);
  int type = lua_getfield(L, t, "policy");
  o->policy = LC_LOD_HYBRID;
  if (type == LUA_TSTRING) {
    if (lc_lod_policy_parse(lua_tostring(L, -1), &o->policy) != 0)
      luaL_error(L, "lod: unknown policy \"%s\" (fixed, tf, view, hybrid, or a function)", lua_tostring(L, -1));
  } else if (type != LUA_TNIL && type != LUA_TFUNCTION) {
    luaL_error(L, "lod: policy must be a name or a function, got %s", luaL_typename(L, -1));
  }
  int fn = type == LUA_TFUNCTION ? lua_gettop(L) : 0;
  if (!fn) lua_pop(L, 1);
  o->threshold = lc_lua_opt_number(L, t, "threshold", lc_lod_default_threshold(o->policy));
  read_budget(L, t, o);
  o->level = (int)lc_lua_opt_integer(L, t, "level", 0, 0, (lua_Integer)lc_brick_header(b)->levels - 1);
  if (!fn) return;

  /* the userdata, handler, ctx, five argument tables and the error slot, plus
     a call's function, arguments and result */
  luaL_checkstack(L, 16, "lod: policy function");
  LuaPolicy *p = lua_newuserdatauv(L, sizeof *p, 0);
  p->L = L;
  p->fn = fn;
  p->nlevels = (int)lc_brick_header(b)->levels;
  lua_pushcfunction(L, lc_lua_msghandler);
  p->handler = lua_gettop(L);
  lua_newtable(L);
  p->ctx = lua_gettop(L);
  set_int(L, p->ctx, "nlevels", (lua_Integer)lc_brick_header(b)->levels);
  set_int(L, p->ctx, "nblocks", (lua_Integer)lc_brick_header(b)->nblocks);
  set_num(L, p->ctx, "threshold", o->threshold);
  lua_newtable(L);
  p->block = lua_gettop(L);
  p->hist = new_table_at_top(L, "histogram", p->block);
  memset(p->shown, 0, sizeof p->shown);
  for (uint32_t i = 0; i < lc_brick_header(b)->bins; i++) {
    lua_pushinteger(L, 0);
    lua_rawseti(L, p->hist, (lua_Integer)i + 1);
  }
  p->rms = new_table_at_top(L, "rms", p->block);
  p->position = new_table_at_top(L, "grid_position", p->block);
  p->centre = new_table_at_top(L, "centre", p->block);
  lua_pushnil(L);
  p->error = lua_gettop(L);
  o->policy = LC_LOD_CALLBACK;
  o->callback = call_policy;
  o->callback_ctx = p;
}

void lc_lua_lod_select(lua_State *L, lc_LodCache *cache, const lc_Brick *b, const lc_LodOptions *o, lc_Selection *sel)
{
  lc_Err err = {0};
  int top = lua_gettop(L);
  int rc = lc_lod_select_cached(cache, b, o, sel, &err);
  lua_settop(L, top);
  if (rc != LC_OK && o->policy == LC_LOD_CALLBACK) {
    const LuaPolicy *p = o->callback_ctx;
    if (lua_isstring(L, p->error)) luaL_error(L, "lod: %s", lua_tostring(L, p->error));
  }
  if (rc != LC_OK) luaL_error(L, "lod: %s", err.msg);
  /* The levels move into a userdata, so no later Lua error can leak them. */
  uint8_t *levels = lua_newuserdatauv(L, sel->nblocks ? sel->nblocks : 1, 0);
  memcpy(levels, sel->levels, sel->nblocks);
  lc_selection_free(sel);
  sel->levels = levels;
}

void lc_lua_push_level_counts(lua_State *L, const uint32_t *counts, int nlevels)
{
  lua_createtable(L, 0, nlevels);
  for (int k = 0; k < nlevels; k++) {
    lua_pushinteger(L, counts[k]);
    lua_rawseti(L, -2, k);
  }
}

void lc_lua_push_lod_stats(lua_State *L, const lc_Selection *sel, int nlevels)
{
  lua_newtable(L);
  lc_lua_push_level_counts(L, sel->blocks_per_level, nlevels);
  lua_setfield(L, -2, "blocks_per_level");
  lua_pushinteger(L, (lua_Integer)sel->bytes);
  lua_setfield(L, -2, "bytes");
  lua_pushinteger(L, sel->culled);
  lua_setfield(L, -2, "culled");
  lua_pushnumber(L, sel->data_reduction);
  lua_setfield(L, -2, "data_reduction");
  lua_pushnumber(L, sel->ms);
  lua_setfield(L, -2, "ms");
  lua_pushboolean(L, sel->cached);
  lua_setfield(L, -2, "cached");
}
