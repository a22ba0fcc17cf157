/* The value range's pure parts (host/input/range.c): --range parsing, percentiles
 * of a histogram against the sorted-values definition ivr-convert uses, and
 * the choice of the range for each mode. The collective scan is tested
 * across N and i by tests/mpi/range.sh. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "input/range.h"

static void test_parse(void **state) {
    (void)state;
    range_request r;
    ivr_err err = {0};
    assert_int_equal(range_parse("auto", &r, &err), 0);
    assert_int_equal(r.mode, RANGE_AUTO);
    assert_int_equal(range_parse("full", &r, &err), 0);
    assert_int_equal(r.mode, RANGE_FULL);
    assert_int_equal(range_parse("-1.5,2e3", &r, &err), 0);
    assert_int_equal(r.mode, RANGE_FIXED);
    assert_true(r.lo == -1.5 && r.hi == 2000);
    const char *bad[] = {"", "1", "1,", ",1", "2,1", "3,3", "1,2,3", "a,b", "nan,1", "1,inf"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        assert_int_equal(range_parse(bad[i], &r, &err), -1);
        assert_non_null(strstr(err.msg, "--range"));
    }
}

static int cmp_double(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* ivr-convert's definition on sorted values. */
static double sorted_percentile(const double *v, size_t n, double p) {
    double pos = p / 100 * (double)(n - 1);
    size_t k = (size_t)floor(pos);
    return k + 1 >= n ? v[k] : v[k] + (pos - (double)k) * (v[k + 1] - v[k]);
}

/* One bin per integer value: the histogram's percentile is exact. */
static void test_percentile_exact_for_integers(void **state) {
    (void)state;
    enum { N = 1001, BINS = 300 };
    double v[N];
    uint64_t bins[BINS] = {0};
    unsigned seed = 7;
    for (int i = 0; i < N; i++) {
        seed = seed * 1103515245u + 12345u;
        int x = (int)((seed >> 16) % 200) + (i % 97 == 0 ? 99 : 0);
        v[i] = 50 + x, bins[x]++;
    }
    qsort(v, N, sizeof v[0], cmp_double);
    const double ps[] = {0, 0.5, 1, 25, 50, 73.3, 99.5, 100};
    for (size_t i = 0; i < sizeof ps / sizeof ps[0]; i++)
        assert_true(fabs(range_percentile(bins, BINS, 50, 1, 0, ps[i]) -
                         sorted_percentile(v, N, ps[i])) < 1e-9);
    uint64_t empty[4] = {0};
    assert_true(range_percentile(empty, 4, 3, 1, 0, 50) == 3);
}

static void test_choose(void **state) {
    (void)state;
    /* 1000 values 0..9 and one outlier at 100: AUTO leaves the outlier out. */
    uint64_t bins[101] = {0};
    for (int i = 0; i < 1000; i++)
        bins[i % 10]++;
    bins[100] = 1;
    range_result r = {.min = 0, .max = 100};
    range_request req = {.mode = RANGE_AUTO};
    range_choose(&req, bins, 101, 0, 1, 0, &r);
    assert_true(r.lo == 0 && r.hi == 9);
    req.mode = RANGE_FULL;
    range_choose(&req, bins, 101, 0, 1, 0, &r);
    assert_true(r.lo == 0 && r.hi == 100);
    req = (range_request){.mode = RANGE_FIXED, .lo = -4, .hi = 4};
    range_choose(&req, bins, 101, 0, 1, 0, &r);
    assert_true(r.lo == -4 && r.hi == 4);
    /* Almost every value equal: AUTO falls back to min..max. */
    uint64_t flat[11] = {0};
    flat[5] = 1000, flat[0] = 1, flat[10] = 1;
    r = (range_result){.min = 0, .max = 10};
    req.mode = RANGE_AUTO;
    range_choose(&req, flat, 11, 0, 1, 0, &r);
    assert_true(r.lo == 0 && r.hi == 10);
    /* A constant volume still gives hi > lo. */
    r = (range_result){.min = 7, .max = 7};
    req.mode = RANGE_FULL;
    range_choose(&req, NULL, 0, 0, 0, 0, &r);
    assert_true(r.lo == 7 && r.hi == 8);
}

/* Keys order floats as the floats order, and undo exactly. */
static void test_range_key(void **state) {
    (void)state;
    const float v[] = {-INFINITY, -3e38f, -2.56e33f, -1.0f,  -1e-40f, -0.0f,
                       0.0f,      1e-40f, 1.0f,      180.5f, 3e38f,   INFINITY};
    for (size_t i = 0; i < sizeof v / sizeof v[0]; i++) {
        assert_true(range_unkey(range_key(v[i])) == v[i]);
        if (i > 0)
            assert_true(range_key(v[i - 1]) < range_key(v[i]));
    }
}

