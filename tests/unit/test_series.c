/* The pure parts of time series (host/input/step_path.h, host/front/series.h): step
 * ranges and patterns, the steps a command line names (pattern, .txt list
 * with --steps picking lines, a movie of one volume), and the header check
 * every step passes before its voxels are read. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <cmocka.h>

#include "run/options.h"
#include "front/series.h"
#include "input/step_path.h"

static void test_ranges(void **state) {
    (void)state;
    step_range r;
    ivr_err err = {0};
    assert_int_equal(step_range_parse("--steps", "0:99", &r, &err), 0);
    assert_int_equal(step_range_count(&r), 100);
    assert_int_equal(step_range_parse("--steps", "3:10:4", &r, &err), 0);
    assert_int_equal(step_range_count(&r), 2); /* 3, 7 */
    assert_int_equal(step_range_at(&r, 1), 7);
    assert_int_equal(step_range_parse("--steps", "5:5", &r, &err), 0);
    assert_int_equal(step_range_count(&r), 1);
    const char *bad[] = {
        "", "5", "a:b", "-1:3", "1:-3", "1:3:", "1:3:x", "1:2:3:4", "+1:3", "1: 3", "0:3000000000"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        assert_int_equal(step_range_parse("--steps", bad[i], &r, &err), -1);
        assert_non_null(strstr(err.msg, "--steps"));
    }
}

static void test_patterns(void **state) {
    (void)state;
    ivr_err err = {0};
    char out[64];
    const char *good[] = {"run_%04d.nrrd", "%d", "a%%b_%i.nrrd", "s%-5u.nrrd", "x%+d"};
    for (size_t i = 0; i < sizeof good / sizeof good[0]; i++)
        assert_int_equal(step_pattern_check(good[i], &err), 0);
    assert_int_equal(step_pattern_format("run_%04d.nrrd", 12, out, sizeof out), 0);
    assert_string_equal(out, "run_0012.nrrd");
    assert_int_equal(step_pattern_format("a%%b_%i.nrrd", 7, out, sizeof out), 0);
    assert_string_equal(out, "a%b_7.nrrd");
    assert_int_equal(step_pattern_format("run_%04d.nrrd", 12, out, 8), -1); /* too long */
    const char *none[] = {"run.nrrd", "100%%.nrrd"};
    for (size_t i = 0; i < 2; i++) {
        assert_int_equal(step_pattern_check(none[i], &err), -1);
        assert_non_null(strstr(err.msg, "exactly one step number"));
        assert_false(step_pattern_has_conversion(none[i]));
    }
    const char *wrong[] = {"%s.nrrd", "%ld.nrrd", "%.3d", "%x", "%*d", "%"};
    for (size_t i = 0; i < sizeof wrong / sizeof wrong[0]; i++) {
        assert_int_equal(step_pattern_check(wrong[i], &err), -1);
        assert_non_null(strstr(err.msg, "%d, %i or %u"));
    }
    assert_int_equal(step_pattern_check("%d_%d", &err), -1);
    assert_non_null(strstr(err.msg, "it has 2"));
    assert_true(step_pattern_has_conversion("run_%04d"));
}

static char g_dir[256];

static const char *in_dir(const char *name) {
    static char path[512];
    snprintf(path, sizeof path, "%s/%s", g_dir, name);
    return path;
}

static int setup(void **state) {
    (void)state;
    snprintf(g_dir, sizeof g_dir, "/tmp/ivr-test-series-%ld", (long)getpid());
    char cmd[300];
    snprintf(cmd, sizeof cmd, "mkdir -p %s", g_dir);
    return system(cmd);
}

static int teardown(void **state) {
    (void)state;
    char cmd[300];
    snprintf(cmd, sizeof cmd, "rm -rf %s", g_dir);
    return system(cmd);
}

/* Parses argv into o and lists its steps. */
static int list_of(ivr_options *o, const char **argv, int argc, int *count, char ***paths,
                   long **numbers, ivr_err *err) {
    const char *args[12] = {"ivr"};
    for (int i = 0; i < argc; i++)
        args[i + 1] = argv[i];
    if (options_parse(argc + 1, (char **)args, o, err))
        return -1;
    int rc = series_list(o, count, paths, numbers, err);
    return rc;
}

