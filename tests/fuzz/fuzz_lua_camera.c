/* Camera tables through the Lua layer: lodcast.camera(INPUT), INPUT a Lua
   expression (a seed is `{eye = {0, -500, 0}, target = {0, 0, 0}, fov = 30}`);
   a camera that is made is read back and its corner and centre rays cast. */
#include "camera.h"
#include "fuzz_lua.h"

static void use_camera(lua_State *L)
{
  const lc_Camera *cam = luaL_checkudata(L, -1, "lodcast.Camera");
  lc_CameraBasis b;
  lc_Err err = {0};
  if (lc_camera_basis(cam, &b, &err) != LC_OK) luaL_error(L, "a checked camera has no basis: %s", err.msg);
  double origin[3], dir[3];
  static const uint32_t xy[][2] = {{0, 0}, {639, 0}, {0, 479}, {639, 479}, {320, 240}};
  for (int i = 0; i < 5; i++) lc_camera_ray(&b, 640, 480, xy[i][0], xy[i][1], origin, dir);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
  static const char *const properties[] = {"eye", "target", "up", "fov", "ortho_height", NULL};
  FuzzLuaRun run = {data, size, "camera", properties, use_camera};
  fuzz_lua_run(&run);
  return 0;
}
