/* The Lua side of level-of-detail selection: reading `lod` options (a policy
   name or a Lua function per block), running a selection, and its stats. */
#ifndef LC_LUA_LOD_H
#define LC_LUA_LOD_H

#include <lua.h>

#include "lodcast.h"

/* Reads policy=, threshold=, level=, budget= or budget_mb= from the table at index t into o
   (camera, TF and size are the caller's, and so is the check for unknown keys).
   A function policy is called per block with (block, ctx) under a traceback
   message handler; it and its reused argument tables are pushed on the stack,
   where they must stay until the selection has run. Misuse raises a Lua error. */
void lc_lua_lod_options(lua_State *L, int t, const lc_Brick *b, lc_LodOptions *o);

/* Runs lc_lod_select through cache (the volume's; NULL: none); raises a Lua
   error when it fails (a policy function's error with its traceback).
   sel->levels then points into a userdata pushed on the stack (do not free it). */
void lc_lua_lod_select(lua_State *L, lc_LodCache *cache, const lc_Brick *b, const lc_LodOptions *o, lc_Selection *sel);

/* Pushes a table of block counts keyed by level from 0: {[0] = counts[0], ...}. */
void lc_lua_push_level_counts(lua_State *L, const uint32_t *counts, int nlevels);

/* Pushes {blocks_per_level = {[0] = blocks at L0, ...}, bytes, culled, data_reduction, ms, cached}. */
void lc_lua_push_lod_stats(lua_State *L, const lc_Selection *sel, int nlevels);

#endif
