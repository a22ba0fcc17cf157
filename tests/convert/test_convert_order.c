/* The streamed percentile window (cv_order.h) against cv_percentiles on the
 * whole array: exactly equal windows (==, not a tolerance) for random data
 * of many shapes (wide and narrow ranges, ties, NaN, infinities, -0 and
 * +0, one or two values, most values equal so that the full range is the
 * fallback), counted in slabs of every size and through counts of one
 * value (cv_order_count_n), as ivr-convert counts 16-bit codes. */
#include "cv_test_util.h"

#include <math.h>

#include "cv_order.h"
#include "cv_quant.h"

/* The window cv_convert chooses on the whole array. */
static void order_reference(const float *v, size_t n, double w[2]) {
    assert_int_equal(
        cv_percentiles(v, n, CV_AUTO_PERCENT_LO, CV_AUTO_PERCENT_HI, &w[0], &w[1], NULL), 0);
    if (w[0] >= w[1])
        assert_int_equal(cv_percentiles(v, n, 0, 100, &w[0], &w[1], NULL), 0);
}

/* The same through two passes over slabs of `slab` values. */
static void order_streamed(const float *v, size_t n, size_t slab, double w[2]) {
    cv_order o;
    assert_int_equal(cv_order_init(&o, CV_AUTO_PERCENT_LO, CV_AUTO_PERCENT_HI, NULL), 0);
    for (size_t i = 0; i < n; i += slab)
        cv_order_count(&o, v + i, n - i < slab ? n - i : slab);
    assert_int_equal(cv_order_plan(&o, NULL), 0);
    for (size_t i = 0; i < n; i += slab)
        cv_order_refine(&o, v + i, n - i < slab ? n - i : slab);
    cv_order_window(&o, w);
    cv_order_free(&o);
}

static unsigned order_rand(unsigned *s) {
    *s = *s * 1103515245u + 12345u;
    return (*s >> 8) & 0xffffffu;
}

/* Data of kind k: a wide float range, a narrow one (one coarse bin),
 * integers with ties, mostly one value, and specials mixed in. */
static float order_value(int kind, unsigned *s) {
    double u = order_rand(s) / 16777216.0;
    switch (kind) {
    case 0:
        return (float)((u - 0.3) * 1e6);
    case 1:
        return (float)(1.0 + u * 1e-4);
    case 2:
        return (float)(order_rand(s) % 17) - 8;
    case 3:
        return order_rand(s) % 50 == 0 ? (float)u : 2.0f;
    default: {
        unsigned r = order_rand(s) % 10;
        return r == 0 ? NAN : r == 1 ? INFINITY : r == 2 ? -0.0f : r == 3 ? 0.0f : (float)(u - 0.5);
    }
    }
}

static void test_order_equals_selection(void **state) {
    (void)state;
    static const size_t sizes[] = {1, 2, 3, 7, 200, 1001, 5000};
    static const size_t slabs[] = {1, 3, 64, 100000};
    unsigned seed = 12345;
    float *v = malloc(5000 * sizeof *v);
    assert_non_null(v);
    int cases = 0;
    for (int kind = 0; kind < 5; kind++)
        for (size_t a = 0; a < sizeof sizes / sizeof sizes[0]; a++) {
            size_t n = sizes[a];
            for (size_t i = 0; i < n; i++)
                v[i] = order_value(kind, &seed);
            v[0] = kind == 4 && n > 1 ? 0.25f : v[0]; /* at least one finite value */
            double want[2], got[2];
            order_reference(v, n, want);
            for (size_t b = 0; b < sizeof slabs / sizeof slabs[0]; b++) {
                order_streamed(v, n, slabs[b], got);
                if (got[0] != want[0] || got[1] != want[1])
                    fail_msg("kind %d, n %zu, slab %zu: %.9g..%.9g, selection %.9g..%.9g", kind, n,
                             slabs[b], got[0], got[1], want[0], want[1]);
                cases++;
            }
        }
    assert_int_equal(cases, 5 * 7 * 4);
    free(v);
}

/* Counts of codes (cv_order_count_n) give the window of the values. */
static void test_order_counts(void **state) {
    (void)state;
    enum { CODES = 300 };
    static unsigned long long counts[CODES];
    unsigned seed = 99;
    size_t n = 0;
    for (int c = 0; c < CODES; c++)
        n += counts[c] = order_rand(&seed) % 40;
    float *v = malloc(n * sizeof *v);
    assert_non_null(v);
    size_t k = 0;
    for (int c = 0; c < CODES; c++)
        for (unsigned long long i = 0; i < counts[c]; i++)
            v[k++] = (float)(c - 100);
    double want[2], got[2];
    order_reference(v, n, want);
    cv_order o;
    assert_int_equal(cv_order_init(&o, CV_AUTO_PERCENT_LO, CV_AUTO_PERCENT_HI, NULL), 0);
    for (int c = 0; c < CODES; c++)
        cv_order_count_n(&o, (float)(c - 100), counts[c]);
    cv_order_count_n(&o, NAN, 1000); /* missing: left out */
    assert_int_equal(cv_order_plan(&o, NULL), 0);
    for (int c = 0; c < CODES; c++)
        cv_order_refine_n(&o, (float)(c - 100), counts[c]);
    cv_order_window(&o, got);
    cv_order_free(&o);
    assert_true(got[0] == want[0] && got[1] == want[1]);
    free(v);
}

static void test_order_no_finite_value(void **state) {
    (void)state;
    float v[3] = {NAN, INFINITY, -INFINITY};
    cv_order o;
    ivr_err err = {0};
    assert_int_equal(cv_order_init(&o, CV_AUTO_PERCENT_LO, CV_AUTO_PERCENT_HI, NULL), 0);
    cv_order_count(&o, v, 3);
    assert_int_equal(cv_order_plan(&o, &err), -1);
    assert_non_null(strstr(err.msg, "no finite values"));
    cv_order_free(&o);
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_order_equals_selection),
        cmocka_unit_test(test_order_counts),
        cmocka_unit_test(test_order_no_finite_value),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
