/* The command line: every flag parses, every bad value is refused with a
 * message naming the flag. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include <cmocka.h>

#include "options.h"

static int parse(ivr_options *o, ivr_err *err, int n, const char **args) {
    char *argv[64];
    argv[0] = "ivr";
    for (int i = 0; i < n; i++)
        argv[i + 1] = (char *)args[i];
    return options_parse(n + 1, argv, o, err);
}

#define PARSE(o, err, ...)                                                                         \
    parse(o, err, sizeof((const char *[]){__VA_ARGS__}) / sizeof(char *),                          \
          (const char *[]){__VA_ARGS__})

static void test_defaults(void **state) {
    (void)state;
    ivr_options o;
    ivr_err err;
    assert_int_equal(PARSE(&o, &err, "v.nrrd"), 0);
    assert_string_equal(o.volume, "v.nrrd");
    assert_string_equal(o.output, "ivr.png");
    assert_int_equal(o.width, 512);
    assert_int_equal(o.shade, 1);
    assert_true(o.ert == 0.99 && o.step == 0.5);
    assert_true(o.ambient == 0.1 && o.diffuse == 0.7 && o.specular == 0.2 &&
                o.specular_power == 10);
    assert_int_equal(o.camera.perspective, 0);
    assert_int_equal(o.interleave, 0);
    assert_int_equal(o.frames, 1);
}

static void test_every_flag(void **state) {
    (void)state;
    ivr_options o;
    ivr_err err;
    assert_int_equal(PARSE(&o, &err, "v.nrrd", "-o", "x.png", "--size", "640x480", "--tf",
                           "ct-bone", "--eye", "1,2,3", "--center", "4,5,6", "--up", "0,0,1",
                           "--fov", "40", "--zoom", "2", "--no-shade", "--ambient", "0.2",
                           "--diffuse", "0.5", "--specular", "0.3", "--specular-power", "20",
                           "--ert", "1", "--step", "0.25", "--opacity-unit", "2", "--bg",
                           "1,0.5,0", "--no-skip", "-i", "2", "--volume-interleave", "off",
                           "--filter", "none", "--no-bbox", "--frames", "8", "--orbit", "90",
                           "--device", "cpu", "--stats", "s.json", "--verbose"),
                     0);
    assert_string_equal(o.output, "x.png");
    assert_true(o.width == 640 && o.height == 480);
    assert_string_equal(o.tf, "ct-bone");
    assert_true(o.camera.has_eye && o.camera.eye[2] == 3 && o.camera.center[0] == 4);
    assert_true(o.camera.has_up && o.camera.up[2] == 1);
    assert_true(o.camera.perspective && o.camera.fov_deg == 40 && o.camera.zoom == 2);
    assert_int_equal(o.shade, 0);
    assert_true(o.ambient == 0.2 && o.diffuse == 0.5 && o.specular == 0.3 &&
                o.specular_power == 20);
    assert_true(o.ert == 1 && o.step == 0.25 && o.opacity_unit == 2);
    assert_true(o.bg[0] == 1 && o.bg[1] == 0.5 && o.bg[2] == 0);
    assert_true(!o.skip_empty && o.interleave == 2 && !o.volume_interleave && !o.tent_filter);
    assert_true(!o.use_bbox && o.frames == 8 && o.orbit == 90);
    assert_string_equal(o.device, "cpu");
    assert_string_equal(o.stats, "s.json");
    assert_true(o.verbose);
    assert_int_equal(PARSE(&o, &err, "v.nrrd", "--view", "30,-20", "--ortho-scale", "5"), 0);
    assert_true(o.camera.has_view && o.camera.azimuth == 30 && o.camera.elevation == -20);
    assert_true(!o.camera.perspective && o.camera.ortho_scale == 5);
}

static void expect_error(const char *flag, const char *value, const char *words) {
    ivr_options o;
    ivr_err err = {0};
    int rc = value ? PARSE(&o, &err, "v.nrrd", flag, value) : PARSE(&o, &err, "v.nrrd", flag);
    assert_int_equal(rc, -1);
    if (!strstr(err.msg, words))
        fail_msg("'%s %s': message '%s' lacks '%s'", flag, value ? value : "", err.msg, words);
}

static void test_bad_flags(void **state) {
    (void)state;
    expect_error("--size", "0x0", "--size");
    expect_error("--size", "100", "WIDTHxHEIGHT");
    expect_error("--size", "100x", "WIDTHxHEIGHT");
    expect_error("--step", "-1", "--step");
    expect_error("--step", "0", "--step");
    expect_error("--step", "abc", "not a number");
    expect_error("--ert", "1.5", "--ert");
    expect_error("--fov", "180", "--fov");
    expect_error("--zoom", "0", "--zoom");
    /* Fuzz regression: --ortho-scale 1e30 --zoom 1e-300 gave an infinite view. */
    expect_error("--zoom", "1e-300", "--zoom");
    expect_error("--eye", "1,2", "3 comma-separated");
    expect_error("--eye", "1,2,3,4", "3 comma-separated");
    expect_error("--bg", "2,0,0", "--bg");
    expect_error("--view", "30", "2 comma-separated");
    /* A list longer than the parser's buffer is refused, not cut short. */
    char long_bg[400];
    snprintf(long_bg, sizeof long_bg, "0,0,0.%0300d1e300", 0);
    expect_error("--bg", long_bg, "too long");
    expect_error("-i", "-1", "-i");
    expect_error("-i", "1.5", "integer");
    expect_error("--frames", "0", "--frames");
    expect_error("--volume-interleave", "maybe", "neither on nor off");
    expect_error("--filter", "box", "neither tent nor none");
    expect_error("--bogus", NULL, "unknown option '--bogus'");
    expect_error("--step", NULL, "--step needs a value");
    expect_error("extra.nrrd", NULL, "one volume only");
}

static void test_no_volume(void **state) {
    (void)state;
    ivr_options o;
    ivr_err err;
    char *argv[] = {"ivr", NULL};
    assert_int_equal(options_parse(1, argv, &o, &err), -1);
    assert_non_null(strstr(err.msg, "no volume"));
    char *argv2[] = {"ivr", "--list-devices", NULL};
    assert_int_equal(options_parse(2, argv2, &o, &err), 0);
    assert_true(o.list_devices);
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_defaults),
        cmocka_unit_test(test_every_flag),
        cmocka_unit_test(test_bad_flags),
        cmocka_unit_test(test_no_volume),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
