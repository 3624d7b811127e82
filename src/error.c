/* Status codes and the error record every fallible lodcast function fills
   (declared in lodcast.h): their names and the one-line failure idiom. */
#include "lodcast.h"

#include <stdarg.h>
#include <stdio.h>

const char *lc_strerror(int code)
{
  switch (code) {
  case LC_OK: return "success";
  case LC_E_IO: return "I/O error";
  case LC_E_FORMAT: return "malformed input";
  case LC_E_TRUNCATED: return "truncated file";
  case LC_E_UNSUPPORTED: return "unsupported";
  case LC_E_NOMEM: return "out of memory";
  case LC_E_RANGE: return "out of range";
  case LC_E_CORRUPT: return "corrupt data";
  case LC_E_USAGE: return "usage error";
  default: return "unknown error";
  }
}

int lc_fail(lc_Err *err, int code, const char *fmt, ...)
{
  if (err) {
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err->msg, sizeof err->msg, fmt, ap);
    va_end(ap);
    err->code = code;
  }
  return code;
}
