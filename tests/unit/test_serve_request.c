/* The frame protocol of --serve (host/front/serve_request.c): what a body sets,
 * what it may not, and the rank tint's pixels. */
#include <math.h>
#include <pthread.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "front/serve.h"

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

/* The pan: center [x, y, z] sets the point looked at (as --center); null
 * returns to the volume's centre; a later body without it keeps it. */
static void test_center(void **state) {
    (void)state;
    serve_request r = base();
    ivr_err err = {0};
    assert_int_equal(r.frame.has_center, 0);
    assert_int_equal(parse("{\"center\": [1.5, -2, 1e3]}", &r, &err), 0);
    assert_int_equal(r.frame.has_center, 1);
    assert_true(r.frame.center[0] == 1.5 && r.frame.center[1] == -2 && r.frame.center[2] == 1e3);
    assert_int_equal(parse("{\"zoom\": 2}", &r, &err), 0);
    assert_true(r.frame.has_center == 1 && r.frame.center[0] == 1.5 && r.frame.zoom == 2);
    assert_int_equal(parse("{\"center\": null}", &r, &err), 0);
    assert_true(r.frame.has_center == 0 && r.frame.center[0] == 0 && r.frame.center[2] == 0);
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
    refused("{\"tint_by\": \"node\"}", "\"tint_by\" must be");
    refused("{\"time\": -1}", "\"time\": -1 is outside");
    refused("{\"time\": 1.5}", "integer");
    refused("{\"center\": [1, 2]}", "\"center\" must be [x, y, z]");
    refused("{\"center\": 3}", "\"center\" must be [x, y, z]");
    refused("{\"center\": [1, \"2\", 3]}", "\"center\"[1] must be a number");
    refused("{\"center\": [1, 2, 1e10]}", "\"center\"[2] must be a number");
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
    serve_tint(&img, SERVE_TINT_RANK);
    for (int y = 0; y < 2; y++)
        for (int x = 0; x < 4; x++) {
            const unsigned char *p = rgb + 3 * (y * 4 + x);
            assert_memory_equal(p, rgb + 3 * (x % 2), 3);
            assert_true(p[0] || p[1] || p[2]);
        }
    assert_memory_not_equal(rgb, rgb + 3, 3);
}

/* Tint by group or by member: four ranks in two groups of two members
 * (i = 1), each rank one column of a 4 x 1 image. By group, ranks 0 and 1
 * share a colour, 2 and 3 another; by member, ranks 0 and 2 (member 0),
 * 1 and 3; by rank, all four differ. */
static void tint_four(int by, unsigned char rgb[12]) {
    memset(rgb, 0, 12);
    ivr_pixel_lattice lat[2] = {{.stride = {2, 1}, .offset = {0, 0}},
                                {.stride = {2, 1}, .offset = {1, 0}}};
    /* local ID, x0 y0 x1 y1 in the compact image (2 x 1 per member) */
    int tiles[4 * GATHER_HEADER_INTS] = {0};
    int rows[4][5] = {{0, 0, 0, 1, 1}, {1, 0, 0, 1, 1}, {0, 1, 0, 2, 1}, {1, 1, 0, 2, 1}};
    for (int q = 0; q < 4; q++)
        memcpy(tiles + GATHER_HEADER_INTS * q, rows[q], sizeof rows[q]);
    serve_image img = {.rgb = rgb,
                       .width = 4,
                       .height = 1,
                       .ranks = 4,
                       .tiles = tiles,
                       .lattice = lat,
                       .members = 2};
    serve_tint(&img, by);
}

static void test_tint_by(void **state) {
    (void)state;
    unsigned char rgb[12], c[3];
    /* screen x: rank 0 -> 0, rank 1 -> 1, rank 2 -> 2, rank 3 -> 3 */
    tint_four(SERVE_TINT_GROUP, rgb);
    assert_memory_equal(rgb, rgb + 3, 3);
    assert_memory_equal(rgb + 6, rgb + 9, 3);
    assert_memory_not_equal(rgb, rgb + 6, 3);
    serve_tint_colour(1, c);
    for (int k = 0; k < 3; k++)
        assert_int_equal(rgb[6 + k], (c[k] + 1) / 2);
    tint_four(SERVE_TINT_MEMBER, rgb);
    assert_memory_equal(rgb, rgb + 6, 3);
    assert_memory_equal(rgb + 3, rgb + 9, 3);
    assert_memory_not_equal(rgb, rgb + 3, 3);
    tint_four(SERVE_TINT_RANK, rgb);
    for (int a = 0; a < 4; a++)
        for (int b = a + 1; b < 4; b++)
            assert_memory_not_equal(rgb + 3 * a, rgb + 3 * b, 3);
}

