#include "lua_progress.h"

#include <lauxlib.h>
#include <stdio.h>
#include <string.h>

#include "lua_aux.h"
#include "progress.h"

#define PROGRESS "lodcast.Progress"
/* Registry field: how many batch bars are drawing now. */
#define ACTIVE "lodcast.progress.active"

typedef struct LProgress {
  lc_Progress bar;
  uint64_t done, total;
  int open;       /* begun and not yet ended */
  char label[64]; /* bar.label points here (a full userdata never moves) */
} LProgress;

#define toprogress(L, i) ((LProgress *)luaL_checkudata(L, i, PROGRESS))

static void count_active(lua_State *L, int delta)
{
  lua_getfield(L, LUA_REGISTRYINDEX, ACTIVE);
  lua_Integer n = lua_tointeger(L, -1) + delta;
  lua_pop(L, 1);
  lua_pushinteger(L, n);
  lua_setfield(L, LUA_REGISTRYINDEX, ACTIVE);
}

/* package.loaded.lodcast.quiet, read raw: true when the script is to be silent. */
static int quiet(lua_State *L)
{
  luaL_getsubtable(L, LUA_REGISTRYINDEX, LUA_LOADED_TABLE);
  int q = 0;
  if (lua_getfield(L, -1, "lodcast") == LUA_TTABLE) {
    lua_pushliteral(L, "quiet");
    lua_rawget(L, -2);
    q = lua_toboolean(L, -1);
    lua_pop(L, 1);
  }
  lua_pop(L, 2);
  return q;
}

int lc_lua_frame_progress_off(lua_State *L)
{
  lua_getfield(L, LUA_REGISTRYINDEX, ACTIVE);
  int active = lua_tointeger(L, -1) > 0;
  lua_pop(L, 1);
  return active || quiet(L);
}

/* lodcast.progress(n [, label]): a bar over n frames. */
static int l_progress(lua_State *L)
{
  lua_Integer n = luaL_checkinteger(L, 1);
  luaL_argcheck(L, n >= 1, 1, "the count of frames must be at least 1");
  const char *label = luaL_optstring(L, 2, "frames");
  LProgress *p = lua_newuserdatauv(L, sizeof *p, 0);
  memset(p, 0, sizeof *p);
  luaL_setmetatable(L, PROGRESS);
  snprintf(p->label, sizeof p->label, "%s", label);
  p->total = (uint64_t)n;
  lc_progress_begin_count(&p->bar, p->label, "frames", 0, !quiet(L));
  p->open = 1;
  if (p->bar.enabled) count_active(L, 1);
  return 1;
}

static void end_bar(lua_State *L, LProgress *p)
{
  if (!p->open) return;
  p->open = 0;
  lc_progress_end(&p->bar, p->done);
  if (p->bar.enabled) count_active(L, -1);
}

/* p:step([k]): k (default 1) more frames done; never past n. */
static int progress_step(lua_State *L)
{
  LProgress *p = toprogress(L, 1);
  lua_Integer k = luaL_optinteger(L, 2, 1);
  luaL_argcheck(L, k >= 0, 2, "a step cannot be negative");
  if (!p->open) return luaL_error(L, "attempt to step a finished " PROGRESS);
  p->done = (uint64_t)k > p->total - p->done ? p->total : p->done + (uint64_t)k;
  lc_progress_update(&p->bar, p->done, p->total);
  return 0;
}

/* p:done(): the last state drawn and the line ended; again does nothing. */
static int progress_done(lua_State *L)
{
  end_bar(L, toprogress(L, 1));
  return 0;
}

static int progress_count(lua_State *L)
{
  lua_pushinteger(L, (lua_Integer)toprogress(L, 1)->done);
  return 1;
}

static int progress_shown(lua_State *L)
{
  lua_pushboolean(L, toprogress(L, 1)->bar.enabled);
  return 1;
}

void lc_lua_open_progress(lua_State *L, int quiet_default)
{
  static const luaL_Reg meta[] = {{"__gc", progress_done}, {"__close", progress_done}, {NULL, NULL}};
  static const luaL_Reg methods[] = {{"step", progress_step}, {"done", progress_done}, {NULL, NULL}};
  static const luaL_Reg properties[] = {{"count", progress_count}, {"shown", progress_shown}, {NULL, NULL}};
  lc_lua_new_type(L, PROGRESS, meta, methods, properties);
  lua_pushcfunction(L, l_progress);
  lua_setfield(L, -2, "progress");
  lua_pushboolean(L, quiet_default);
  lua_setfield(L, -2, "quiet");
}
