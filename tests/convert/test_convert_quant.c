/* Window and quantisation arithmetic, the percentile window, and which
 * conversion each source/output type pair gets. */
#include "cv_test_util.h"

#include <math.h>

#include "cv_quant.h"

static void test_window_value(void **state) {
    (void)state;
    assert_true(cv_window_value(10, 10, 20, 255) == 0);
    assert_true(cv_window_value(20, 10, 20, 255) == 255);
    assert_true(cv_window_value(15, 10, 20, 255) == 128); /* 127.5 rounds up */
    assert_true(cv_window_value(14.9f, 10, 20, 255) == 125);
    assert_true(cv_window_value(-5, 10, 20, 255) == 0); /* clamped */
    assert_true(cv_window_value(99, 10, 20, 255) == 255);
    assert_true(cv_window_value(NAN, 10, 20, 255) == 0);
    assert_true(cv_window_value(15, 10, 20, 65535) == 32768);
    assert_float_equal(cv_window_value(12.5f, 10, 20, 0), 0.25, 1e-7); /* float: 0..1 */
}

static void test_percentiles(void **state) {
    (void)state;
    enum { N = 1000 };
    float v[N + 2];
    for (int i = 0; i < N; i++)
        v[i] = (float)((i * 389) % N); /* 0..999, shuffled */
    v[N] = NAN;
    v[N + 1] = INFINITY;
    double lo, hi;
    assert_int_equal(cv_percentiles(v, N + 2, 0.5, 99.5, &lo, &hi, NULL), 0);
    assert_float_equal(lo, 4.995, 1e-9); /* numpy: position p/100 * (n-1) */
    assert_float_equal(hi, 994.005, 1e-9);
    assert_int_equal(cv_percentiles(v, N, 0, 100, &lo, &hi, NULL), 0);
    assert_float_equal(lo, 0, 0);
    assert_float_equal(hi, 999, 0);
    float none[2] = {NAN, NAN};
    ivr_err err = {0};
    assert_int_equal(cv_percentiles(none, 2, 0.5, 99.5, &lo, &hi, &err), -1);
}

/* Mostly equal values (air) with a few others: quickselect stays right. */
static void test_percentiles_many_equal(void **state) {
    (void)state;
    enum { N = 20000 };
    static float v[N];
    for (int i = 0; i < N; i++)
        v[i] = i % 50 == 0 ? (float)(i / 50) : 0.0f;
    double lo, hi;
    assert_int_equal(cv_percentiles(v, N, 0.5, 99.5, &lo, &hi, NULL), 0);
    assert_float_equal(lo, 0, 0);
    /* 19601 zeros (i = 0 among them), then 1..399 in order. */
    double pos = 0.995 * (N - 1), k = floor(pos);
    double want = (k - 19600) + (pos - k);
    assert_float_equal(hi, want, 1e-9);
}

static void volume_of(cv_volume *vol, const float *values, int n, cv_type type) {
    int dims[3] = {n, 1, 1};
    cv_volume_init(vol);
    assert_int_equal(cv_volume_alloc(vol, dims, NULL), 0);
    memcpy(vol->data, values, (size_t)n * sizeof(float));
    vol->type = type;
}

static void test_convert_window_values(void **state) {
    (void)state;
    const float v[5] = {-100, 0, 50, 100, 1000};
    cv_volume vol;
    volume_of(&vol, v, 5, CV_INT16);
    cv_window win = {CV_WINDOW_VALUES, 0, 100};
    double applied[2];
    assert_int_equal(cv_convert(&vol, CV_UINT8, &win, applied, NULL), 0);
    assert_int_equal(vol.type, CV_UINT8);
    const float want[5] = {0, 0, 128, 255, 255};
    for (int i = 0; i < 5; i++)
        assert_true(vol.data[i] == want[i]);
    cv_volume_free(&vol);
}

