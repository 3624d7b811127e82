/* Sequential reading of voxel bytes that may span several files, each raw or
   zlib/gzip-compressed, starting at an offset. Readers describe where the data
   lies; this module alone touches the bytes. */
#ifndef LC_BYTESTREAM_H
#define LC_BYTESTREAM_H

#include <stddef.h>
#include <stdint.h>

#include "lodcast.h"

typedef enum lc_Encoding { LC_ENC_RAW, LC_ENC_DEFLATE /* zlib or gzip, detected */ } lc_Encoding;

typedef struct lc_StreamPart {
  char path[1024];
  uint64_t file_offset;  /* bytes of the file before the data (or the compressed stream) */
  uint64_t decoded_skip; /* decoded bytes to drop before the data (NIfTI .nii.gz offset) */
  uint64_t bytes;        /* decoded bytes of voxel data this part holds */
  lc_Encoding encoding;
} lc_StreamPart;

typedef struct lc_ByteStream lc_ByteStream;

/* Checks every part (files exist; a raw part's file holds exactly file_offset + bytes
   bytes, or at least that many when allow_trailing) and opens the first. The parts
   array is copied. Returns NULL with err set on failure. */
lc_ByteStream *lc_bytestream_open(const lc_StreamPart *parts, int nparts, int allow_trailing,
                                  lc_Err *err);

/* Reads exactly n bytes into dst. A part that ends early is LC_E_TRUNCATED, a
   compressed part with data past its announced bytes LC_E_FORMAT, naming the file. */
int lc_bytestream_read(lc_ByteStream *s, void *dst, size_t n, lc_Err *err);

/* Starts again from the first byte of the first part. */
int lc_bytestream_rewind(lc_ByteStream *s, lc_Err *err);

/* Closes the stream; NULL is fine. */
void lc_bytestream_close(lc_ByteStream *s);

/* Size of a file in bytes, or -1 when it cannot be stat'ed. */
int64_t lc_file_size(const char *path);

#endif
