/* libFuzzer target: ivr-convert's cv_read() on a file named input.vti:
 * VTK XML image data in any encoding (read_vti.c). */
#include "fuzz_convert.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    fuzz_convert_read("input.vti", data, size, NULL);
    return 0;
}