/* uint16 to uint8 without a window: the 0.5 % / 99.5 % percentiles. */
static void test_convert_default_percentiles(void **state) {
    (void)state;
    enum { N = 1001 };
    float v[N];
    for (int i = 0; i < N; i++)
        v[i] = (float)(i * 10); /* 0..10000 */
    cv_volume vol;
    volume_of(&vol, v, N, CV_UINT16);
    cv_window win = {CV_WINDOW_DEFAULT, 0, 0};
    double applied[2];
    assert_int_equal(cv_convert(&vol, CV_UINT8, &win, applied, NULL), 0);
    assert_float_equal(applied[0], 50, 1e-6);
    assert_float_equal(applied[1], 9950, 1e-6);
    assert_true(vol.data[0] == 0 && vol.data[5] == 0 && vol.data[995] == 255);
    assert_true(vol.data[500] == 128); /* 5000: (5000-50)/9900*255 = 127.5 */
    cv_volume_free(&vol);
}

/* A type that fits is copied unchanged; unit-range data scales to the type. */
static void test_convert_fits_and_unit_range(void **state) {
    (void)state;
    const float bytes[3] = {0, 17, 255};
    cv_volume vol;
    volume_of(&vol, bytes, 3, CV_UINT8);
    cv_window win = {CV_WINDOW_DEFAULT, 0, 0};
    double applied[2];
    assert_int_equal(cv_convert(&vol, CV_UINT16, &win, applied, NULL), 0);
    assert_true(applied[0] >= applied[1]);
    assert_true(vol.data[1] == 17 && vol.data[2] == 255);
    cv_volume_free(&vol);

    const float unit[3] = {0, 0.5f, 1};
    volume_of(&vol, unit, 3, CV_UINT8);
    vol.unit_range = 1;
    assert_int_equal(cv_convert(&vol, CV_UINT8, &win, applied, NULL), 0);
    assert_true(vol.data[0] == 0 && vol.data[1] == 128 && vol.data[2] == 255);
    cv_volume_free(&vol);

    volume_of(&vol, unit, 3, CV_UINT8);
    vol.unit_range = 1;
    assert_int_equal(cv_convert(&vol, CV_FLOAT, &win, applied, NULL), 0);
    assert_true(vol.data[1] == 0.5f); /* float keeps the generator's values */
    cv_volume_free(&vol);
}

static void test_convert_float_window_and_refusals(void **state) {
    (void)state;
    const float v[3] = {-1, 1, 3};
    cv_volume vol;
    volume_of(&vol, v, 3, CV_FLOAT);
    cv_window win = {CV_WINDOW_VALUES, -1, 3};
    double applied[2];
    assert_int_equal(cv_convert(&vol, CV_FLOAT, &win, applied, NULL), 0);
    assert_true(vol.data[0] == 0 && vol.data[1] == 0.5f && vol.data[2] == 1);
    cv_volume_free(&vol);

    volume_of(&vol, v, 3, CV_FLOAT);
    ivr_err err = {0};
    assert_int_equal(cv_convert(&vol, CV_INT16, &win, applied, &err), -1);
    assert_int_equal(cv_convert(&vol, CV_DOUBLE, &win, applied, &err), -1);
    assert_non_null(strstr(err.msg, "cannot write type double"));
    cv_volume_free(&vol);
}

/* A constant volume has no spread to window: no crash, a defined result. */
static void test_convert_constant(void **state) {
    (void)state;
    const float v[4] = {7.25f, 7.25f, 7.25f, 7.25f};
    cv_volume vol;
    volume_of(&vol, v, 4, CV_FLOAT);
    cv_window win = {CV_WINDOW_DEFAULT, 0, 0};
    double applied[2];
    assert_int_equal(cv_convert(&vol, CV_UINT8, &win, applied, NULL), 0);
    assert_true(vol.data[0] == 7);
    cv_volume_free(&vol);
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_window_value),
        cmocka_unit_test(test_percentiles),
        cmocka_unit_test(test_percentiles_many_equal),
        cmocka_unit_test(test_convert_window_values),
        cmocka_unit_test(test_convert_default_percentiles),
        cmocka_unit_test(test_convert_fits_and_unit_range),
        cmocka_unit_test(test_convert_float_window_and_refusals),
        cmocka_unit_test(test_convert_constant),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
