/* libFuzzer target: ivr-convert's cv_read() on a file named input.nii:
 * NIfTI-1/NIfTI-2 (read_nifti.c, nifticlib). */
#include "fuzz_convert.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    fuzz_convert_read("input.nii", data, size, NULL);
    return 0;
}
