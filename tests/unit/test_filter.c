/* The member-lattice filters' pure parts (host/plan/filter.c): names, the
 * extinction table, and the opacity filter's choice: it keeps the fit's
 * value where its transmittance is close to the window's, and where a thin
 * opaque structure would be lost it takes the value between the window's
 * extremes whose transmittance matches, rounded to the stored type. The
 * streamed passes are tested against a serial reference by
 * tests/mpi/load_check.c, the images by tests/mpi/filter.sh. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "plan/filter.h"

/* Clear up to 60, a ramp to opacity 0.9 at 255 (the plate test's shape). */
static void plate_tf(tf_function *tf) {
    memset(tf, 0, sizeof *tf);
    tf->count = 3;
    tf->points[0] = (tf_point){0, {0, 0, 0, 0}};
    tf->points[1] = (tf_point){60, {0, 0, 0, 0}};
    tf->points[2] = (tf_point){255, {1, 1, 1, 0.9}};
}

/* The opacity filter's spec for plate_tf over [lo, hi], `entries` entries,
 * L = 2. */
static void plate_spec(double lo, double hi, int entries, ivr_voxel_type type, filter_spec *f) {
    tf_function tf;
    ivr_err err = {0};
    plate_tf(&tf);
    assert_int_equal(filter_opacity_build(&tf, lo, hi, entries, 2, type, f, &err), 0);
}

static void test_names(void **state) {
    (void)state;
    assert_string_equal(filter_name(FILTER_NONE), "none");
    assert_string_equal(filter_name(FILTER_TENT), "tent");
    assert_string_equal(filter_name(FILTER_OPACITY), "opacity");
    assert_string_equal(filter_name(FILTER_LSQ), "lsq");
}

static void test_sigma(void **state) {
    (void)state;
    tf_function tf;
    filter_spec f;
    ivr_err err = {0};
    plate_tf(&tf);
    plate_spec(0, 255, 256, IVR_U8, &f);
    assert_true(filter_sigma(&f, 0) == 0.0f && filter_sigma(&f, 60) == 0.0f);
    assert_true(fabsf(filter_sigma(&f, 255) - (float)-log1p(-0.9)) < 1e-6f);
    assert_true(filter_sigma(&f, -5) == 0.0f);                   /* clamped below */
    assert_true(filter_sigma(&f, 300) == filter_sigma(&f, 255)); /* and above */
    assert_true(filter_sigma(&f, 200) > filter_sigma(&f, 150));  /* rising ramp */
    filter_free(&f);
    assert_int_equal(filter_opacity_build(&tf, 1, 1, 256, 2, IVR_U8, &f, &err), -1);
}

/* The 8-bit shortcut is filter_sigma, bit for bit, at every stored value,
 * and is offered only for a table of the 8-bit values themselves. */
static void test_sigma_direct(void **state) {
    (void)state;
    filter_spec f;
    plate_spec(0, 255, 256, IVR_U8, &f);
    const float *direct = filter_sigma_direct(&f);
    assert_non_null(direct);
    for (int v = 0; v < 256; v++) {
        float want = filter_sigma(&f, (float)v);
        assert_memory_equal(&direct[v], &want, sizeof want);
    }
    filter_free(&f);
    plate_spec(0, 4095, 4096, IVR_U16, &f);
    assert_null(filter_sigma_direct(&f));
    filter_free(&f);
    plate_spec(10, 255, 256, IVR_U8, &f);
    assert_null(filter_sigma_direct(&f)); /* entry v is not value v */
    filter_free(&f);
    filter_plain(FILTER_TENT, &f);
    assert_null(filter_sigma_direct(&f));
}

static void test_choose(void **state) {
    (void)state;
    filter_spec f;
    plate_spec(0, 255, 256, IVR_U8, &f);
    /* A uniform window keeps its value. */
    assert_true(filter_choose(&f, filter_sigma(&f, 200), 200, 200, 200) == 200.0f);
    /* A clear window (extinction 0: transmittance 1 without expf) keeps a
     * clear value and replaces an opaque one by the clearest candidate. */
    assert_true(filter_choose(&f, 0.0f, 0, 255, 30) == 30.0f);
    assert_true(filter_choose(&f, 0.0f, 0, 255, 255) == 0.0f);
    /* Close enough (within FILTER_KEEP in transmittance): the fit stays. */
    assert_true(filter_choose(&f, filter_sigma(&f, 120), 0, 255, 118) == 118.0f);
    /* A plate voxel (255) beside air, the point on air: the fit says air
     * (0) but the window's extinction is a quarter of the plate's; the
     * choice is an integer between the extremes with about that opacity. */
    float quarter = 0.25f * filter_sigma(&f, 255);
    float v = filter_choose(&f, quarter, 0, 255, 0);
    assert_true(v > 60 && v < 255 && v == floorf(v));
    float t = expf(-2 * filter_sigma(&f, v)), want = expf(-2 * quarter);
    assert_true(fabsf(t - want) < 0.1f);
    /* Extremes bound the choice: nothing above the window's maximum. */
    assert_true(filter_choose(&f, filter_sigma(&f, 255), 0, 100, 0) <= 100.0f);
    filter_free(&f);
    /* Float voxels are not rounded. */
    plate_spec(0, 255, 4096, IVR_F32, &f);
    float g = filter_choose(&f, quarter, 0, 255, 0);
    assert_true(g > 60 && g < 255);
    filter_free(&f);
}

