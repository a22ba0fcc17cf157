/* Unit tests for host/input/tf.c: text and ParaView JSON parsing (good and bad
 * inputs, with the file and line named in errors), presets, evaluation,
 * opacity correction, the sampled table and tf_load on files. Run from the
 * repository root (datasets/tf/ is loaded by relative path). */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include "input/tf.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

/* tf_function is ~160 KiB: keep it off the stack. */
static tf_function g_tf;
static char g_dir[512];

#define assert_near(a, b, eps) near_at((a), (b), (eps), __LINE__)
static void near_at(double a, double b, double eps, int line) {
    if (!(fabs(a - b) <= eps)) {
        fail_msg("line %d: %.17g != %.17g (eps %g)", line, a, b, eps);
    }
}

/* Asserts a failure whose message contains `want`. */
#define assert_error(rc, err, want) error_at((rc), (err), (want), __LINE__)
static void error_at(int rc, const ivr_err *err, const char *want, int line) {
    if (rc != -1) {
        fail_msg("line %d: expected failure with '%s', got rc %d", line, want, rc);
    }
    if (!strstr(err->msg, want)) {
        fail_msg("line %d: message '%s' lacks '%s'", line, err->msg, want);
    }
}

#define assert_ok(rc, err) ok_at((rc), (err), __LINE__)
static void ok_at(int rc, const ivr_err *err, int line) {
    if (rc != 0) {
        fail_msg("line %d: unexpected failure: %s", line, err->msg);
    }
}

static void assert_point(const tf_point *p, double v, double r, double g, double b, double a) {
    assert_near(p->value, v, 1e-12);
    assert_near(p->rgba[0], r, 1e-12);
    assert_near(p->rgba[1], g, 1e-12);
    assert_near(p->rgba[2], b, 1e-12);
    assert_near(p->rgba[3], a, 1e-12);
}

/* Writes `text` to g_dir/name and returns the path (static buffer). */
static const char *write_file(const char *name, const char *text) {
    static char path[600];
    snprintf(path, sizeof path, "%s/%s", g_dir, name);
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite(text, 1, strlen(text), f), strlen(text));
    assert_int_equal(fclose(f), 0);
    return path;
}

/* ---- text format ---- */

static void test_text_good(void **state) {
    (void)state;
    ivr_err err = {0};
    const char *text = "# header comment\n"
                       "\n"
                       "   \t\n"
                       "0 0 0 0 0   # trailing comment\n"
                       "\t10\t1\t0.5\t0.25\t0.125\r\n"
                       "# 15 1 1 1 1 commented out\n"
                       "2e1 1 1 1 1#comment without a space\n"
                       "  30   0.5 0.5 0.5 0.5"; /* no final newline */
    assert_ok(tf_parse_text(text, "good.tf", &g_tf, &err), &err);
    assert_int_equal(g_tf.count, 4);
    assert_point(&g_tf.points[0], 0, 0, 0, 0, 0);
    assert_point(&g_tf.points[1], 10, 1, 0.5, 0.25, 0.125);
    assert_point(&g_tf.points[2], 20, 1, 1, 1, 1);
    assert_point(&g_tf.points[3], 30, 0.5, 0.5, 0.5, 0.5);
}

/* Equal values make a step, right-continuous. */
static void test_text_step(void **state) {
    (void)state;
    ivr_err err = {0};
    assert_ok(tf_parse_text("0 0 0 0 0\n1 0 0 0 0\n1 1 1 1 1\n2 1 1 1 1\n", "s.tf", &g_tf, &err),
              &err);
    assert_int_equal(g_tf.count, 4);
    double c[4];
    tf_evaluate(&g_tf, 0.999, c);
    assert_near(c[0], 0.0, 0);
    tf_evaluate(&g_tf, 1.0, c);
    assert_near(c[0], 1.0, 0);
    assert_near(c[3], 1.0, 0);
}

typedef struct {
    const char *text;
    const char *want;
} bad_case;

