/* OpenCL 1.2 through the ICD loader: device selection, program builds with
   their log, and the one translation of cl_int errors into lodcast's. */
#ifndef LC_CLCONTEXT_H
#define LC_CLCONTEXT_H

#define CL_TARGET_OPENCL_VERSION 120
#include <CL/cl.h>

#include "lodcast.h"

typedef struct lc_CLContext {
  cl_platform_id platform;
  cl_device_id device;
  cl_context context;
  cl_command_queue queue;
  char platform_name[256], device_name[256];
  cl_ulong global_mem, max_alloc;
  cl_device_type type;
} lc_CLContext;

/* Opens a device. selector (NULL or "" for the first device) is a device index
   counted over all platforms, or a case-insensitive substring of "platform name /
   device name". On failure nothing is left open and err lists the devices there are. */
int lc_cl_open(lc_CLContext *c, const char *selector, lc_Err *err);

/* Releases everything lc_cl_open made; safe on a zeroed or closed context. */
void lc_cl_close(lc_CLContext *c);

/* Builds source with options; on a build failure err holds the build log. */
int lc_cl_build(lc_CLContext *c, const char *source, const char *options, cl_program *out, lc_Err *err);

/* Fails with "what: CL_ERROR_NAME" when status is not CL_SUCCESS; else LC_OK. */
int lc_cl_check(cl_int status, const char *what, lc_Err *err);

/* Name of an OpenCL status ("CL_OUT_OF_RESOURCES", ...). */
const char *lc_cl_status_name(cl_int status);

#endif
