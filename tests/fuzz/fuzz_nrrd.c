/* NRRD headers through lodcast's NRRD reader (teem's parser behind lodcast's
   guards), attached and detached: the input is written as f.nrrd (header and
   data in one file) and as f.nhdr, whose data file f.raw holds the bytes after
   the header's blank line, so a seed `data file: f.raw` reaches the detached
   path with the fuzzer's data (and so does f.1, for `data file: f.%d 1 1 1 3`).
   Each is opened, read whole and prepped. */
#include "fuzz_common.h"

/* The bytes after the header's first blank line, or none. */
static size_t data_start(const uint8_t *data, size_t size)
{
  for (size_t i = 0; i + 1 < size; i++)
    if (data[i] == '\n' && data[i + 1] == '\n') return i + 2;
  return size;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
  size_t head = data_start(data, size);
  fuzz_write(1, "f.raw", data + head, size - head);
  fuzz_write(1, "f.1", data + head, size - head);
  fuzz_source(fuzz_write(0, "f.nrrd", data, size), NULL);
  fuzz_source(fuzz_write(0, "f.nhdr", data, size), NULL);
  return 0;
}