/* Each bad text: the message must name the file and the line. */
#define BAD_TEXT_CASES(X)                                                                          \
    X(unparsable, "0 0 0 0 0\n# c\n5 0 x 0 0\n", "t.tf:3: cannot parse 'x'")                       \
    X(trailing_junk, "0 0 0 0 0\n1 0 0 0 1.5x\n", "t.tf:2: cannot parse '1.5x'")                   \
    X(too_few, "0 0 0 0 0\n\n1 1 1 1\n", "t.tf:3: expected 5 fields 'value r g b a', found 4")     \
    X(too_many, "0 0 0 0 0 0\n", "t.tf:1: expected 5 fields 'value r g b a', found 6")             \
    X(descending, "0 0 0 0 0\n2 0 0 0 0\n1 0 0 0 0\n", "t.tf:3: value 1 is below")                 \
    X(r_high, "0 1.5 0 0 0\n", "t.tf:1: r = 1.5 is outside [0, 1]")                                \
    X(a_negative, "0 0 0 0 0\n1 0 0 0 -0.1\n", "t.tf:2: a = -0.1 is outside [0, 1]")               \
    X(g_nan, "0 0 nan 0 0\n", "t.tf:1: g is nan")                                                  \
    X(value_inf, "# x\ninf 0 0 0 0\n", "t.tf:2: value is inf")                                     \
    X(b_overflow, "0 0 0 1e999 0\n", "t.tf:1: b is inf")                                           \
    X(only_comments, "# nothing\n\n   # here\n", "t.tf: no control points")                        \
    X(empty, "", "t.tf: no control points")

#define DEFINE_CASE(id, text, want) static const bad_case bad_text_##id = {text, want};
BAD_TEXT_CASES(DEFINE_CASE)

static void test_text_bad(void **state) {
    const bad_case *c = *state;
    ivr_err err = {0};
    assert_error(tf_parse_text(c->text, "t.tf", &g_tf, &err), &err, c->want);
    assert_int_equal(g_tf.count, 0);
}

static char *repeat_lines(int n) {
    char *text = malloc((size_t)n * 32 + 1), *s = text;
    assert_non_null(text);
    for (int i = 0; i < n; i++) {
        s += sprintf(s, "%d 0.5 0.5 0.5 0.5\n", i);
    }
    return text;
}

static void test_text_point_limit(void **state) {
    (void)state;
    ivr_err err = {0};
    char *text = repeat_lines(TF_MAX_POINTS);
    assert_ok(tf_parse_text(text, "t.tf", &g_tf, &err), &err);
    assert_int_equal(g_tf.count, TF_MAX_POINTS);
    free(text);
    text = repeat_lines(TF_MAX_POINTS + 1);
    assert_error(tf_parse_text(text, "t.tf", &g_tf, &err), &err,
                 "t.tf:4097: more than 4096 control points");
    free(text);
}

/* ---- evaluation and opacity ---- */

static void test_evaluate(void **state) {
    (void)state;
    ivr_err err = {0};
    assert_ok(tf_parse_text("10 0 0 1 0\n20 1 0 0 0.5\n40 1 1 0 1\n", "e.tf", &g_tf, &err), &err);
    double c[4];
    tf_evaluate(&g_tf, 15, c); /* halfway between the first two */
    assert_near(c[0], 0.5, 1e-12);
    assert_near(c[2], 0.5, 1e-12);
    assert_near(c[3], 0.25, 1e-12);
    tf_evaluate(&g_tf, 25, c); /* a quarter of the way to the third */
    assert_near(c[1], 0.25, 1e-12);
    assert_near(c[3], 0.625, 1e-12);
    tf_evaluate(&g_tf, 20, c); /* exactly at a point */
    assert_near(c[3], 0.5, 0);
    tf_evaluate(&g_tf, -1e9, c); /* constant outside */
    assert_near(c[2], 1, 0);
    assert_near(c[3], 0, 0);
    tf_evaluate(&g_tf, 1e9, c);
    assert_near(c[1], 1, 0);
    assert_near(c[3], 1, 0);
    g_tf.count = 1;
    tf_evaluate(&g_tf, 1e9, c); /* one point: constant */
    assert_near(c[2], 1, 0);
    g_tf.count = 0;
    tf_evaluate(&g_tf, 5, c); /* no points: transparent black */
    assert_near(c[0] + c[1] + c[2] + c[3], 0, 0);
}

