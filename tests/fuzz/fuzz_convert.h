/* Shared by the converter's libFuzzer targets (fuzz_convert_*.c): writes the
 * input as a file whose name has the format's extension and reads it with
 * cv_read() (tools/convert/read.c), the converter's entry point, which picks
 * the reader from the file's first bytes, then its name. A read either fails
 * with a message and no data, or gives a volume whose data and geometry
 * are usable and which cv_orient makes axis-aligned or refuses. */
#ifndef IVR_FUZZ_CONVERT_H
#define IVR_FUZZ_CONVERT_H

#include <math.h>

#include "cv_orient.h"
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
    for (int a = 0; a < 3; a++) {
        FUZZ_CHECK(vol.dims[a] >= 1);
        FUZZ_CHECK(vol.spacing[a] > 0 && isfinite(vol.spacing[a]));
        FUZZ_CHECK(isfinite(vol.origin[a]));
    }
    /* Orientation either fails with a message or leaves an axis-aligned
     * volume (nearest: no resampling, whose size the input decides). */
    rc = cv_orient(&vol, CV_OBLIQUE_NEAREST, &err);
    if (rc != 0) {
        fuzz_check_failure(rc, &err);
        cv_volume_free(&vol);
        return;
    }
    FUZZ_CHECK(cv_volume_aligned(&vol));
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
