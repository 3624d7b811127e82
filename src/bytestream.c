#include "bytestream.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <zlib.h>

enum { INPUT_CHUNK = 1 << 17 };

struct lc_ByteStream {
  lc_StreamPart *parts;
  int nparts;
  int current;        /* index of the open part */
  FILE *file;
  uint64_t remaining; /* decoded bytes of the current part not yet returned */
  z_stream z;
  int z_active;
  int z_ended;        /* the compressed stream reached its end */
  unsigned char *in;
};

int64_t lc_file_size(const char *path)
{
  struct stat st;
  if (stat(path, &st) != 0) return -1;
  return (int64_t)st.st_size;
}

static void close_part(lc_ByteStream *s)
{
  if (s->z_active) inflateEnd(&s->z);
  s->z_active = 0;
  if (s->file) fclose(s->file);
  s->file = NULL;
}

static int fill_input(lc_ByteStream *s)
{
  size_t got = fread(s->in, 1, INPUT_CHUNK, s->file);
  s->z.next_in = s->in;
  s->z.avail_in = (uInt)got;
  return got > 0;
}

/* Decodes up to n bytes of the current compressed part; returns the count or -1. */
static int64_t inflate_some(lc_ByteStream *s, unsigned char *dst, size_t n, lc_Err *err)
{
  const char *path = s->parts[s->current].path;
  s->z.next_out = dst;
  s->z.avail_out = (uInt)n;
  while (s->z.avail_out > 0) {
    if (s->z_ended) {
      /* Concatenated gzip members continue the same stream. */
      if (s->z.avail_in == 0 && !fill_input(s)) break;
      if (inflateReset(&s->z) != Z_OK) break;
      s->z_ended = 0;
    }
    if (s->z.avail_in == 0 && !fill_input(s)) break;
    int rc = inflate(&s->z, Z_NO_FLUSH);
    if (rc == Z_STREAM_END) s->z_ended = 1;
    else if (rc != Z_OK && rc != Z_BUF_ERROR) {
      lc_fail(err, LC_E_CORRUPT, "%s: compressed data is corrupt (zlib: %s)", path,
              s->z.msg ? s->z.msg : "error");
      return -1;
    }
  }
  if (ferror(s->file)) {
    lc_fail(err, LC_E_IO, "%s: read failed: %s", path, strerror(errno));
    return -1;
  }
  return (int64_t)(n - s->z.avail_out);
}

static int open_part(lc_ByteStream *s, int index, lc_Err *err)
{
  const lc_StreamPart *p = &s->parts[index];
  s->current = index;
  s->file = fopen(p->path, "rb");
  if (!s->file) return lc_fail(err, LC_E_IO, "%s: cannot open: %s", p->path, strerror(errno));
  if (fseeko(s->file, (off_t)p->file_offset, SEEK_SET) != 0)
    return lc_fail(err, LC_E_IO, "%s: cannot seek to byte %llu", p->path,
                   (unsigned long long)p->file_offset);
  s->remaining = p->bytes;
  if (p->encoding == LC_ENC_RAW) return LC_OK;

  memset(&s->z, 0, sizeof s->z);
  if (inflateInit2(&s->z, 15 + 32) != Z_OK) return lc_fail(err, LC_E_NOMEM, "zlib init failed");
  s->z_active = 1;
  s->z_ended = 0;
  unsigned char sink[4096];
  for (uint64_t left = p->decoded_skip; left > 0;) {
    size_t want = left < sizeof sink ? (size_t)left : sizeof sink;
    int64_t got = inflate_some(s, sink, want, err);
    if (got < 0) return err ? err->code : LC_E_CORRUPT;
    if ((size_t)got < want)
      return lc_fail(err, LC_E_TRUNCATED, "%s: compressed data ends inside the header", p->path);
    left -= (uint64_t)got;
  }
  return LC_OK;
}

/* After a compressed part's last byte: nothing may follow. Extra data is decoded
   to the stream's end first, so that corruption is reported as corruption. */
