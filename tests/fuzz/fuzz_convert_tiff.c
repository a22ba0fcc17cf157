/* libFuzzer target: ivr-convert's cv_read() on a file named input.tif:
 * TIFF stacks (read_tiff.c, tiff_spacing.c) through libtiff, which is not
 * instrumented; what is fuzzed is our handling of what it decodes (page
 * layouts, strips and tiles, the sizes against the file, the metadata). */
#include "fuzz_convert.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    fuzz_convert_read("input.tif", data, size, NULL);
    return 0;
}
