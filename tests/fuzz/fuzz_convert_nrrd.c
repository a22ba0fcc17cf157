/* libFuzzer target: ivr-convert's cv_read() on a file named input.nrrd:
 * NRRD in any encoding Teem reads (read_nrrd.c). */
#include "fuzz_convert.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    fuzz_convert_read("input.nrrd", data, size, NULL);
    return 0;
}