static int check_part_end(lc_ByteStream *s, lc_Err *err)
{
  if (s->parts[s->current].encoding == LC_ENC_RAW) return LC_OK;
  unsigned char sink[4096];
  int64_t got = inflate_some(s, sink, 1, err);
  if (got <= 0) return got < 0 ? (err ? err->code : LC_E_CORRUPT) : LC_OK;
  while (!s->z_ended && (got = inflate_some(s, sink, sizeof sink, err)) > 0) continue;
  if (got < 0) return err ? err->code : LC_E_CORRUPT;
  return lc_fail(err, LC_E_FORMAT, "%s: holds more decompressed data than the %llu bytes expected",
                 s->parts[s->current].path, (unsigned long long)s->parts[s->current].bytes);
}

lc_ByteStream *lc_bytestream_open(const lc_StreamPart *parts, int nparts, int allow_trailing,
                                  lc_Err *err)
{
  lc_ByteStream *s = NULL;
  if (nparts <= 0) {
    lc_fail(err, LC_E_USAGE, "no data files");
    return NULL;
  }
  for (int i = 0; i < nparts; i++) {
    const lc_StreamPart *p = &parts[i];
    int64_t size = lc_file_size(p->path);
    if (size < 0) {
      lc_fail(err, LC_E_IO, "%s: data file missing or unreadable: %s", p->path, strerror(errno));
      return NULL;
    }
    if (p->encoding != LC_ENC_RAW) continue;
    uint64_t need = p->file_offset + p->bytes;
    if ((uint64_t)size < need) {
      lc_fail(err, LC_E_TRUNCATED, "%s: truncated: holds %lld bytes, %llu expected",
              p->path, (long long)size, (unsigned long long)need);
      return NULL;
    }
    if ((uint64_t)size > need && !allow_trailing) {
      lc_fail(err, LC_E_FORMAT, "%s: holds %lld bytes, %llu expected",
              p->path, (long long)size, (unsigned long long)need);
      return NULL;
    }
  }
  s = calloc(1, sizeof *s);
  if (!s) goto nomem;
  s->parts = malloc(sizeof *parts * (size_t)nparts);
  s->in = malloc(INPUT_CHUNK);
  if (!s->parts || !s->in) goto nomem;
  memcpy(s->parts, parts, sizeof *parts * (size_t)nparts);
  s->nparts = nparts;
  if (open_part(s, 0, err) != LC_OK) goto fail;
  return s;
nomem:
  lc_fail(err, LC_E_NOMEM, "out of memory opening %s", parts[0].path);
fail:
  lc_bytestream_close(s);
  return NULL;
}

int lc_bytestream_read(lc_ByteStream *s, void *dst, size_t n, lc_Err *err)
{
  unsigned char *out = dst;
  while (n > 0) {
    if (s->remaining == 0) {
      int rc = check_part_end(s, err);
      if (rc != LC_OK) return rc;
      if (s->current + 1 >= s->nparts)
        return lc_fail(err, LC_E_USAGE, "%s: read past the end of the data", s->parts[s->current].path);
      close_part(s);
      rc = open_part(s, s->current + 1, err);
      if (rc != LC_OK) return rc;
    }
    size_t want = n < s->remaining ? n : (size_t)s->remaining;
    const char *path = s->parts[s->current].path;
    int64_t got;
    if (s->parts[s->current].encoding == LC_ENC_RAW) {
      got = (int64_t)fread(out, 1, want, s->file);
      if (ferror(s->file)) return lc_fail(err, LC_E_IO, "%s: read failed: %s", path, strerror(errno));
    } else {
      got = inflate_some(s, out, want, err);
      if (got < 0) return err ? err->code : LC_E_CORRUPT;
    }
    if ((size_t)got < want)
      return lc_fail(err, LC_E_TRUNCATED, "%s: truncated: data ends %llu bytes early", path,
                     (unsigned long long)(s->remaining - (uint64_t)got));
    out += got;
    n -= (size_t)got;
    s->remaining -= (uint64_t)got;
  }
  if (s->remaining == 0 && s->current + 1 == s->nparts) return check_part_end(s, err);
  return LC_OK;
}

int lc_bytestream_rewind(lc_ByteStream *s, lc_Err *err)
{
  close_part(s);
  return open_part(s, 0, err);
}

void lc_bytestream_close(lc_ByteStream *s)
{
  if (!s) return;
  close_part(s);
  free(s->parts);
  free(s->in);
  free(s);
}
