/* The `lodcast` Lua module: a thin binding of the C API. It checks arguments,
   wraps handles in userdata and turns status codes into Lua errors (misuse) or
   `nil, message, code` (failures of the world); no rendering logic lives here. */
#ifndef LC_LUA_API_H
#define LC_LUA_API_H

#include <lua.h>

/* Opens the module and leaves it on the stack (the package.preload loader). */
int luaopen_lodcast(lua_State *L);

/* Registers the lodcast.TF type and pushes the table lodcast.tf (callable:
   lodcast.tf{points}; preset, presets, and the helpers of lua/lodcast/
   tf_helpers.lua, loaded on first use): all a TF file may reach. */
void lc_lua_push_tf_table(lua_State *L);

#endif
