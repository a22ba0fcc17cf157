#include "cv_reorder.h"

int cv_reorder_is_identity(const int axis_of[3]) {
    return axis_of[0] == 0 && axis_of[1] == 1 && axis_of[2] == 2;
}

int cv_reorder_into(const float *src, const int file_dims[3], const int axis_of[3], cv_volume *vol,
                    ivr_err *err) {
    int dims[3];
    for (int j = 0; j < 3; j++)
        dims[axis_of[j]] = file_dims[j];
    if (cv_volume_alloc(vol, dims, err) != 0)
        return -1;
    /* Step in the output for one step along each file axis. */
    const size_t out_stride[3] = {1, (size_t)dims[0], (size_t)dims[0] * (size_t)dims[1]};
    const size_t step[3] = {out_stride[axis_of[0]], out_stride[axis_of[1]], out_stride[axis_of[2]]};
    size_t i = 0;
    for (int c = 0; c < file_dims[2]; c++)
        for (int b = 0; b < file_dims[1]; b++) {
            size_t row = (size_t)b * step[1] + (size_t)c * step[2];
            for (int a = 0; a < file_dims[0]; a++)
                vol->data[row + (size_t)a * step[0]] = src[i++];
        }
    return 0;
}
