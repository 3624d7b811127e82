#include "paths.h"

#include "lodcast.h"

#include <libgen.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

static int is_data_dir(const char *dir)
{
  char k[4200], l[4200];
  struct stat st;
  snprintf(k, sizeof k, "%s/kernels", dir);
  snprintf(l, sizeof l, "%s/lua", dir);
  return stat(k, &st) == 0 && S_ISDIR(st.st_mode) && stat(l, &st) == 0 && S_ISDIR(st.st_mode);
}

int lc_data_dir(char *out, size_t size)
{
  const char *env = getenv("LODCAST_DATA");
  if (env && *env) {
    snprintf(out, size, "%s", env);
    return is_data_dir(out) ? 0 : -1;
  }
  char exe[4096];
  ssize_t n = readlink("/proc/self/exe", exe, sizeof exe - 1);
  if (n <= 0) return -1;
  exe[n] = '\0';
  char *bin_dir = dirname(exe);
  const char *candidates[] = {"%s/../share/lodcast", "%s/.."};
  for (size_t i = 0; i < sizeof candidates / sizeof candidates[0]; i++) {
    char dir[4200], real[4096];
    snprintf(dir, sizeof dir, candidates[i], bin_dir);
    if (is_data_dir(dir) && realpath(dir, real)) {
      snprintf(out, size, "%s", real);
      return 0;
    }
  }
  return -1;
}

int lc_frontend_renderer_config(const char *device, int verbose, char *kernel_dir, size_t size,
                                lc_RendererConfig *cfg, lc_Err *err)
{
  char dir[4096];
  if (lc_data_dir(dir, sizeof dir) != 0)
    return lc_fail(err, LC_E_IO, "cannot find the kernels folder (set LODCAST_DATA to the folder holding kernels/)");
  snprintf(kernel_dir, size, "%s/kernels", dir);
  const char *env = getenv("LODCAST_DEVICE");
  *cfg = (lc_RendererConfig){.device = device && *device ? device : env, .kernel_dir = kernel_dir, .verbose = verbose};
  return LC_OK;
}