static void test_correct_opacity(void **state) {
    (void)state;
    assert_near(tf_correct_opacity(0.5, 2, 1), 0.75, 1e-15);
    assert_near(tf_correct_opacity(0.5, 0.5, 1), 1 - sqrt(0.5), 1e-15);
    assert_near(tf_correct_opacity(0.5, 1, 2), 1 - sqrt(0.5), 1e-15);
    assert_near(tf_correct_opacity(0.3, 0.7, 0.7), 0.3, 0);
    assert_true(tf_correct_opacity(0, 3, 1) == 0.0);
    assert_true(tf_correct_opacity(0, 0.1, 1) == 0.0);
    assert_true(tf_correct_opacity(1, 0.01, 1) == 1.0);
    assert_true(tf_correct_opacity(1, 5, 1) == 1.0);
    /* Small opacities keep their precision: 1-(1-a)^r ~ r*a. */
    assert_near(tf_correct_opacity(1e-12, 0.5, 1), 0.5e-12, 1e-24);
    /* Two half steps compose to one full step. */
    double h = tf_correct_opacity(0.4, 0.5, 1);
    assert_near(1 - (1 - h) * (1 - h), 0.4, 1e-15);
}

/* ---- table ---- */

static void test_table_matches_evaluate(void **state) {
    (void)state;
    ivr_err err = {0};
    tf_table t;
    assert_ok(tf_preset("ct-bone", 0, 255, &g_tf, &err), &err);
    assert_ok(tf_table_build(&g_tf, -10, 300, 256, 0.5, 1.0, &t, &err), &err);
    assert_int_equal(t.entries, 256);
    assert_near(t.lo, -10, 0);
    assert_near(t.hi, 300, 0);
    for (int e = 0; e < t.entries; e++) {
        double v = -10 + e * 310.0 / 255, c[4];
        tf_evaluate(&g_tf, v, c);
        c[3] = tf_correct_opacity(c[3], 0.5, 1.0);
        for (int k = 0; k < 4; k++) {
            assert_near(t.rgba[4 * e + k], c[k], 1e-6);
        }
    }
    tf_table_free(&t);
    assert_null(t.rgba);
    tf_table_free(&t); /* twice is harmless */
    tf_table_free(NULL);
}

/* Step equal to the unit leaves opacity as written; ends are exact. */
static void test_table_unit_step(void **state) {
    (void)state;
    ivr_err err = {0};
    tf_table t;
    assert_ok(tf_parse_text("0 0 0 0 0\n1 1 1 1 0.5\n", "u.tf", &g_tf, &err), &err);
    assert_ok(tf_table_build(&g_tf, 0, 1, 3, 2.0, 2.0, &t, &err), &err);
    assert_near(t.rgba[3], 0, 0);
    assert_near(t.rgba[4 + 3], 0.25, 0);
    assert_near(t.rgba[8 + 0], 1, 0);
    assert_near(t.rgba[8 + 3], 0.5, 0);
    tf_table_free(&t);
}

static void test_table_bad_args(void **state) {
    (void)state;
    ivr_err err = {0};
    tf_table t = {0};
    assert_ok(tf_preset("grey", 0, 1, &g_tf, &err), &err);
    assert_error(tf_table_build(&g_tf, 0, 1, 1, 1, 1, &t, &err), &err, "1 entries");
    assert_null(t.rgba);
    assert_error(tf_table_build(&g_tf, 1, 1, 256, 1, 1, &t, &err), &err, "data range");
    assert_error(tf_table_build(&g_tf, 2, 1, 256, 1, 1, &t, &err), &err, "data range");
    assert_error(tf_table_build(&g_tf, 0, NAN, 256, 1, 1, &t, &err), &err, "data range");
    assert_error(tf_table_build(&g_tf, 0, 1, 256, 0, 1, &t, &err), &err, "must be > 0");
    assert_error(tf_table_build(&g_tf, 0, 1, 256, 1, 0, &t, &err), &err, "must be > 0");
    g_tf.count = 0;
    assert_error(tf_table_build(&g_tf, 0, 1, 256, 1, 1, &t, &err), &err, "no control points");
    tf_table_free(&t);
}

