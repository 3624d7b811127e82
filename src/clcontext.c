#include "clcontext.h"

#include <ctype.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

enum { MAX_PLATFORMS = 16, MAX_DEVICES = 64 };

const char *lc_cl_status_name(cl_int s)
{
  switch (s) {
#define NAME(x) case x: return #x;
    NAME(CL_SUCCESS) NAME(CL_DEVICE_NOT_FOUND) NAME(CL_DEVICE_NOT_AVAILABLE)
    NAME(CL_COMPILER_NOT_AVAILABLE) NAME(CL_MEM_OBJECT_ALLOCATION_FAILURE) NAME(CL_OUT_OF_RESOURCES)
    NAME(CL_OUT_OF_HOST_MEMORY) NAME(CL_BUILD_PROGRAM_FAILURE) NAME(CL_INVALID_VALUE)
    NAME(CL_INVALID_DEVICE) NAME(CL_INVALID_CONTEXT) NAME(CL_INVALID_COMMAND_QUEUE)
    NAME(CL_INVALID_MEM_OBJECT) NAME(CL_INVALID_PROGRAM) NAME(CL_INVALID_KERNEL_NAME)
    NAME(CL_INVALID_KERNEL) NAME(CL_INVALID_ARG_INDEX) NAME(CL_INVALID_ARG_VALUE)
    NAME(CL_INVALID_ARG_SIZE) NAME(CL_INVALID_KERNEL_ARGS) NAME(CL_INVALID_WORK_DIMENSION)
    NAME(CL_INVALID_WORK_GROUP_SIZE) NAME(CL_INVALID_GLOBAL_WORK_SIZE) NAME(CL_INVALID_BUFFER_SIZE)
    NAME(CL_INVALID_PLATFORM) NAME(CL_INVALID_BUILD_OPTIONS) NAME(CL_INVALID_OPERATION)
#undef NAME
  default: return "CL_UNKNOWN_ERROR";
  }
}

int lc_cl_check(cl_int status, const char *what, lc_Err *err)
{
  if (status == CL_SUCCESS) return LC_OK;
  int code = status == CL_OUT_OF_HOST_MEMORY || status == CL_MEM_OBJECT_ALLOCATION_FAILURE ||
                     status == CL_OUT_OF_RESOURCES
                 ? LC_E_NOMEM
                 : LC_E_IO;
  return lc_fail(err, code, "OpenCL: %s: %s (%d)", what, lc_cl_status_name(status), status);
}

static int contains_nocase(const char *hay, const char *needle)
{
  size_t n = strlen(needle);
  for (; *hay; hay++) {
    size_t i = 0;
    while (i < n && hay[i] && tolower((unsigned char)hay[i]) == tolower((unsigned char)needle[i])) i++;
    if (i == n) return 1;
  }
  return n == 0;
}

typedef struct DeviceEntry {
  cl_platform_id platform;
  cl_device_id device;
  char label[520];
} DeviceEntry;

static int list_devices(DeviceEntry *out, int max, lc_Err *err)
{
  cl_platform_id platforms[MAX_PLATFORMS];
  cl_uint np = 0;
  if (clGetPlatformIDs(MAX_PLATFORMS, platforms, &np) != CL_SUCCESS || np == 0)
    return lc_fail(err, LC_E_UNSUPPORTED, "OpenCL: no platform found (is an ICD such as pocl-opencl-icd installed?)");
  int count = 0;
  for (cl_uint p = 0; p < np && p < MAX_PLATFORMS; p++) {
    cl_device_id devices[MAX_DEVICES];
    cl_uint nd = 0;
    if (clGetDeviceIDs(platforms[p], CL_DEVICE_TYPE_ALL, MAX_DEVICES, devices, &nd) != CL_SUCCESS) continue;
    char pname[256] = "";
    clGetPlatformInfo(platforms[p], CL_PLATFORM_NAME, sizeof pname, pname, NULL);
    for (cl_uint d = 0; d < nd && d < MAX_DEVICES && count < max; d++) {
      char dname[256] = "";
      clGetDeviceInfo(devices[d], CL_DEVICE_NAME, sizeof dname, dname, NULL);
      out[count].platform = platforms[p];
      out[count].device = devices[d];
      snprintf(out[count].label, sizeof out[count].label, "%.255s / %.255s", pname, dname);
      count++;
    }
  }
  if (count == 0) return lc_fail(err, LC_E_UNSUPPORTED, "OpenCL: no device found");
  return count;
}

