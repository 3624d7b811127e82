/* MetaImage headers through lodcast's own parser: the input is written as
   f.mha (ElementDataFile = LOCAL: the data follows the header) and as f.mhd,
   whose data file f.raw holds the bytes after the ElementDataFile line, so a
   seed `ElementDataFile = f.raw` reaches the detached path with the fuzzer's
   data. Each is opened, read whole and prepped. */
#include "fuzz_common.h"

/* The bytes after the first line that starts with ElementDataFile (where
   LOCAL data begins), or none. */
static size_t data_start(const uint8_t *data, size_t size)
{
  static const char key[] = "ElementDataFile";
  for (size_t i = 0; i + sizeof key - 1 <= size; i++) {
    if ((i == 0 || data[i - 1] == '\n') && memcmp(data + i, key, sizeof key - 1) == 0) {
      const uint8_t *nl = memchr(data + i, '\n', size - i);
      return nl ? (size_t)(nl - data) + 1 : size;
    }
  }
  return size;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
  size_t head = data_start(data, size);
  fuzz_write(1, "f.raw", data + head, size - head);
  fuzz_source(fuzz_write(0, "f.mha", data, size), NULL);
  fuzz_source(fuzz_write(0, "f.mhd", data, size), NULL);
  return 0;
}
