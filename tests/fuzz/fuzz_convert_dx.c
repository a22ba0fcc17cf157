/* libFuzzer target: ivr-convert's cv_read() on a file named input.dx:
 * OpenDX grids (read_dx.c). */
#include "fuzz_convert.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    fuzz_convert_read("input.dx", data, size, NULL);
    return 0;
}
