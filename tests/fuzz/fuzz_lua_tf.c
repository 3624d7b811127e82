/* TF tables through the Lua layer: lodcast.tf(INPUT), INPUT a Lua expression
   (a seed is `{{0, 0, 0, 0, 0}, {1, 1, 1, 1, 1}, raw = false}`); a TF that is
   made is then read back (points, raw), evaluated and baked as a frame would. */
#include "fuzz_lua.h"
#include "tf.h"

static void use_tf(lua_State *L)
{
  const lc_TF *tf = luaL_checkudata(L, -1, "lodcast.TF");
  static float table[256 * 4];
  double rgba[4];
  for (int i = -2; i <= 258; i += 13) lc_tf_eval(tf, i, 0, 255, rgba);
  lc_tf_bake(tf, 0, 255, 0.5, 256, table);
  lc_tf_bake(tf, -1e30, 1e30, 3, 256, table);
  lc_tf_bake(tf, 7, 7, 1, 256, table);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
  static const char *const properties[] = {"points", "raw", NULL};
  FuzzLuaRun run = {data, size, "tf", properties, use_tf};
  fuzz_lua_run(&run);
  return 0;
}