/* ---- ParaView JSON ---- */

/* One object, no "Points": opacity ramps 0 -> 1 over the colour range,
 * and the colour x-range [-1, 1] is stretched onto [lo, hi]. */
static void test_json_object_without_points(void **state) {
    (void)state;
    ivr_err err = {0};
    const char *json = "{\"Name\": \"blue-red\", \"ColorSpace\": \"RGB\",\n"
                       " \"RGBPoints\": [-1, 0, 0, 1,  0, 0, 1, 0,  1, 1, 0, 0]}";
    assert_ok(tf_parse_paraview_json(json, "o.json", 0, 100, &g_tf, &err), &err);
    assert_int_equal(g_tf.count, 3);
    assert_point(&g_tf.points[0], 0, 0, 0, 1, 0);
    assert_point(&g_tf.points[1], 50, 0, 1, 0, 0.5);
    assert_point(&g_tf.points[2], 100, 1, 0, 0, 1);
    double c[4];
    tf_evaluate(&g_tf, 75, c);
    assert_near(c[0], 0.5, 1e-12);
    assert_near(c[1], 0.5, 1e-12);
    assert_near(c[3], 0.75, 1e-12);
}

/* Array form (the first preset is used) with "Points" on a different
 * x-range: each range maps onto [lo, hi] and the points are merged at the
 * union of positions. Midpoint and sharpness are ignored (linear). */
static void test_json_array_with_points(void **state) {
    (void)state;
    ivr_err err = {0};
    const char *json = "[\n"
                       " {\"Name\": \"first\",\n"
                       "  \"RGBPoints\": [0, 0, 0, 0,  0.25, 1, 0, 0,  1, 1, 1, 1],\n"
                       "  \"Points\": [10, 0, 0.9, 0.7,  15, 1, 0.1, 1,  20, 0, 0.5, 0]},\n"
                       " {\"Name\": \"second\", \"RGBPoints\": [0, 1, 1, 1,  1, 1, 1, 1]}\n"
                       "]\n";
    assert_ok(tf_parse_paraview_json(json, "a.json", 100, 200, &g_tf, &err), &err);
    assert_int_equal(g_tf.count, 4);
    assert_point(&g_tf.points[0], 100, 0, 0, 0, 0);
    assert_point(&g_tf.points[1], 125, 1, 0, 0, 0.5);
    assert_point(&g_tf.points[2], 150, 1, 1.0 / 3, 1.0 / 3, 1);
    assert_point(&g_tf.points[3], 200, 1, 1, 1, 0);
}

/* A colour step (repeated x) survives the merge with an opacity ramp. */
static void test_json_step(void **state) {
    (void)state;
    ivr_err err = {0};
    const char *json = "{\"RGBPoints\": [0, 0, 0, 0,  0.5, 0, 0, 0,  0.5, 1, 1, 1,  1, 1, 1, 1]}";
    assert_ok(tf_parse_paraview_json(json, "s.json", 0, 1, &g_tf, &err), &err);
    assert_int_equal(g_tf.count, 4);
    double c[4];
    tf_evaluate(&g_tf, 0.4999, c);
    assert_near(c[0], 0, 0);
    assert_near(c[3], 0.4999, 1e-12);
    tf_evaluate(&g_tf, 0.5, c);
    assert_near(c[0], 1, 0);
    assert_near(c[3], 0.5, 1e-12);
}

