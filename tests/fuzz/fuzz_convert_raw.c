/* libFuzzer target: ivr-convert's cv_read() on headerless raw data
 * (read_raw.c). The first 6 bytes are the parameters a user gives on the
 * command line (--dims as three bytes, 1 + b % 16 each; --type; --endian;
 * --skip, b - 8 so that negative skips are tried too); the rest is the file. */
#include "fuzz_convert.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    if (size < 6) {
        return 0;
    }
    cv_raw_params raw;
    for (int a = 0; a < 3; a++) {
        raw.dims[a] = 1 + data[a] % 16;
    }
    raw.type = (cv_type)(data[3] % CV_TYPE_COUNT);
    raw.big_endian = data[4] & 1;
    raw.skip = (long long)data[5] - 8;
    fuzz_convert_read("input.raw", data + 6, size - 6, &raw);
    return 0;
}