/* The sample bound and what the refusal says fits: the named step and
 * size are the exact edges (one step rounding, one pixel, further fails). */
static void test_samples(void **state) {
    (void)state;
    serve_frame f = {.width = 200, .height = 100, .step = 0.5};
    assert_true(serve_frame_samples(&f, 70.2) == 200.0 * 100 * 141);
    serve_refusal why = {0};
    ivr_err err = {0};
    assert_int_equal(serve_check_samples(&f, 70.2, 200.0 * 100 * 141, &why, &err), 0);
    assert_null(why.limit);
    double budget = 1e6;
    assert_int_equal(serve_check_samples(&f, 70.2, budget, &why, &err), -1);
    assert_string_equal(why.limit, "serve-max-samples");
    assert_non_null(strstr(err.msg, "--serve-max-samples"));
    /* 1e6 / 20000 rays = 50 samples a ray: step 70.2 / 50 = 1.404, rounded
     * up to 3 digits as shown; 1.40 would take 51 */
    assert_true(fabs(why.step - 1.41) < 1e-12);
    serve_frame g = f;
    g.step = why.step;
    assert_true(serve_frame_samples(&g, 70.2) <= budget);
    g.step = why.step - 0.01;
    assert_true(serve_frame_samples(&g, 70.2) > budget);
    /* at step 0.5, 141 samples a ray: at most 7092 rays of shape 2:1 */
    assert_true(why.width > 0 && why.height > 0);
    assert_true((double)why.width * why.height * 141 <= budget);
    assert_true((double)(why.width + 2) * (why.height + 1) * 141 > budget);
    assert_true(abs(why.width - 2 * why.height) <= 1);
    /* No step fits when there are more rays than the budget has samples. */
    f.width = f.height = 8192;
    assert_int_equal(serve_check_samples(&f, 70.2, 1e7, &why, &err), -1);
    assert_true(why.step == 0);
    assert_non_null(strstr(err.msg, "no step fits this size"));
}

static void test_host_origin(void **state) {
    (void)state;
    assert_true(serve_host_ok("127.0.0.1:8642", "127.0.0.1", 8642));
    assert_true(serve_host_ok("LocalHost:8642", "127.0.0.1", 8642));
    assert_false(serve_host_ok("127.0.0.1:8643", "127.0.0.1", 8642));
    assert_false(serve_host_ok("127.0.0.1", "127.0.0.1", 8642));
    assert_true(serve_host_ok("127.0.0.1", "127.0.0.1", 80));
    assert_false(serve_host_ok("evil.example:8642", "127.0.0.1", 8642));
    assert_false(serve_host_ok("127.0.0.1.evil.example:8642", "127.0.0.1", 8642));
    assert_false(serve_host_ok(NULL, "127.0.0.1", 8642));
    assert_false(serve_host_ok("", "127.0.0.1", 8642));
    assert_false(serve_host_ok(":8642", "127.0.0.1", 8642));
    assert_false(serve_host_ok("127.0.0.1:86x2", "127.0.0.1", 8642));
    assert_false(serve_host_ok("127.0.0.1:", "127.0.0.1", 8642));
    /* A bind elsewhere: only its own address; any address: IPv4 literals. */
    assert_true(serve_host_ok("10.1.2.3:99", "10.1.2.3", 99));
    assert_false(serve_host_ok("localhost:99", "10.1.2.3", 99));
    assert_true(serve_host_ok("10.9.9.9:99", "0.0.0.0", 99));
    assert_true(serve_host_ok("localhost:99", "0.0.0.0", 99));
    assert_false(serve_host_ok("rebind.example:99", "0.0.0.0", 99));
    assert_false(serve_host_ok("1.2.3:99", "0.0.0.0", 99));
    assert_true(serve_origin_ok(NULL, "127.0.0.1:8642"));
    assert_true(serve_origin_ok("http://127.0.0.1:8642", "127.0.0.1:8642"));
    assert_false(serve_origin_ok("http://evil.example", "127.0.0.1:8642"));
    assert_false(serve_origin_ok("null", "127.0.0.1:8642"));
    assert_false(serve_origin_ok("https://127.0.0.1:8642", "127.0.0.1:8642"));
    assert_false(serve_origin_ok("http://127.0.0.1:8642.evil", "127.0.0.1:8642"));
    assert_true(serve_json_type("application/json"));
    assert_true(serve_json_type("Application/JSON; charset=utf-8"));
    assert_false(serve_json_type("text/plain"));
    assert_false(serve_json_type("application/jsonp"));
    assert_false(serve_json_type(NULL));
}

