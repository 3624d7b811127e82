/* TF files (`--tf FILE.lua`): the input is the file, loaded by
   lc_tf_load_lua in its sandbox (no files, modules or output; an
   instruction count and a memory cap), then evaluated and baked. */
#include "fuzz_common.h"
#include "lua_run.h"
#include "tf.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
  lc_TF tf;
  lc_TfLook look; /* the file's shading and gradient opacity, if it gives them */
  lc_Err err = {0};
  if (lc_tf_load_lua(fuzz_write(0, "f.lua", data, size), &tf, &look, &err) != LC_OK) return 0;
  static float table[1024 * 4];
  double rgba[4];
  for (int i = -2; i <= 258; i += 13) lc_tf_eval(&tf, i, 0, 255, rgba);
  lc_tf_bake(&tf, 0, 255, 0.5, 1024, table);
  return 0;
}
