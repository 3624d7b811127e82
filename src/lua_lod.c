#include "lua_lod.h"

#include <lauxlib.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

/* A Lua function policy; the stack indices stay valid during the selection.
   The argument tables are reused from block to block (the policy reads them, it
   does not keep or change them); `shown` mirrors the histogram table's counts. */
typedef struct LuaPolicy {
  lua_State *L;
  int fn, block, ctx, hist, rms, grid, centre;
  int levels;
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
    lua_rawseti(L, p->grid, k + 1);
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
  if (lua_pcall(L, 2, 1, 0) != LUA_OK) {
    char what[96];
    const char *msg = lua_type(L, -1) == LUA_TSTRING ? lua_tostring(L, -1) : describe(L, -1, what, sizeof what);
    lc_fail(err, LC_E_USAGE, "policy function failed at block %u: %s", bi->index + 1, msg);
    lua_settop(L, p->centre);
    return LC_E_USAGE;
  }
  /* A level is a number with an integral value (2.0 is level 2); a string is
     not a level, even one that reads as a number. */
  int isint = 0;
  lua_Integer l = lua_type(L, -1) == LUA_TNUMBER ? lua_tointegerx(L, -1, &isint) : 0;
  int rc = LC_OK;
  if (lua_isnil(L, -1)) *level = -1;
  else if (isint && l >= 0 && l < p->levels) *level = (int)l;
  else {
    char what[96];
    rc = lc_fail(err, LC_E_USAGE, "policy function returned %s for block %u (levels are 0..%d, or nil to cull)",
                 describe(L, -1, what, sizeof what), bi->index + 1, p->levels - 1);
  }
  lua_settop(L, p->centre);
  return rc;
}

static int new_table_at_top(lua_State *L, const char *field, int parent)
{
  lua_newtable(L);
  lua_pushvalue(L, -1);
  lua_setfield(L, parent, field);
  return lua_gettop(L);
}

/* Thresholds mean different things per policy; these give a few-to-one data
   reduction on the bundled CT (docs/TRADEOFF.md). */
static double default_threshold(lc_LodPolicy policy)
{
  switch (policy) {
  case LC_LOD_TF: return 1e-4;
  case LC_LOD_VIEW: return 1.0;
  case LC_LOD_HYBRID: return 1e-3;
  default: return 0.0;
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
  lua_getfield(L, t, "threshold");
  if (!lua_isnil(L, -1) && !lua_isnumber(L, -1)) luaL_error(L, "lod: threshold must be a number");
  o->threshold = luaL_optnumber(L, -1, default_threshold(o->policy));
  lua_pop(L, 1);
  lua_getfield(L, t, "budget_mb");
  if (!lua_isnil(L, -1) && !lua_isnumber(L, -1)) luaL_error(L, "lod: budget_mb must be a number");
  o->budget_mb = luaL_optnumber(L, -1, 0);
  lua_pop(L, 1);
  lua_getfield(L, t, "level");
  int isint = 1;
  lua_Integer level = lua_isnil(L, -1) ? 0 : lua_tointegerx(L, -1, &isint);
  if (!isint || level < 0 || level >= (lua_Integer)lc_brick_header(b)->levels)
    luaL_error(L, "lod: level must be an integer in 0..%d", (int)lc_brick_header(b)->levels - 1);
  o->level = (int)level;
  lua_pop(L, 1);
  if (!fn) return;

  /* the userdata, ctx and the five argument tables, plus a call's function,
     arguments and result */
  luaL_checkstack(L, 16, "lod: policy function");
  LuaPolicy *p = lua_newuserdatauv(L, sizeof *p, 0);
  p->L = L;
  p->fn = fn;
  p->levels = (int)lc_brick_header(b)->levels;
  lua_newtable(L);
  p->ctx = lua_gettop(L);
  set_int(L, p->ctx, "levels", (lua_Integer)lc_brick_header(b)->levels);
  set_int(L, p->ctx, "blocks", (lua_Integer)lc_brick_header(b)->nblocks);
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
  p->grid = new_table_at_top(L, "grid", p->block);
  p->centre = new_table_at_top(L, "centre", p->block);
  o->policy = LC_LOD_CALLBACK;
  o->callback = call_policy;
  o->callback_ctx = p;
}

void lc_lua_lod_select(lua_State *L, const lc_Brick *b, const lc_LodOptions *o, lc_Selection *sel)
{
  lc_Err err = {0};
  int top = lua_gettop(L);
  int rc = lc_lod_select(b, o, sel, &err);
  lua_settop(L, top);
  if (rc != LC_OK) luaL_error(L, "lod: %s", err.msg);
  /* The levels move into a userdata, so no later Lua error can leak them. */
  uint8_t *levels = lua_newuserdatauv(L, sel->nblocks ? sel->nblocks : 1, 0);
  memcpy(levels, sel->levels, sel->nblocks);
  lc_selection_free(sel);
  sel->levels = levels;
}

void lc_lua_push_level_counts(lua_State *L, const uint32_t *counts, int levels)
{
  lua_createtable(L, 0, levels);
  for (int k = 0; k < levels; k++) {
    lua_pushinteger(L, counts[k]);
    lua_rawseti(L, -2, k);
  }
}

void lc_lua_push_lod_stats(lua_State *L, const lc_Selection *sel, int levels)
{
  lua_newtable(L);
  lc_lua_push_level_counts(L, sel->blocks_per_level, levels);
  lua_setfield(L, -2, "levels");
  lua_pushinteger(L, (lua_Integer)sel->bytes);
  lua_setfield(L, -2, "bytes");
  lua_pushinteger(L, sel->culled);
  lua_setfield(L, -2, "culled");
  lua_pushnumber(L, sel->data_reduction);
  lua_setfield(L, -2, "data_reduction");
  lua_pushnumber(L, sel->ms);
  lua_setfield(L, -2, "ms");
}