#define BAD_JSON_CASES(X)                                                                          \
    X(not_json, "{\n\"RGBPoints\": [0, 0, 0, 0,\n", "j.json:3: not valid JSON")                    \
    X(trailing_garbage, "{\"RGBPoints\": [0, 0, 0, 0]} x", "j.json:1: not valid JSON")             \
    X(nan_literal, "{\"RGBPoints\": [0, NaN, 0, 0]}", "not valid JSON")                            \
    X(empty_array, "[]", "j.json: empty array")                                                    \
    X(first_not_object, "[1, {\"RGBPoints\": [0, 0, 0, 0]}]", "expected a ParaView preset")        \
    X(scalar, "3", "expected a ParaView preset")                                                   \
    X(no_rgbpoints, "{\"Name\": \"x\", \"Points\": [0, 0, 0.5, 0]}", "no \"RGBPoints\"")           \
    X(rgbpoints_not_array, "{\"RGBPoints\": 3}", "\"RGBPoints\" is not an array")                  \
    X(rgbpoints_empty, "{\"RGBPoints\": []}", "\"RGBPoints\" has 0 numbers")                       \
    X(rgbpoints_length, "{\"RGBPoints\": [0, 0, 0, 0, 1, 1, 1]}", "\"RGBPoints\" has 7 numbers")   \
    X(points_length, "{\"RGBPoints\": [0, 0, 0, 0], \"Points\": [0, 0, 0.5, 0, 1, 1]}",            \
      "\"Points\" has 6 numbers")                                                                  \
    X(points_not_array, "{\"RGBPoints\": [0, 0, 0, 0], \"Points\": {}}", "\"Points\" is not an")   \
    X(non_number, "{\"RGBPoints\": [0, 0, \"1\", 0]}", "\"RGBPoints\"[2] is not a finite number")  \
    X(non_number_points, "{\"RGBPoints\": [0, 0, 0, 0], \"Points\": [0, null, 0.5, 0]}",           \
      "\"Points\"[1] is not a finite number")                                                      \
    X(overflow, "{\"RGBPoints\": [1e999, 0, 0, 0]}", "\"RGBPoints\"[0] is not a finite number")    \
    X(colour_high, "{\"RGBPoints\": [0, 0, 0, 0, 1, 0, 1.5, 0]}", "\"RGBPoints\"[6] = 1.5")        \
    X(alpha_negative, "{\"RGBPoints\": [0, 0, 0, 0], \"Points\": [0, -0.5, 0.5, 0]}",              \
      "\"Points\"[1] = -0.5 (point 0) is outside [0, 1]")                                          \
    X(colour_x_descending, "{\"RGBPoints\": [1, 0, 0, 0, 0, 1, 1, 1]}",                            \
      "\"RGBPoints\" x = 0 at point 1 is below the previous x = 1")                                \
    X(opacity_x_descending,                                                                        \
      "{\"RGBPoints\": [0, 0, 0, 0], \"Points\": [0, 0, 0.5, 0, 2, 1, 0.5, 0, 1, 0, 0.5, 0]}",     \
      "\"Points\" x = 1 at point 2 is below the previous x = 2")

#define DEFINE_JSON_CASE(id, text, want) static const bad_case bad_json_##id = {text, want};
BAD_JSON_CASES(DEFINE_JSON_CASE)

static void test_json_bad(void **state) {
    const bad_case *c = *state;
    ivr_err err = {0};
    assert_error(tf_parse_paraview_json(c->text, "j.json", 0, 1, &g_tf, &err), &err, c->want);
    assert_int_equal(g_tf.count, 0);
}

static void test_json_bad_range(void **state) {
    (void)state;
    ivr_err err = {0};
    const char *json = "{\"RGBPoints\": [0, 0, 0, 0, 1, 1, 1, 1]}";
    assert_error(tf_parse_paraview_json(json, "r.json", 5, 5, &g_tf, &err), &err,
                 "r.json: data range [5, 5] is empty");
}

/* ---- presets ---- */

static int has_name(const char *name) {
    for (const char *const *n = tf_preset_names(); *n; n++) {
        if (strcmp(*n, name) == 0) {
            return 1;
        }
    }
    return 0;
}

/* Every preset: stretched exactly over [lo, hi], ascending, components in
 * [0,1], visible somewhere but with moderate per-unit opacity. */
