/* libFuzzer target: ivr-convert's cv_read() on a file named input.mha:
 * MetaImage .mha, data LOCAL or in a named file (read_meta.c). */
#include "fuzz_convert.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    fuzz_convert_read("input.mha", data, size, NULL);
    return 0;
}
