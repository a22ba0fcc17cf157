/* Unit tests for host/render/preintegrate.c (docs/design.md: Pre-integrated
 * classification): the table against a fine Riemann sum of the same
 * segment, a constant transfer function giving post-classification
 * exactly, a linear ramp within a stated tolerance, the diagonal, and the
 * node count and margin. Under a second. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include "render/preintegrate.h"

#include <math.h>
#include <stdlib.h>

#define assert_near(a, b, eps) near_at((a), (b), (eps), __LINE__)
static void near_at(double a, double b, double eps, int line) {
    if (!(fabs(a - b) <= eps))
        fail_msg("line %d: %.9g != %.9g (eps %g)", line, a, b, eps);
}

/* A render table of n entries over [lo, hi]: rgba(e) from f. */
static tf_table make_table(int n, float lo, float hi, void (*f)(double u, float rgba[4])) {
    tf_table t = {n, lo, hi, malloc(sizeof(float) * 4 * (size_t)n)};
    for (int e = 0; e < n; e++)
        f(e / (double)(n - 1), t.rgba + 4 * e);
    return t;
}

/* A sharp peak of opacity with a colour ramp across it (u in [0, 1]). */
static void peaked(double u, float c[4]) {
    double d = (u - 0.6) / 0.05;
    c[0] = (float)u, c[1] = (float)(1 - u), c[2] = 0.5f;
    c[3] = (float)(0.9 * exp(-d * d));
}

static void constant(double u, float c[4]) {
    (void)u;
    c[0] = 0.8f, c[1] = 0.3f, c[2] = 0.1f, c[3] = 0.37f;
}

/* Linear ramps: opacity rising under a constant colour (thin: a one-step
 * opacity below 0.05), and colour rising under a constant opacity. */
static void opacity_ramp(double u, float c[4]) {
    c[0] = 0.9f, c[1] = 0.5f, c[2] = 0.2f, c[3] = (float)(0.05 * u);
}

static void colour_ramp(double u, float c[4]) {
    c[0] = (float)u, c[1] = (float)(0.5 * u), c[2] = (float)(1 - u), c[3] = 0.2f;
}

/* The render table at x (entry units), linear between entries. */
static double table_at(const tf_table *t, double x, int c) {
    int e = (int)x < t->entries - 2 ? (int)x : t->entries - 2;
    double f = x - e;
    return t->rgba[4 * e + c] + f * (t->rgba[4 * (e + 1) + c] - t->rgba[4 * e + c]);
}

static double sigma_at(const tf_table *t, double x) {
    int e = (int)x < t->entries - 2 ? (int)x : t->entries - 2;
    double f = x - e, s0 = -log1p(-(double)t->rgba[4 * e + 3]);
    double s1 = -log1p(-(double)t->rgba[4 * (e + 1) + 3]);
    return s0 + f * (s1 - s0);
}

/* The segment from entry position xf to xb by a midpoint Riemann sum of m
 * parts: its opacity, its extinction-weighted colour (what the table
 * holds) and, in self[], the emission-absorption colour with attenuation
 * inside the segment, divided by the opacity. */
static void riemann(const tf_table *t, double xf, double xb, int m, double out[4], double self[3]) {
    double depth = 0, k[3] = {0, 0, 0}, e[3] = {0, 0, 0};
    for (int s = 0; s < m; s++) {
        double x = xf + (s + 0.5) / m * (xb - xf), sg = sigma_at(t, x) / m;
        for (int c = 0; c < 3; c++) {
            k[c] += sg * table_at(t, x, c);
            e[c] += exp(-depth - sg / 2) * sg * table_at(t, x, c);
        }
        depth += sg;
    }
    out[3] = 1 - exp(-depth);
    for (int c = 0; c < 3; c++) {
        out[c] = k[c] / depth;
        self[c] = e[c] / out[3];
    }
}

static void test_against_riemann(void **state) {
    (void)state;
    tf_table t = make_table(256, 0, 255, peaked);
    preint_table p;
    ivr_err err;
    assert_int_equal(preint_build(&t, preint_side(t.entries), &p, &err), 0);
    assert_int_equal(p.side, 256);
    /* Segments across, into, out of and beside the peak, both directions. */
    static const int pairs[][2] = {{100, 200}, {200, 100}, {150, 160}, {140, 150},
                                   {10, 250},  {153, 154}, {0, 255},   {170, 120}};
    double worst_self = 0;
    for (size_t q = 0; q < sizeof pairs / sizeof pairs[0]; q++) {
        int i = pairs[q][0], j = pairs[q][1];
        const float *node = p.rgba + 4 * ((size_t)i * p.side + j);
        double want[4], self[3];
        riemann(&t, i, j, 100000, want, self);
        /* Float storage and the sum's error: 2e-6 on opacity, 1e-5 on colour. */
        assert_near(node[3], want[3], 2e-6);
        for (int c = 0; c < 3; c++) {
            assert_near(node[c], want[c], 1e-5);
            worst_self = fmax(worst_self, fabs(node[c] - self[c]));
        }
    }
    /* The weighted mean leaves out attenuation inside the segment (the
     * standard approximation): within 0.05 of the full integral here. */
    assert_true(worst_self < 0.05);
    preint_free(&p);
    tf_table_free(&t);
}