static void test_presets_valid(void **state) {
    (void)state;
    ivr_err err = {0};
    assert_true(has_name("grey") && has_name("ct-bone") && has_name("mri-brain"));
    int n = 0;
    for (const char *const *name = tf_preset_names(); *name; name++, n++) {
        assert_ok(tf_preset(*name, -10, 30, &g_tf, &err), &err);
        assert_true(g_tf.count >= 2);
        assert_near(g_tf.points[0].value, -10, 0);
        assert_near(g_tf.points[g_tf.count - 1].value, 30, 0);
        double amax = 0;
        for (int i = 0; i < g_tf.count; i++) {
            const tf_point *p = &g_tf.points[i];
            if (i > 0) {
                assert_true(p->value > g_tf.points[i - 1].value);
            }
            for (int k = 0; k < 4; k++) {
                assert_true(p->rgba[k] >= 0 && p->rgba[k] <= 1);
            }
            amax = fmax(amax, p->rgba[3]);
        }
        assert_true(amax >= 0.02 && amax <= 0.6);
    }
    assert_true(n >= 3);
}

/* The medical presets are transparent at the bottom (air, background). */
static void test_presets_transparent_background(void **state) {
    (void)state;
    ivr_err err = {0};
    double c[4];
    assert_ok(tf_preset("ct-bone", 0, 255, &g_tf, &err), &err);
    tf_evaluate(&g_tf, 10, c);
    assert_near(c[3], 0, 0);
    tf_evaluate(&g_tf, 250, c); /* bone: bright and the most opaque */
    assert_true(c[0] > 0.9 && c[1] > 0.9 && c[3] >= 0.5);
    assert_ok(tf_preset("mri-brain", 0, 1, &g_tf, &err), &err);
    tf_evaluate(&g_tf, 0.1, c);
    assert_near(c[3], 0, 0);
    double grey[4], white[4];
    tf_evaluate(&g_tf, 0.45, grey);
    tf_evaluate(&g_tf, 0.7, white);
    assert_true(white[0] > grey[0] && white[3] > grey[3]);
    /* Every preset leaves the bottom of the range (a scan's background)
     * clear, so none fills the box with fog; cool-warm's tails still show. */
    for (const char *const *name = tf_preset_names(); *name; name++) {
        assert_ok(tf_preset(*name, 0, 1, &g_tf, &err), &err);
        tf_evaluate(&g_tf, 0, c);
        assert_near(c[3], 0, 0);
    }
    assert_ok(tf_preset("cool-warm", -1, 1, &g_tf, &err), &err);
    double cold[4], mid[4], warm[4];
    tf_evaluate(&g_tf, -0.76, cold);
    tf_evaluate(&g_tf, 0, mid);
    tf_evaluate(&g_tf, 0.76, warm);
    assert_true(cold[3] >= 0.3 && warm[3] >= 0.3 && mid[3] == 0);
    assert_true(cold[2] > cold[0] && warm[0] > warm[2]);
}

static void test_preset_errors(void **state) {
    (void)state;
    ivr_err err = {0};
    assert_error(
        tf_preset("bone", 0, 1, &g_tf, &err), &err,
        "unknown transfer function preset 'bone' (presets: auto, grey, ct-bone, mri-brain");
    assert_error(tf_preset("grey", 1, 0, &g_tf, &err), &err, "grey: data range [1, 0] is empty");
    assert_error(tf_preset("grey", 0, INFINITY, &g_tf, &err), &err, "not finite");
}

/* ---- tf_table_span ---- */

/* 8-bit data gets one entry per value over 0..255 whatever the points; other
 * data the points' span in 4096 entries, widened when it is one value. */
static void test_table_span(void **state) {
    (void)state;
    tf_function tf = {.count = 2};
    tf.points[0].value = 10, tf.points[1].value = 90;
    double lo, hi;
    int entries;
    tf_table_span(&tf, 1, &lo, &hi, &entries);
    assert_true(lo == 0 && hi == 255 && entries == 256);
    tf_table_span(&tf, 0, &lo, &hi, &entries);
    assert_true(lo == 10 && hi == 90 && entries == 4096);
    tf.points[1].value = 10;
    tf_table_span(&tf, 0, &lo, &hi, &entries);
    assert_true(lo == 10 && hi == 11 && entries == 4096);
}

/* ---- tf_load ---- */

static void test_load_preset(void **state) {
    (void)state;
    ivr_err err = {0};
    assert_ok(tf_load("mri-brain", 0, 4095, &g_tf, &err), &err);
    assert_near(g_tf.points[g_tf.count - 1].value, 4095, 0);
}

