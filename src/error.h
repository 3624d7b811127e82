/* Status codes and the error record every fallible lodcast function fills. */
#ifndef LC_ERROR_H
#define LC_ERROR_H

/* Status: 0 on success, one of these (negative) on failure. Stable numbers. */
enum {
  LC_OK = 0,
  LC_E_IO = -1,        /* a file could not be opened, read or written */
  LC_E_FORMAT = -2,    /* a header or data is malformed or inconsistent */
  LC_E_TRUNCATED = -3, /* a file ends before the data it announces */
  LC_E_UNSUPPORTED = -4,
  LC_E_NOMEM = -5,
  LC_E_RANGE = -6,     /* a size, index or value out of its allowed range */
  LC_E_CORRUPT = -7,   /* a checksum or compressed frame does not verify */
  LC_E_USAGE = -8      /* bad arguments from the caller */
};

/* One human-readable message naming the file and the problem. */
typedef struct lc_Err {
  int code;
  char msg[512];
} lc_Err;

/* Name of a status code ("I/O error", ...); never NULL. */
const char *lc_strerror(int code);

/* Records code and a printf-style message in err (when err is non-NULL) and
   returns code, so error paths stay one line: return lc_fail(err, LC_E_IO, ...). */
int lc_fail(lc_Err *err, int code, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

#endif
