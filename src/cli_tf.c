#include "cli_tf.h"

#include <string.h>

#include "cli_options.h"
#include "lua_run.h"

static int is_tf_file(const char *name)
{
  size_t len = strlen(name);
  return len > 4 && strcmp(name + len - 4, ".lua") == 0;
}

int lc_cli_load_tf(const char *cmd, const char *name, lc_TF *tf, lc_TfLook *look)
{
  lc_Err err = {0};
  if (look) *look = (lc_TfLook){0};
  if (is_tf_file(name)) return lc_tf_load_lua(name, tf, look, &err) == LC_OK ? 0 : lc_cli_failure(cmd, "%s", err.msg);
  for (const char *k = lc_tf_preset_names(); *k;) {
    size_t len = strcspn(k, ",");
    if (len == strlen(name) && strncmp(k, name, len) == 0) return 0;
    k += len;
    k += strspn(k, ", ");
  }
  return lc_cli_usage_error(cmd, "unknown transfer function preset '%s' (known: %s)", name, lc_tf_preset_names());
}

int lc_cli_tf_for_volume(const char *name, const lc_Brick *b, lc_TF *tf, lc_Err *err)
{
  if (!is_tf_file(name)) return lc_tf_preset_for(tf, name, b, err);
  lc_tf_for_volume(tf, b);
  return LC_OK;
}