static void test_load_text_file(void **state) {
    (void)state;
    ivr_err err = {0};
    /* Text files are in data units: lo and hi do not move them. */
    const char *path = write_file("ramp.tf", "# ramp\n  5 0 0 0 0\n9 1 1 1 0.5\n");
    assert_ok(tf_load(path, 0, 1, &g_tf, &err), &err);
    assert_int_equal(g_tf.count, 2);
    assert_point(&g_tf.points[1], 9, 1, 1, 1, 0.5);
    path = write_file("bad.tf", "0 0 0 0 0\n1 2 0 0 0\n");
    assert_error(tf_load(path, 0, 1, &g_tf, &err), &err, "bad.tf:2: r = 2 is outside [0, 1]");
}

static void test_load_json_file(void **state) {
    (void)state;
    ivr_err err = {0};
    /* By extension, and by content (a leading '[' after blank space). */
    const char *json = "\n  [{\"RGBPoints\": [0, 0, 0, 0, 1, 1, 1, 1]}]";
    const char *path = write_file("p.JSON", json);
    assert_ok(tf_load(path, 10, 20, &g_tf, &err), &err);
    assert_int_equal(g_tf.count, 2);
    assert_point(&g_tf.points[1], 20, 1, 1, 1, 1);
    path = write_file("preset.txt", json);
    assert_ok(tf_load(path, 10, 20, &g_tf, &err), &err);
    assert_int_equal(g_tf.count, 2);
    path = write_file("broken.json", "0 0 0 0 0\n");
    assert_error(tf_load(path, 0, 1, &g_tf, &err), &err, "broken.json:1: not valid JSON");
}

static void test_load_missing_and_bad_files(void **state) {
    (void)state;
    ivr_err err = {0};
    char path[600];
    snprintf(path, sizeof path, "%s/missing.tf", g_dir);
    assert_error(tf_load(path, 0, 1, &g_tf, &err), &err, "missing.tf': No such file");
    assert_true(strstr(err.msg, g_dir) != NULL);
    assert_error(tf_load(g_dir, 0, 1, &g_tf, &err), &err, "cannot read transfer function");
    assert_error(tf_load("", 0, 1, &g_tf, &err), &err, "no transfer function");

    snprintf(path, sizeof path, "%s/nul.tf", g_dir);
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite("0 0 0 0 0\n\0\n", 1, 12, f), 12);
    assert_int_equal(fclose(f), 0);
    assert_error(tf_load(path, 0, 1, &g_tf, &err), &err, "binary data");

    /* A sparse 17 MiB file is refused without being parsed. */
    snprintf(path, sizeof path, "%s/huge.tf", g_dir);
    f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(ftruncate(fileno(f), (off_t)17 << 20), 0);
    assert_int_equal(fclose(f), 0);
    assert_error(tf_load(path, 0, 1, &g_tf, &err), &err, "larger than 16 MiB");
}

/* The examples shipped in datasets/tf/ load. */
static void test_load_datasets(void **state) {
    (void)state;
    ivr_err err = {0};
    assert_ok(tf_load("datasets/tf/example.tf", 0, 1, &g_tf, &err), &err);
    assert_int_equal(g_tf.count, 7);
    assert_near(g_tf.points[g_tf.count - 1].value, 255, 0);
    assert_ok(tf_load("datasets/tf/cool-warm.json", -2, 2, &g_tf, &err), &err);
    assert_int_equal(g_tf.count, 9);
    assert_point(&g_tf.points[4], 0, 0.8667, 0.8667, 0.8667, 0.02);
    assert_near(g_tf.points[8].value, 2, 0);
}

/* ---- fixtures ---- */

static const char *const g_files[] = {"ramp.tf",     "bad.tf", "p.JSON",  "preset.txt",
                                      "broken.json", "nul.tf", "huge.tf", NULL};

static int make_dir(void **state) {
    (void)state;
    const char *base = getenv("IVR_TMP");
    snprintf(g_dir, sizeof g_dir, "%s/tf-XXXXXX", base && *base ? base : "/tmp");
    return mkdtemp(g_dir) ? 0 : -1;
}

