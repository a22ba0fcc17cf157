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

/* ---- the auto transfer function's marks (range_marks_of) ---- */

static void assert_marks(const range_marks *m, const double want[RANGE_MARKS]) {
    for (int k = 0; k < RANGE_MARKS; k++)
        if (fabs(m->at[k] - want[k]) > 1e-12)
            fail_msg("mark %d: %.17g, expected %.17g", k, m->at[k], want[k]);
}

/* An MRI-like histogram: a spike of background at 0, empty bins, then the
 * foreground, 10 in each of bins 10..19. The valley is bin 7 (the smoothed
 * count rises at 8), so bins 0..7 are left out and the marks are the
 * foreground's 5/25/50/75/95 % with values spread evenly within bins. */
static void test_marks_low_background(void **state) {
    (void)state;
    double h[20] = {1000};
    for (int b = 10; b < 20; b++)
        h[b] = 10;
    range_marks m;
    range_marks_of(h, 20, 0, 1, &m);
    assert_int_equal(m.background, RANGE_BG_LOW);
    assert_true(m.edge == 8);
    assert_true(fabs(m.foreground - 100.0 / 1100) < 1e-15);
    assert_marks(&m, (double[]){10.5, 12.5, 15, 17.5, 19.5});
    /* Without the background, the marks would sit in it. */
    range_marks_of(h + 10, 10, 10, 1, &m);
    assert_int_equal(m.background, RANGE_BG_NONE);
    assert_marks(&m, (double[]){10.5, 12.5, 15, 17.5, 19.5});
}

/* Mirrored: the background at the top (a bright-field image) is left out
 * above its valley, bin 12. */
static void test_marks_high_background(void **state) {
    (void)state;
    double h[20] = {0};
    for (int b = 0; b < 10; b++)
        h[b] = 10;
    h[19] = 1000;
    range_marks m;
    range_marks_of(h, 20, 0, 1, &m);
    assert_int_equal(m.background, RANGE_BG_HIGH);
    assert_true(m.edge == 12);
    assert_marks(&m, (double[]){0.5, 2.5, 5, 7.5, 9.5});
}

/* A CT-like histogram: five voxels below the air peak (bins 1..3), soft
 * tissue in 10..14 and bone at 18. The air peak's low side reaches the end
 * (no valley) and holds 5 values beyond it, fewer than half the 550 above:
 * air is the background, up to its valley at bin 7. With base -0.5 and
 * width 2 (as range_coarse_integer makes them) the marks scale alike. */
static void test_marks_ct(void **state) {
    (void)state;
    double h[19] = {5, 300, 1000, 300};
    for (int b = 10; b < 15; b++)
        h[b] = 100;
    h[18] = 50;
    range_marks m;
    range_marks_of(h, 19, 0, 1, &m);
    assert_int_equal(m.background, RANGE_BG_LOW);
    assert_true(m.edge == 8);
    const double want[RANGE_MARKS] = {10.275, 11.375, 12.75, 14.125, 18.45};
    assert_marks(&m, want);
    range_marks_of(h, 19, -0.5, 2, &m);
    double scaled[RANGE_MARKS];
    for (int k = 0; k < RANGE_MARKS; k++)
        scaled[k] = -0.5 + 2 * want[k];
    assert_marks(&m, scaled);
    assert_true(m.edge == 15.5);
}

/* One peak with no valley on either side (a simulation field): nothing is
 * background; a peak in the middle with as much on both sides neither. */
static void test_marks_no_background(void **state) {
    (void)state;
    double h[21] = {0};
    for (int b = 1; b < 20; b++)
        h[b] = 10 - abs(b - 10);
    range_marks m;
    range_marks_of(h, 21, 0, 1, &m);
    assert_int_equal(m.background, RANGE_BG_NONE);
    assert_true(m.foreground == 1);
    assert_true(fabs(m.at[2] - 10.5) < 1e-12);
    double two[30] = {0};
    two[2] = two[27] = 100, two[14] = 300;
    range_marks_of(two, 30, 0, 1, &m);
    assert_int_equal(m.background, RANGE_BG_NONE);
    /* Nothing counted: the marks divide the bins' span evenly. */
    double none[8] = {0};
    range_marks_of(none, 8, 0, 1, &m);
    assert_int_equal(m.background, RANGE_BG_NONE);
    assert_marks(&m, (double[]){0, 2, 4, 6, 8});
}

/* Per-value bins into whole-value coarse bins over lo..hi; values beyond
 * lo..hi go to the end bins. */
static void test_coarse_integer(void **state) {
    (void)state;
    static uint64_t bins[2048];
    bins[0] = 3, bins[7] = 4, bins[8] = 5, bins[2047] = 6; /* -1024, -1017, -1016, 1023 */
    static double coarse[RANGE_COARSE_BINS];
    double base, width;
    int n = range_coarse_integer(bins, 2048, -1024, -1024, 1023, coarse, &base, &width);
    assert_int_equal(n, 256);
    assert_true(base == -1024.5 && width == 8);
    assert_true(coarse[0] == 7 && coarse[1] == 5 && coarse[255] == 6);
    n = range_coarse_integer(bins, 2048, -1024, -1000, -990, coarse, &base, &width);
    assert_int_equal(n, 11);
    assert_true(base == -1000.5 && width == 1);
    assert_true(coarse[0] == 12 && coarse[10] == 6); /* below and above the range */
}

/* Keyed float bins spread over lo..hi keep their counts; exact zeros stay
 * in the bin holding 0. */
static void test_coarse_keyed(void **state) {
    (void)state;
    static uint64_t bins[RANGE_FLOAT_BINS];
    bins[range_key(0.0f) >> 16] = 1000;
    bins[range_key(50.0f) >> 16] = 10;
    bins[range_key(99.0f) >> 16] = 20;
    static double coarse[RANGE_COARSE_BINS];
    double base, width, total = 0;
    int n = range_coarse_keyed(bins, -28, 100, coarse, &base, &width);
    assert_int_equal(n, RANGE_COARSE_BINS);
    assert_true(base == -28 && width == 0.5);
    for (int b = 0; b < n; b++)
        total += coarse[b];
    assert_true(fabs(total - 1030) < 1e-9);
    assert_true(coarse[56] == 1000); /* 0 is at (0 + 28) / 0.5 */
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
        cmocka_unit_test(test_marks_low_background),
        cmocka_unit_test(test_marks_high_background),
        cmocka_unit_test(test_marks_ct),
        cmocka_unit_test(test_marks_no_background),
        cmocka_unit_test(test_coarse_integer),
        cmocka_unit_test(test_coarse_keyed),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