static void test_constant_is_post(void **state) {
    (void)state;
    for (int n = 256; n <= 4096; n *= 16) {
        tf_table t = make_table(n, -3, 900, constant);
        preint_table p;
        ivr_err err;
        assert_int_equal(preint_build(&t, preint_side(n), &p, &err), 0);
        for (size_t node = 0; node < (size_t)p.side * p.side; node++)
            for (int c = 0; c < 4; c++)
                if (p.rgba[4 * node + c] != t.rgba[c])
                    fail_msg("n %d node %zu channel %d: %.9g != %.9g", n, node, c,
                             p.rgba[4 * node + c], t.rgba[c]);
        preint_free(&p);
        tf_table_free(&t);
    }
}

/* A linear ramp: the segment is post-classification at its mid value. An
 * opacity ramp to 2e-4 in opacity (sigma = -ln(1 - a) of a linear opacity
 * is not linear: over 0..0.05 the mean sigma is 0.05^2 / 6 above the
 * mid-value one, 1.1e-4 in opacity) and 1e-6 in colour; a colour ramp to 1e-6 in
 * both (a plain mean of a linear colour). */
static void check_ramp(void (*f)(double, float[4]), double eps_alpha) {
    tf_table t = make_table(256, 0, 255, f);
    preint_table p;
    ivr_err err;
    assert_int_equal(preint_build(&t, 256, &p, &err), 0);
    for (int i = 0; i < 256; i += 15)
        for (int j = 0; j < 256; j += 17) {
            const float *node = p.rgba + 4 * ((size_t)i * p.side + j);
            double mid = 0.5 * (i + j);
            assert_near(node[3], table_at(&t, mid, 3), eps_alpha);
            for (int c = 0; c < 3; c++)
                assert_near(node[c], table_at(&t, mid, c), 1e-6);
        }
    preint_free(&p);
    tf_table_free(&t);
}

static void test_ramp_is_post_at_midpoint(void **state) {
    (void)state;
    check_ramp(opacity_ramp, 2e-4);
    check_ramp(colour_ramp, 1e-6);
}

/* Node (i, i) is the render table's own value, also between entries. */
static void test_diagonal(void **state) {
    (void)state;
    tf_table t = make_table(4096, 0, 1, peaked);
    preint_table p;
    ivr_err err;
    assert_int_equal(preint_build(&t, preint_side(t.entries), &p, &err), 0);
    assert_int_equal(p.side, PREINT_MAX_SIDE);
    for (int i = 0; i < p.side; i += 7) {
        double x = i * (t.entries - 1) / (double)(p.side - 1);
        for (int c = 0; c < 4; c++)
            assert_near(p.rgba[4 * ((size_t)i * p.side + i) + c], table_at(&t, x, c), 1e-6);
    }
    preint_free(&p);
    tf_table_free(&t);
}

/* Transparent entries give transparent segments (what empty-space skipping
 * and missing values rely on), and the classification's margin covers a
 * node spacing. */
static void test_empty_and_margin(void **state) {
    (void)state;
    tf_table t = make_table(256, 0, 255, peaked);
    for (int e = 0; e < 100; e++)
        t.rgba[4 * e + 3] = 0.0f;
    preint_table p;
    ivr_err err;
    assert_int_equal(preint_build(&t, 256, &p, &err), 0);
    for (int i = 0; i < 100; i++)
        for (int j = 0; j < 100; j++)
            assert_true(p.rgba[4 * ((size_t)i * p.side + j) + 3] == 0.0f);
    assert_true(p.rgba[4 * (0 * (size_t)p.side + 150) + 3] > 0.0f);
    assert_int_equal(preint_margin(256, 256), 2);
    assert_int_equal(preint_margin(4096, 512), 10);
    preint_free(&p);
    assert_int_not_equal(preint_build(&t, 1, &p, &err), 0);
    assert_null(p.rgba); /* a refused build leaves nothing to free */
    tf_table_free(&t);
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_against_riemann),          cmocka_unit_test(test_constant_is_post),
        cmocka_unit_test(test_ramp_is_post_at_midpoint), cmocka_unit_test(test_diagonal),
        cmocka_unit_test(test_empty_and_margin),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