static int remove_dir(void **state) {
    (void)state;
    char path[600];
    for (int i = 0; g_files[i]; i++) {
        snprintf(path, sizeof path, "%s/%s", g_dir, g_files[i]);
        unlink(path);
    }
    return rmdir(g_dir);
}

#define CASE_TEST(id, text, want)                                                                  \
    {.name = "text_bad_" #id, .test_func = test_text_bad, .initial_state = (void *)&bad_text_##id},
#define JSON_CASE_TEST(id, text, want)                                                             \
    {.name = "json_bad_" #id, .test_func = test_json_bad, .initial_state = (void *)&bad_json_##id},

/* The auto preset: its points at the marks, grey 0.40 .. 1 and opacity
 * 0, 0.5, 1, 1.5, 2 times the spec's; a background at the top reverses
 * them; "auto" by name takes the spec, and without one divides lo..hi. */
static void test_auto_preset(void **state) {
    (void)state;
    ivr_err err = {0};
    tf_auto_spec a = {{10.5, 12.5, 15, 17.5, 19.5}, 0, 0.25};
    const double grey[5] = {0.40, 0.60, 0.75, 0.88, 1.00}, alpha[5] = {0, 0.125, 0.25, 0.375, 0.5};
    for (int falling = 0; falling < 2; falling++) {
        a.falling = falling;
        assert_ok(tf_load_with("auto", 0, 1, &a, &g_tf, &err), &err);
        assert_int_equal(g_tf.count, 5);
        for (int k = 0; k < 5; k++) {
            const tf_point *p = &g_tf.points[k];
            int j = falling ? 4 - k : k;
            assert_true(p->value == a.at[k]);
            assert_true(p->rgba[0] == grey[j] && p->rgba[1] == grey[j] && p->rgba[2] == grey[j]);
            assert_true(p->rgba[3] == alpha[j]);
        }
    }
    assert_ok(tf_preset("auto", 0, 8, &g_tf, &err), &err);
    for (int k = 0; k < 5; k++)
        assert_true(g_tf.points[k].value == 2 * k &&
                    fabs(g_tf.points[k].rgba[3] - 0.05 * k) < 1e-15);
    /* The opacity halves light over an eighth of the depth, capped. */
    assert_true(fabs(tf_auto_opacity(80) - (1 - pow(0.5, 0.1))) < 1e-15);
    assert_true(tf_auto_opacity(8) == TF_AUTO_OPACITY_MAX &&
                tf_auto_opacity(0) == TF_AUTO_OPACITY_MAX);
    a.at[2] = 9;
    assert_error(tf_auto(&a, &g_tf, &err), &err, "auto: mark 2 (9) is not finite and ascending");
    a.at[2] = 15, a.opacity = 1;
    assert_error(tf_auto(&a, &g_tf, &err), &err, "auto: opacity 1 is outside (0, 1)");
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_text_good),
        cmocka_unit_test(test_text_step),
        BAD_TEXT_CASES(CASE_TEST) cmocka_unit_test(test_text_point_limit),
        cmocka_unit_test(test_evaluate),
        cmocka_unit_test(test_correct_opacity),
        cmocka_unit_test(test_table_matches_evaluate),
        cmocka_unit_test(test_table_unit_step),
        cmocka_unit_test(test_table_bad_args),
        cmocka_unit_test(test_json_object_without_points),
        cmocka_unit_test(test_json_array_with_points),
        cmocka_unit_test(test_json_step),
        BAD_JSON_CASES(JSON_CASE_TEST) cmocka_unit_test(test_json_bad_range),
        cmocka_unit_test(test_presets_valid),
        cmocka_unit_test(test_auto_preset),
        cmocka_unit_test(test_presets_transparent_background),
        cmocka_unit_test(test_preset_errors),
        cmocka_unit_test(test_table_span),
        cmocka_unit_test(test_load_preset),
        cmocka_unit_test(test_load_text_file),
        cmocka_unit_test(test_load_json_file),
        cmocka_unit_test(test_load_missing_and_bad_files),
        cmocka_unit_test(test_load_datasets),
    };
    return cmocka_run_group_tests(tests, make_dir, remove_dir);
}
