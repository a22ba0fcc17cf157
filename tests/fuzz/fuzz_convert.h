/* Shared by the converter's libFuzzer targets (fuzz_convert_*.c): writes the
 * input as a file whose name has the format's extension and reads it with
 * cv_read() (tools/convert/read.c), the converter's entry point, which picks
 * the reader from the file's first bytes, then its name. A read either fails
 * with a message and no data, or gives a volume whose data and frame are
 * usable. */
#ifndef IVR_FUZZ_CONVERT_H
#define IVR_FUZZ_CONVERT_H

#include "cv_read.h"
#include "fuzz_common.h"

static inline void fuzz_convert_read(const char *name, const uint8_t *data, size_t size,
                                     const cv_raw_params *raw) {
    const char *path = fuzz_write_file(0, name, data, size);
    cv_volume vol;
    ivr_err err = {.msg = ""};
    int rc = cv_read(path, raw, &vol, &err);
    if (rc != 0) {
        fuzz_check_failure(rc, &err);
        FUZZ_CHECK(vol.data == NULL);
        return;
    }
    FUZZ_CHECK(vol.data != NULL);
    int seen[3] = {0, 0, 0};
    for (int a = 0; a < 3; a++) {
        FUZZ_CHECK(vol.dims[a] >= 1);
        FUZZ_CHECK(vol.axis_world[a] >= 0 && vol.axis_world[a] < 3);
        seen[vol.axis_world[a]]++;
    }
    FUZZ_CHECK(seen[0] == 1 && seen[1] == 1 && seen[2] == 1);
    FUZZ_CHECK((unsigned)vol.type < CV_TYPE_COUNT);
    size_t n = cv_voxel_count(vol.dims, sizeof(float));
    FUZZ_CHECK(n > 0);
    /* Touch the first and last voxel: the buffer holds all of them. */
    volatile float first = vol.data[0], last = vol.data[n - 1];
    (void)first;
    (void)last;
    cv_volume_free(&vol);
}

#endif
