/* Crop, permute, flip and resample move voxels and geometry as documented;
 * the resampler reproduces a linear ramp exactly (to float rounding). */
#include "cv_test_util.h"

#include <math.h>

#include "cv_ops.h"

static const int DIMS[3] = {5, 4, 3};

/* The test volume with spacing (0.5, 2, 3) and origin (10, 20, 30). */
static void make_volume(cv_volume *vol) {
    cv_volume_init(vol);
    assert_int_equal(cv_volume_alloc(vol, DIMS, NULL), 0);
    size_t i = 0;
    for (int z = 0; z < DIMS[2]; z++)
        for (int y = 0; y < DIMS[1]; y++)
            for (int x = 0; x < DIMS[0]; x++)
                vol->data[i++] = (float)cvt_value(x, y, z);
    const double s[3] = {0.5, 2, 3}, o[3] = {10, 20, 30};
    memcpy(vol->spacing, s, sizeof s);
    memcpy(vol->origin, o, sizeof o);
}

static float at(const cv_volume *vol, int x, int y, int z) {
    return vol->data[x + (size_t)vol->dims[0] * (y + (size_t)vol->dims[1] * z)];
}

static void test_crop(void **state) {
    (void)state;
    cv_volume vol;
    make_volume(&vol);
    const int box[6] = {1, 1, 0, 4, 3, 2};
    assert_int_equal(cv_crop(&vol, box, NULL), 0);
    assert_int_equal(vol.dims[0], 3);
    assert_int_equal(vol.dims[1], 2);
    assert_int_equal(vol.dims[2], 2);
    for (int z = 0; z < 2; z++)
        for (int y = 0; y < 2; y++)
            for (int x = 0; x < 3; x++)
                assert_true(at(&vol, x, y, z) == cvt_value(x + 1, y + 1, z));
    /* The first kept voxel's centre: old origin + lo * spacing. */
    assert_float_equal(vol.origin[0], 10.5, 1e-12);
    assert_float_equal(vol.origin[1], 22, 1e-12);
    assert_float_equal(vol.origin[2], 30, 1e-12);
    assert_float_equal(vol.spacing[1], 2, 1e-12);
    cv_volume_free(&vol);
}

static void test_crop_refuses_bad_boxes(void **state) {
    (void)state;
    cv_volume vol;
    make_volume(&vol);
    ivr_err err = {0};
    const int outside[6] = {0, 0, 0, 6, 4, 3}, empty[6] = {2, 0, 0, 2, 4, 3};
    assert_int_equal(cv_crop(&vol, outside, &err), -1);
    assert_non_null(strstr(err.msg, "crop x range [0,6)"));
    assert_int_equal(cv_crop(&vol, empty, &err), -1);
    assert_int_equal(vol.dims[0], 5); /* unchanged */
    cv_volume_free(&vol);
}

static void test_permute(void **state) {
    (void)state;
    cv_volume vol;
    make_volume(&vol);
    const int perm[3] = {2, 0, 1}; /* new x = old z, new y = old x, new z = old y */
    assert_int_equal(cv_permute(&vol, perm, NULL), 0);
    assert_int_equal(vol.dims[0], 3);
    assert_int_equal(vol.dims[1], 5);
    assert_int_equal(vol.dims[2], 4);
    for (int z = 0; z < 4; z++)
        for (int y = 0; y < 5; y++)
            for (int x = 0; x < 3; x++)
                assert_true(at(&vol, x, y, z) == cvt_value(y, z, x));
    assert_float_equal(vol.spacing[0], 3, 1e-12);
    assert_float_equal(vol.spacing[1], 0.5, 1e-12);
    assert_float_equal(vol.spacing[2], 2, 1e-12);
    assert_float_equal(vol.origin[0], 30, 1e-12);
    assert_float_equal(vol.origin[1], 10, 1e-12);
    assert_float_equal(vol.origin[2], 20, 1e-12);
    ivr_err err = {0};
    const int bad[3] = {0, 0, 1};
    assert_int_equal(cv_permute(&vol, bad, &err), -1);
    assert_non_null(strstr(err.msg, "not a permutation"));
    cv_volume_free(&vol);
}

static void test_flip(void **state) {
    (void)state;
    cv_volume vol;
    make_volume(&vol);
    cv_flip(&vol, 0);
    cv_flip(&vol, 2);
    for (int z = 0; z < 3; z++)
        for (int y = 0; y < 4; y++)
            for (int x = 0; x < 5; x++)
                assert_true(at(&vol, x, y, z) == cvt_value(4 - x, y, 2 - z));
    /* A mirror in place: the box, hence origin and spacing, stays. */
    assert_float_equal(vol.origin[0], 10, 1e-12);
    assert_float_equal(vol.spacing[0], 0.5, 1e-12);
    cv_flip(&vol, 1);
    cv_flip(&vol, 1);
    cv_flip(&vol, 0);
    cv_flip(&vol, 2);
    cvt_check_values(&vol, DIMS);
    cv_volume_free(&vol);
}

/* Resampling a ramp f = 2x + 3y - z + 1 gives the ramp at the new centres. */
static void check_ramp_resample(const int to[3]) {
    cv_volume vol;
    int from[3] = {5, 4, 3};
    cvt_ramp(&vol, from, 2, 3, -1, 1);
    const double s[3] = {1, 2, 3};
    memcpy(vol.spacing, s, sizeof s);
    vol.origin[0] = -4;
    assert_int_equal(cv_resample(&vol, to, NULL), 0);
    for (int a = 0; a < 3; a++) {
        assert_int_equal(vol.dims[a], to[a]);
        /* First and last voxel centres stay where they were. */
        assert_float_equal(vol.spacing[a] * (to[a] - 1), s[a] * (from[a] - 1), 1e-12);
    }
    assert_float_equal(vol.origin[0], -4, 1e-12);
    for (int z = 0; z < to[2]; z++)
        for (int y = 0; y < to[1]; y++)
            for (int x = 0; x < to[0]; x++) {
                double u = x * 4.0 / (to[0] - 1), v = y * 3.0 / (to[1] - 1),
                       w = z * 2.0 / (to[2] - 1);
                double want = 2 * u + 3 * v - w + 1;
                assert_float_equal(at(&vol, x, y, z), want, 1e-5 * (1 + fabs(want)));
            }
    cv_volume_free(&vol);
}

static void test_resample_ramp_exact(void **state) {
    (void)state;
    const int up[3] = {17, 10, 9}, down[3] = {3, 2, 2}, odd[3] = {8, 4, 7};
    check_ramp_resample(up);
    check_ramp_resample(down);
    check_ramp_resample(odd);
}

static void test_resample_same_size_is_identity(void **state) {
    (void)state;
    cv_volume vol;
    make_volume(&vol);
    assert_int_equal(cv_resample(&vol, DIMS, NULL), 0);
    cvt_check_values(&vol, DIMS);
    ivr_err err = {0};
    const int zero[3] = {0, 4, 4};
    assert_int_equal(cv_resample(&vol, zero, &err), -1);
    cv_volume_free(&vol);
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_crop),
        cmocka_unit_test(test_crop_refuses_bad_boxes),
        cmocka_unit_test(test_permute),
        cmocka_unit_test(test_flip),
        cmocka_unit_test(test_resample_ramp_exact),
        cmocka_unit_test(test_resample_same_size_is_identity),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
