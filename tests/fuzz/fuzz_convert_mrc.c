/* libFuzzer target: ivr-convert's cv_read() on a file named input.mrc:
 * MRC/CCP4 maps (read_mrc.c). */
#include "fuzz_convert.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    fuzz_convert_read("input.mrc", data, size, NULL);
    return 0;
}
