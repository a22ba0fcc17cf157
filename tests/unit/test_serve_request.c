/* The frame protocol of --serve (host/serve_request.c): what a body sets,
 * what it may not, and the rank tint's pixels. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "serve.h"

static serve_request base(void) {
    serve_request r = {0};
    r.frame =
        (serve_frame){.width = 64, .height = 48, .shade = 1, .step = 0.5, .zoom = 1, .points = 1};
    r.quality = 85;
    return r;
}

static int parse(const char *body, serve_request *r, ivr_err *err) {
    return serve_parse_request(body, strlen(body), 0, 255, NULL, r, err);
}

/* Fields left out keep the base; a preset gives exactly tf_preset's points. */
static void test_fields(void **state) {
    (void)state;
    serve_request r = base();
    ivr_err err = {0};
    assert_int_equal(parse("{\"azimuth\": 30, \"height\": 100, \"shade\": false, \"preset\": "
                           "\"hot\", \"format\": \"jpeg\", \"quality\": 60}",
                           &r, &err),
                     0);
    assert_true(r.frame.azimuth == 30 && r.frame.height == 100 && r.frame.width == 64);
    assert_true(r.frame.shade == 0 && r.frame.step == 0.5 && r.format == SERVE_JPEG);
    assert_int_equal(r.quality, 60);
    static tf_function want, got;
    assert_int_equal(tf_preset("hot", 0, 255, &want, &err), 0);
    serve_frame_tf(&r.frame, &got);
    assert_int_equal(got.count, want.count);
    for (int p = 0; p < want.count; p++) {
        assert_true(got.points[p].value == want.points[p].value);
        assert_memory_equal(got.points[p].rgba, want.points[p].rgba, sizeof want.points[p].rgba);
    }
    assert_int_equal(parse("{\"points\": [[0, 0, 0, 0, 0], [10, 1, 0.5, 0, 0.25]]}", &r, &err), 0);
    assert_true(r.frame.points == 2 && r.frame.tf[1][0] == 10 && r.frame.tf[1][4] == 0.25);
    /* A series' step for the time slider (the driver checks the count). */
    assert_int_equal(r.frame.time, 0);
    assert_int_equal(parse("{\"time\": 3}", &r, &err), 0);
    assert_true(r.frame.time == 3 && r.frame.points == 2);
}

static void refused(const char *body, const char *words) {
    serve_request r = base();
    ivr_err err = {0};
    assert_int_equal(parse(body, &r, &err), -1);
    if (!strstr(err.msg, words))
        fail_msg("'%s': message '%s' lacks '%s'", body, err.msg, words);
}

static void test_refused(void **state) {
    (void)state;
    refused("{", "not JSON");
    refused("[]", "JSON object");
    refused("{\"colour\": 1}", "unknown field \"colour\"");
    refused("{\"width\": 8193}", "outside [1, 8192]");
    refused("{\"width\": 10.5}", "integer");
    refused("{\"step\": 0}", "outside (0, 1000]");
    refused("{\"zoom\": \"2\"}", "must be a number");
    refused("{\"shade\": 1}", "true or false");
    refused("{\"preset\": \"nope\"}", "no preset named");
    refused("{\"points\": []}", "array of 1 to 64");
    refused("{\"points\": [[1, 0, 0, 0, 0], [1, 0, 0, 0, 0]]}", "must ascend");
    refused("{\"points\": [[1, 0, 0, 2, 0]]}", "in [0, 1]");
    refused("{\"preset\": \"hot\", \"points\": [[1, 0, 0, 0, 0]]}", "one \"preset\" or");
    refused("{\"format\": \"gif\"}", "\"png\" or \"jpeg\"");
    refused("{\"time\": -1}", "\"time\": -1 is outside");
    refused("{\"time\": 1.5}", "integer");
    char big[SERVE_MAX_BODY + 2];
    memset(big, ' ', sizeof big - 1);
    big[sizeof big - 1] = 0;
    refused(big, "larger than");
}

/* Two ranks of one group (i = 1) with columns interleaved: rank 0 has the
 * even columns, rank 1 the odd ones; each gets its own colour. */
static void test_tint(void **state) {
    (void)state;
    unsigned char rgb[4 * 2 * 3];
    memset(rgb, 0, sizeof rgb);
    ivr_pixel_lattice lat[2] = {{.stride = {2, 1}, .offset = {0, 0}},
                                {.stride = {2, 1}, .offset = {1, 0}}};
    int tiles[2 * GATHER_HEADER_INTS] = {0, 0, 0, 2, 2, 1, 1, 0, 0, 2, 2, 1};
    serve_image img = {
        .rgb = rgb, .width = 4, .height = 2, .ranks = 2, .tiles = tiles, .lattice = lat};
    serve_tint(&img);
    for (int y = 0; y < 2; y++)
        for (int x = 0; x < 4; x++) {
            const unsigned char *p = rgb + 3 * (y * 4 + x);
            assert_memory_equal(p, rgb + 3 * (x % 2), 3);
            assert_true(p[0] || p[1] || p[2]);
        }
    assert_memory_not_equal(rgb, rgb + 3, 3);
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_fields),
        cmocka_unit_test(test_refused),
        cmocka_unit_test(test_tint),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
