/* libFuzzer target: host/input/nrrd_header.c volume_read_header() on the input
 * written as a file, then, when the header is accepted, volume_read_box()
 * on small boxes at both corners of the volume and on one box that sticks
 * out (which must be refused). */
#include "fuzz_common.h"
#include "input/volume.h"

/* At most this many voxels per axis are read: keeps every run fast. */
#define FUZZ_BOX_EDGE 4

static void fuzz_read_corner(const ivr_volume_info *info, int far) {
    ivr_box3i box;
    for (int a = 0; a < 3; a++) {
        int n = info->dims[a] < FUZZ_BOX_EDGE ? info->dims[a] : FUZZ_BOX_EDGE;
        box.lo[a] = far ? info->dims[a] - n : 0;
        box.hi[a] = box.lo[a] + n;
    }
    /* 16 bytes per voxel covers every memory type. */
    static unsigned char dst[FUZZ_BOX_EDGE * FUZZ_BOX_EDGE * FUZZ_BOX_EDGE * 16];
    ivr_err err = {.msg = ""};
    int rc = volume_read_box(info, &box, dst, &err);
    if (rc != 0) {
        fuzz_check_failure(rc, &err);
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    const char *path = fuzz_write_file(0, "input.nrrd", data, size);
    ivr_volume_info info;
    ivr_err err = {.msg = ""};
    int rc = volume_read_header(path, &info, &err);
    if (rc != 0) {
        fuzz_check_failure(rc, &err);
        return 0;
    }
    for (int a = 0; a < 3; a++) {
        FUZZ_CHECK(info.dims[a] >= 1);
        FUZZ_CHECK(info.spacing[a] > 0 && info.spacing[a] < 1.0 / 0.0);
        FUZZ_CHECK(info.origin[a] == info.origin[a]); /* not NaN */
    }
    FUZZ_CHECK(info.data_offset >= 0);
    FUZZ_CHECK(voxel_type_size(info.type) > 0);
    fuzz_read_corner(&info, 0);
    fuzz_read_corner(&info, 1);
    ivr_box3i outside = {{0, 0, 0}, {info.dims[0] + (info.dims[0] < 0x7fffffff), 1, 1}};
    if (outside.hi[0] > info.dims[0]) {
        FUZZ_CHECK(volume_read_box(&info, &outside, NULL, &err) == -1);
    }
    return 0;
}