static void free_list(int count, char **paths, long *numbers) {
    for (int k = 0; k < count; k++)
        free(paths[k]);
    free(paths);
    free(numbers);
}

static void test_lists(void **state) {
    (void)state;
    ivr_options o;
    ivr_err err = {0};
    int n;
    char **paths;
    long *numbers;
    /* A pattern: the steps' numbers and paths. */
    const char *a[] = {"d/run_%03d.nrrd", "--steps", "4:12:4"};
    assert_int_equal(list_of(&o, a, 3, &n, &paths, &numbers, &err), 0);
    assert_int_equal(n, 3);
    assert_string_equal(paths[2], "d/run_012.nrrd");
    assert_int_equal(numbers[1], 8);
    free_list(n, paths, numbers);
    options_free(&o);
    /* A list: relative paths from its folder, blank and '#' lines skipped,
     * --steps picking volumes 1..2 (0-based). */
    FILE *f = fopen(in_dir("steps.txt"), "w");
    assert_non_null(f);
    fputs("# a series\nfirst.nrrd\n\n   sub/second.nrrd \r\n/abs/third.nrrd\nfourth.nrrd", f);
    fclose(f);
    char list[512];
    snprintf(list, sizeof list, "%s", in_dir("steps.txt"));
    const char *b[] = {list};
    assert_int_equal(list_of(&o, b, 1, &n, &paths, &numbers, &err), 0);
    assert_int_equal(n, 4);
    assert_string_equal(paths[0], in_dir("first.nrrd"));
    assert_string_equal(paths[1], in_dir("sub/second.nrrd"));
    assert_string_equal(paths[2], "/abs/third.nrrd");
    assert_string_equal(paths[3], in_dir("fourth.nrrd"));
    free_list(n, paths, numbers);
    options_free(&o);
    const char *c[] = {list, "--steps", "1:2"};
    assert_int_equal(list_of(&o, c, 3, &n, &paths, &numbers, &err), 0);
    assert_true(n == 2 && numbers[0] == 1 && numbers[1] == 2);
    assert_string_equal(paths[1], "/abs/third.nrrd");
    free_list(n, paths, numbers);
    options_free(&o);
    const char *d[] = {list, "--steps", "2:4"};
    assert_int_equal(list_of(&o, d, 3, &n, &paths, &numbers, &err), -1);
    assert_non_null(strstr(err.msg, "lists 4 volumes (steps 0 to 3)"));
    options_free(&o);
    /* A movie of one volume is a series of one step; a plain volume none. */
    const char *e[] = {"v.nrrd", "-o", "m.mp4"};
    assert_int_equal(list_of(&o, e, 3, &n, &paths, &numbers, &err), 0);
    assert_true(n == 1 && !strcmp(paths[0], "v.nrrd"));
    free_list(n, paths, numbers);
    options_free(&o);
    const char *g[] = {"v.nrrd", "-o", "m.png"};
    assert_int_equal(list_of(&o, g, 3, &n, &paths, &numbers, &err), 0);
    assert_null(paths);
    options_free(&o);
    /* An empty list, a missing one, a pattern without a step number. */
    f = fopen(in_dir("empty.txt"), "w");
    fputs("# nothing\n\n", f);
    fclose(f);
    char empty[512];
    snprintf(empty, sizeof empty, "%s", in_dir("empty.txt"));
    const char *h[] = {empty};
    assert_int_equal(list_of(&o, h, 1, &n, &paths, &numbers, &err), -1);
    assert_non_null(strstr(err.msg, "names no volume"));
    options_free(&o);
    const char *i[] = {"nowhere/x.txt"};
    assert_int_equal(list_of(&o, i, 1, &n, &paths, &numbers, &err), -1);
    assert_non_null(strstr(err.msg, "cannot read the list of volumes"));
    options_free(&o);
    const char *j[] = {"run.nrrd", "--steps", "0:3"};
    assert_int_equal(list_of(&o, j, 3, &n, &paths, &numbers, &err), -1);
    assert_non_null(strstr(err.msg, "--steps 0:3: 'run.nrrd': a step pattern needs exactly one"));
    options_free(&o);
}

