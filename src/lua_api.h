/* The `lodcast` Lua module: a thin binding of the C API. It checks arguments,
   wraps handles in userdata and turns status codes into Lua errors (misuse) or
   `nil, message, code` (failures of the world); no rendering logic lives here. */
#ifndef LC_LUA_API_H
#define LC_LUA_API_H

#include <lua.h>

#include "lodcast.h"

/* Opens the module and leaves it on the stack (the package.preload loader). */
int luaopen_lodcast(lua_State *L);

/* Registers the lodcast.TF type and pushes the table lodcast.tf (callable:
   lodcast.tf{points}; preset, presets, and the helpers of lua/lodcast/
   tf_helpers.lua, loaded on first use): all a TF file may reach. */
void lc_lua_push_tf_table(lua_State *L);

/* Field `shading` of the table at t into *out: true (VTK's lighting,
   lc_shading_defaults), false (off), or {ambient=, diffuse=, specular=,
   shininess=} (on, the fields left out at VTK's); nil leaves *out as it was.
   Raises "WHAT: ..." for anything else (render options and TF files share it;
   the ranges are lc_render_check_options'). */
void lc_lua_read_shading(lua_State *L, int t, const char *what, lc_Shading *out);

/* Field `gradient_opacity` of the table at t into *out: {lo, hi} (on) or false
   (off); nil leaves *out as it was. Raises "WHAT: ..." for anything else. */
void lc_lua_read_gradient_opacity(lua_State *L, int t, const char *what, lc_GradientOpacity *out);

#endif
