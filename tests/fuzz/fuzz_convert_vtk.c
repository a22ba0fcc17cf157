/* libFuzzer target: ivr-convert's cv_read() on a file named input.vtk:
 * VTK legacy STRUCTURED_POINTS (read_vtk.c). */
#include "fuzz_convert.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    fuzz_convert_read("input.vtk", data, size, NULL);
    return 0;
}