/* --frames: one a step by default, else a multiple of the steps. */
static void test_frames(void **state) {
    (void)state;
    ivr_options o;
    ivr_err err = {0};
    series *s = NULL;
    const char *a[] = {"ivr", "r_%d.nrrd", "--steps", "0:3", "--orbit", "90"};
    assert_int_equal(options_parse(6, (char **)a, &o, &err), 0);
    assert_int_equal(series_open(&o, 1, &s, &err), 0);
    assert_int_equal(o.frames, 4);
    assert_int_equal(series_steps(s), 4);
    assert_string_equal(series_path(s, 3), "r_3.nrrd");
    series_free(s);
    options_free(&o);
    const char *b[] = {"ivr", "r_%d.nrrd", "--steps", "0:3", "--frames", "12"};
    assert_int_equal(options_parse(6, (char **)b, &o, &err), 0);
    assert_int_equal(series_open(&o, 1, &s, &err), 0);
    assert_int_equal(o.frames, 12);
    series_free(s);
    options_free(&o);
    const char *c[] = {"ivr", "r_%d.nrrd", "--steps", "0:3", "--frames", "6"};
    assert_int_equal(options_parse(6, (char **)c, &o, &err), 0);
    assert_int_equal(series_open(&o, 1, &s, &err), -1);
    assert_non_null(strstr(err.msg, "--frames 6 is not a multiple of the series' 4 steps"));
    series_free(s);
    options_free(&o);
    const char *d[] = {"ivr", "r_%d.nrrd", "--steps", "2:2", "--orbit", "90"};
    assert_int_equal(options_parse(6, (char **)d, &o, &err), 0);
    assert_int_equal(series_open(&o, 1, &s, &err), -1);
    assert_non_null(strstr(err.msg, "--orbit turns the camera"));
    series_free(s);
    options_free(&o);
}

static ivr_volume_info info_of(int nx, ivr_voxel_type type, double sx, double ox) {
    ivr_volume_info v;
    memset(&v, 0, sizeof v);
    v.dims[0] = nx, v.dims[1] = 20, v.dims[2] = 30;
    v.type = type;
    v.spacing[0] = sx, v.spacing[1] = v.spacing[2] = 1;
    v.origin[0] = ox;
    snprintf(v.data_path, sizeof v.data_path, "step.nrrd");
    return v;
}

static void test_header_check(void **state) {
    (void)state;
    ivr_err err = {0};
    ivr_volume_info first = info_of(10, IVR_U8, 0.5, -2);
    ivr_volume_info same = info_of(10, IVR_U8, 0.5, -2);
    same.big_endian = 1, same.data_offset = 400; /* how the voxels are stored may differ */
    assert_int_equal(series_check_header(&first, &same, "first.nrrd", &err), 0);
    struct {
        ivr_volume_info v;
        const char *words;
    } bad[] = {
        {info_of(11, IVR_U8, 0.5, -2), "step.nrrd: dims 11x20x30, not the first step's 10x20x30 "
                                       "(first.nrrd)"},
        {info_of(10, IVR_U16, 0.5, -2), "voxel type uint16, not the first step's uint8"},
        {info_of(10, IVR_U8, 0.6, -2), "spacing 0.6,1,1, not the first step's 0.5,1,1"},
        {info_of(10, IVR_U8, 0.5, -1), "origin -1,0,0, not the first step's -2,0,0"},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        assert_int_equal(series_check_header(&first, &bad[i].v, "first.nrrd", &err), -1);
        if (!strstr(err.msg, bad[i].words))
            fail_msg("'%s' lacks '%s'", err.msg, bad[i].words);
    }
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_ranges),
        cmocka_unit_test(test_patterns),
        cmocka_unit_test_setup_teardown(test_lists, setup, teardown),
        cmocka_unit_test(test_frames),
        cmocka_unit_test(test_header_check),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