static int pick_device(const DeviceEntry *list, int count, const char *selector)
{
  if (!selector || !*selector) return 0;
  char *end;
  long index = strtol(selector, &end, 10);
  if (*end == '\0') return index >= 0 && index < count ? (int)index : -1;
  for (int i = 0; i < count; i++)
    if (contains_nocase(list[i].label, selector)) return i;
  return -1;
}

int lc_cl_open(lc_CLContext *c, const char *selector, lc_Err *err)
{
  memset(c, 0, sizeof *c);
  DeviceEntry list[MAX_DEVICES];
  int count = list_devices(list, MAX_DEVICES, err);
  if (count < 0) return count;
  int pick = pick_device(list, count, selector);
  if (pick < 0) {
    char known[2048] = "";
    for (int i = 0; i < count; i++) {
      size_t used = strlen(known);
      snprintf(known + used, sizeof known - used, "%s%d: %s", i ? "; " : "", i, list[i].label);
    }
    return lc_fail(err, LC_E_USAGE, "OpenCL: no device matches '%s' (devices: %s)", selector, known);
  }
  c->platform = list[pick].platform;
  c->device = list[pick].device;
  clGetPlatformInfo(c->platform, CL_PLATFORM_NAME, sizeof c->platform_name, c->platform_name, NULL);
  clGetDeviceInfo(c->device, CL_DEVICE_NAME, sizeof c->device_name, c->device_name, NULL);
  clGetDeviceInfo(c->device, CL_DEVICE_GLOBAL_MEM_SIZE, sizeof c->global_mem, &c->global_mem, NULL);
  clGetDeviceInfo(c->device, CL_DEVICE_TYPE, sizeof c->type, &c->type, NULL);
  clGetDeviceInfo(c->device, CL_DEVICE_MAX_MEM_ALLOC_SIZE, sizeof c->max_alloc, &c->max_alloc, NULL);
  cl_int status;
  c->context = clCreateContext(NULL, 1, &c->device, NULL, NULL, &status);
  if (lc_cl_check(status, "clCreateContext", err) != LC_OK) goto fail;
  c->queue = clCreateCommandQueue(c->context, c->device, 0, &status);
  if (lc_cl_check(status, "clCreateCommandQueue", err) != LC_OK) goto fail;
  return LC_OK;
fail:
  lc_cl_close(c);
  return err ? err->code : LC_E_IO;
}

void lc_cl_close(lc_CLContext *c)
{
  if (c->queue) clReleaseCommandQueue(c->queue);
  if (c->context) clReleaseContext(c->context);
  c->queue = NULL;
  c->context = NULL;
}

int lc_cl_build(lc_CLContext *c, const char *source, const char *options, cl_program *out, lc_Err *err)
{
  cl_int status;
  cl_program prog = clCreateProgramWithSource(c->context, 1, &source, NULL, &status);
  if (lc_cl_check(status, "clCreateProgramWithSource", err) != LC_OK) return err ? err->code : LC_E_IO;
  status = clBuildProgram(prog, 1, &c->device, options, NULL, NULL);
  if (status != CL_SUCCESS) {
    char log[16384] = "";
    clGetProgramBuildInfo(prog, c->device, CL_PROGRAM_BUILD_LOG, sizeof log - 1, log, NULL);
    clReleaseProgram(prog);
    fprintf(stderr, "lodcast: OpenCL build log:\n%s\n", log); /* err holds only its start */
    return lc_fail(err, LC_E_IO, "OpenCL: kernel build failed (%s) with options '%s':\n%s",
                   lc_cl_status_name(status), options, log);
  }
  *out = prog;
  return LC_OK;
}