/* Keyed percentiles are the exact order statistics, interpolated, even
 * when outliers stretch min..max by 30 orders of magnitude. */
static void test_range_keyed(void **state) {
    (void)state;
    enum { N = 1001 };
    float values[N];
    for (int i = 0; i < N; i++)
        values[i] = 180.0f + (float)i * 0.123f;
    values[3] = -2.56e33f, values[500] = 1e30f; /* outliers */
    uint64_t *bins = calloc(RANGE_FLOAT_BINS, sizeof *bins);
    uint64_t *all = calloc((size_t)RANGE_REFINE_BINS * RANGE_FLOAT_BINS, sizeof *all);
    assert_non_null(bins);
    assert_non_null(all);
    for (int i = 0; i < N; i++)
        bins[range_key(values[i]) >> 16]++;
    int targets[RANGE_REFINE_BINS];
    int n = range_refine_targets(bins, RANGE_FLOAT_BINS, targets);
    assert_true(n >= 1 && n <= RANGE_REFINE_BINS);
    uint64_t *sub[RANGE_REFINE_BINS];
    for (int t = 0; t < n; t++)
        sub[t] = all + (size_t)t * RANGE_FLOAT_BINS;
    for (int i = 0; i < N; i++)
        for (int t = 0; t < n; t++)
            if ((uint32_t)targets[t] == range_key(values[i]) >> 16)
                sub[t][range_key(values[i]) & 0xffff]++;
    /* Sorted: -2.56e33, then 180 + 0.123 i for the others, 1e30 last. Position
     * 0.005 * 1000 = 5: the 6th smallest, i = 5 (0,1,2,4,5 precede it after
     * the outlier). */
    double lo = range_percentile_keyed(bins, targets, sub, n, 0.5);
    assert_true(fabs(lo - (double)(180.0f + 5 * 0.123f)) < 1e-4);
    /* Position 995: i = 996 (one of 0..999 sits before it, 500 is gone). */
    double hi = range_percentile_keyed(bins, targets, sub, n, 99.5);
    assert_true(fabs(hi - (double)(180.0f + 996 * 0.123f)) < 1e-4);
    free(bins);
    free(all);
}

static void test_range_fill_parse(void **state) {
    (void)state;
    range_request r = {.mode = RANGE_FULL};
    assert_int_equal(range_parse_fill("-2.56e33", &r, NULL), 0);
    assert_true(r.has_fill && r.fill == -2.56e33 && r.mode == RANGE_FULL);
    assert_int_equal(range_parse("auto", &r, NULL), 0); /* keeps the fill */
    assert_true(r.has_fill && r.mode == RANGE_AUTO);
    assert_int_not_equal(range_parse_fill("nan", &r, NULL), 0);
    assert_int_not_equal(range_parse_fill("1e999", &r, NULL), 0);
    assert_int_not_equal(range_parse_fill("3x", &r, NULL), 0);
}

/* A range end is a fill value's when it is the extreme, held by many
 * voxels, and a sentinel-like number. */
static void test_range_fill_hint(void **state) {
    (void)state;
    range_request req = {.mode = RANGE_AUTO};
    range_result r = {.lo = -2.56e33, .hi = 302, .min = -2.56e33, .max = 1e6};
    r.at_min = 100, r.at_max = 1, r.counted = 1000;
    assert_true(range_looks_like_fill(&req, &r, 0));
    assert_false(range_looks_like_fill(&req, &r, 1)); /* hi is not the max */
    r.at_min = 4;                                     /* 0.4 %: too few */
    assert_false(range_looks_like_fill(&req, &r, 0));
    r.at_min = 100, r.lo = r.min = -1024; /* CT air: many, but no sentinel */
    assert_false(range_looks_like_fill(&req, &r, 0));
    r.lo = r.min = -9999;
    assert_true(range_looks_like_fill(&req, &r, 0));
    req.mode = RANGE_FULL;
    assert_false(range_looks_like_fill(&req, &r, 0));
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_parse),
        cmocka_unit_test(test_percentile_exact_for_integers),
        cmocka_unit_test(test_choose),
        cmocka_unit_test(test_range_key),
        cmocka_unit_test(test_range_keyed),
        cmocka_unit_test(test_range_fill_parse),
        cmocka_unit_test(test_range_fill_hint),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