static void test_token(void **state) {
    (void)state;
    char token[SERVE_TOKEN_MAX + 1];
    ivr_err err = {0};
    const char *good = "  abcDEF0123456789-_.~\n";
    assert_int_equal(serve_token_parse(good, strlen(good), "t", token, &err), 0);
    assert_string_equal(token, "abcDEF0123456789-_.~");
    assert_int_equal(serve_token_parse("short", 5, "FILE", token, &err), -1);
    assert_non_null(strstr(err.msg, "FILE: the token has 5 characters; give 16 to 128"));
    const char *bad = "abcdefghijklmnop&q";
    assert_int_equal(serve_token_parse(bad, strlen(bad), "t", token, &err), -1);
    assert_non_null(strstr(err.msg, "character 17"));
    const char nul[] = "abcdefghijklmnop\0q";
    assert_int_equal(serve_token_parse(nul, sizeof nul - 1, "t", token, &err), -1);
    const char *lines = "abcdefghijklmnop\nqrstuvwxyzabcdefg";
    assert_int_equal(serve_token_parse(lines, strlen(lines), "t", token, &err), -1);
    char longer[SERVE_TOKEN_MAX + 2];
    memset(longer, 'a', sizeof longer);
    assert_int_equal(serve_token_parse(longer, sizeof longer, "t", token, &err), -1);
    assert_int_equal(serve_token_parse(longer, SERVE_TOKEN_MAX, "t", token, &err), 0);
}

/* Handler threads parse bodies at once: each preset comes out whole (the
 * parser once filled one static buffer, outside any lock). */
typedef struct {
    const char *name;
    int mismatches;
} preset_job;

static void *parse_presets(void *arg) {
    preset_job *job = arg;
    tf_function *want = malloc(sizeof *want), *got = malloc(sizeof *got);
    ivr_err err = {0};
    char body[96];
    snprintf(body, sizeof body, "{\"preset\": \"%s\"}", job->name);
    if (!want || !got || tf_preset(job->name, 0, 255, want, &err)) {
        job->mismatches = -1;
    } else {
        for (int i = 0; i < 300; i++) {
            serve_request r = base();
            if (parse(body, &r, &err)) {
                job->mismatches++;
                continue;
            }
            serve_frame_tf(&r.frame, got);
            int same = got->count == want->count;
            for (int p = 0; same && p < want->count; p++)
                same =
                    got->points[p].value == want->points[p].value &&
                    !memcmp(got->points[p].rgba, want->points[p].rgba, sizeof want->points[p].rgba);
            job->mismatches += !same;
        }
    }
    free(want);
    free(got);
    return NULL;
}

static void test_presets_threads(void **state) {
    (void)state;
    const char *const *names = tf_preset_names();
    preset_job jobs[4];
    pthread_t threads[4];
    int n = 0;
    for (; n < 4 && names[n]; n++) {
        jobs[n] = (preset_job){names[n], 0};
        assert_int_equal(pthread_create(&threads[n], NULL, parse_presets, &jobs[n]), 0);
    }
    assert_true(n >= 2);
    for (int i = 0; i < n; i++) {
        pthread_join(threads[i], NULL);
        if (jobs[i].mismatches)
            fail_msg("preset %s: %d of 300 parses wrong", jobs[i].name, jobs[i].mismatches);
    }
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_fields),          cmocka_unit_test(test_center),
        cmocka_unit_test(test_refused),         cmocka_unit_test(test_tint),
        cmocka_unit_test(test_tint_by),         cmocka_unit_test(test_samples),
        cmocka_unit_test(test_host_origin),     cmocka_unit_test(test_token),
        cmocka_unit_test(test_presets_threads),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
