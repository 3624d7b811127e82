/* NIfTI-1 files (the 348-byte header, extensions and data in one .nii)
   through lodcast's NIfTI reader (niftiio behind lodcast's checks): opened,
   read whole and prepped. */
#include "fuzz_common.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
  fuzz_source(fuzz_write(0, "f.nii", data, size), NULL);
  return 0;
}
