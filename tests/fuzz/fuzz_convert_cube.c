/* libFuzzer target: ivr-convert's cv_read() on a file named input.cube:
 * Gaussian cube files (read_cube.c). */
#include "fuzz_convert.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    fuzz_convert_read("input.cube", data, size, NULL);
    return 0;
}