/* filter_choose of f and of the same spec without the keep or span bounds at
 * (sigma_mean, own), bit for bit; 1 where the bounds keep own. */
static int same_choice(const filter_spec *f, float sigma_mean, float lo, float hi, float own) {
    filter_spec slow = *f;
    slow.keep_direct = 0;
    slow.span_keep = NULL;
    float fast = filter_choose(f, sigma_mean, lo, hi, own);
    float full = filter_choose(&slow, sigma_mean, lo, hi, own);
    assert_memory_equal(&fast, &full, sizeof fast);
    float prod = f->length * sigma_mean;
    return prod >= f->keep[0][(int)own] && prod <= f->keep[1][(int)own];
}

/* The 8-bit keep bounds (no expf where the stored value is kept) choose
 * what the full path chooses, bit for bit: every stored value, L sigma_mean
 * on a grid over 0 .. 12 (transmittance 1 .. 6e-6) and at each bound and
 * its 4 float neighbours either side; the bounds are taken for most of
 * the grid, and only for a table of the 8-bit values themselves. */
static void test_choose_keep(void **state) {
    (void)state;
    filter_spec f;
    plate_spec(0, 255, 256, IVR_U8, &f);
    assert_true(f.keep_direct);
    long kept = 0, points = 0;
    for (int v = 0; v < 256; v++) {
        float own = (float)v;
        for (int k = 0; k <= 6000; k++, points++)
            kept += same_choice(&f, (float)k * 0.001f, 0, 255, own);
        for (int b = 0; b < 2; b++) {
            float edge = f.keep[b][v] / f.length; /* L = 2: exact */
            if (!isfinite(edge))
                continue;
            float up = edge, down = edge;
            for (int n = 0; n <= 4; n++) {
                same_choice(&f, up, 0, 255, own);
                same_choice(&f, down, 0, 255, own);
                up = nextafterf(up, INFINITY), down = nextafterf(down, 0);
            }
        }
    }
    assert_true(kept > points / 2);
    filter_free(&f);
    plate_spec(0, 4095, 4096, IVR_U16, &f);
    assert_false(f.keep_direct);
    filter_free(&f);
    plate_spec(10, 255, 256, IVR_U8, &f);
    assert_false(f.keep_direct);
    filter_free(&f);
}

/* filter_choose of f and of the same spec without the span bounds, bit
 * for bit; 1 where the span bounds keep own (filter_keeps_span). */
static int same_span_choice(const filter_spec *f, float sigma_mean, float lo, float hi, float own) {
    filter_spec slow = *f;
    slow.span_keep = NULL;
    float fast = filter_choose(f, sigma_mean, lo, hi, own);
    float full = filter_choose(&slow, sigma_mean, lo, hi, own);
    assert_memory_equal(&fast, &full, sizeof fast);
    float stored = f->round_hi > 0 ? filter_round_clamp(own, f->round_hi) : own;
    return filter_keeps_span(f, f->length * sigma_mean, stored);
}

/* The span bounds of 16-bit and float voxels (4096 entries over the
 * control points) choose what the full path chooses, bit for bit: values
 * on a grid over and beyond the span (between entries and on them), NaN,
 * L sigma_mean on a grid over 0 .. 12 and at each span's bounds and their
 * 4 float neighbours either side; the bounds keep most of the grid. */
static void test_choose_span(void **state) {
    (void)state;
    static const ivr_voxel_type types[] = {IVR_U16, IVR_F32};
    for (int t = 0; t < 2; t++) {
        filter_spec f;
        plate_spec(0, 4095, 4096, types[t], &f);
        assert_false(f.keep_direct);
        assert_non_null(f.span_keep);
        long kept = 0, points = 0;
        for (int k = -40; k <= 4200; k += 7) {
            float own = (float)k + (types[t] == IVR_F32 ? 0.37f : 0.0f);
            for (int j = 0; j <= 600; j++, points++)
                kept += same_span_choice(&f, (float)j * 0.01f, 0, 4095, own);
            int e = own <= 0 ? 0 : own >= 4094 ? 4094 : (int)own;
            for (int b = 0; b < 2; b++) {
                float edge = f.span_keep[b * 4095 + e] / f.length;
                float up = edge, down = edge;
                for (int n = 0; n <= 4 && isfinite(edge); n++) {
                    same_span_choice(&f, up, 0, 4095, own);
                    same_span_choice(&f, down, 0, 4095, own);
                    up = nextafterf(up, INFINITY), down = nextafterf(down, 0);
                }
            }
        }
        same_span_choice(&f, 0.5f, 0, 4095, NAN);
        same_span_choice(&f, NAN, 0, 4095, 100.0f);
        assert_true(kept > points / 2);
        filter_free(&f);
    }
}

static void test_round_clamp(void **state) {
    (void)state;
    assert_true(filter_round_clamp(2.5f, 255) == 3.0f);
    assert_true(filter_round_clamp(2.49f, 255) == 2.0f);
    assert_true(filter_round_clamp(-1.0f, 255) == 0.0f);
    assert_true(filter_round_clamp(NAN, 255) == 0.0f);
    assert_true(filter_round_clamp(300.0f, 255) == 255.0f);
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_names),        cmocka_unit_test(test_sigma),
        cmocka_unit_test(test_sigma_direct), cmocka_unit_test(test_choose),
        cmocka_unit_test(test_round_clamp),  cmocka_unit_test(test_choose_keep),
        cmocka_unit_test(test_choose_span),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
