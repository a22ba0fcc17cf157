/* OpenDX grids as APBS writes them, built as text here: values with z
 * fastest come out x fastest, a grid whose deltas run along other axes is
 * put in x,y,z order, and bad files are refused with one message. */
#include "cv_test_util.h"

#include "cv_read.h"

static const int DIMS[3] = {5, 4, 3};

/* Appends printf output to a growing text. */
static void add(char **text, size_t *len, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(NULL, 0, fmt, ap);
    va_end(ap);
    *text = realloc(*text, *len + (size_t)n + 1);
    assert_non_null(*text);
    va_start(ap, fmt);
    vsnprintf(*text + *len, (size_t)n + 1, fmt, ap);
    va_end(ap);
    *len += (size_t)n;
}

/* Grid index k runs along world axis world_of[k]; `values` of them (all
 * when -1) follow the header, the last grid index fastest, three a line. */
static const char *write_dx(const char *name, const int world_of[3], const char *deltas,
                            const char *array_line, long values) {
    int counts[3];
    for (int k = 0; k < 3; k++)
        counts[k] = DIMS[world_of[k]];
    char *text = NULL;
    size_t len = 0;
    add(&text, &len, "# Data from APBS 3.0\n#\n# POTENTIAL (kT/e)\n#\n");
    add(&text, &len, "object 1 class gridpositions counts %d %d %d\n", counts[0], counts[1],
        counts[2]);
    add(&text, &len, "origin -1.000000e+00 -2.000000e+00 -3.000000e+00\n%s", deltas);
    add(&text, &len, "object 2 class gridconnections counts %d %d %d\n", counts[0], counts[1],
        counts[2]);
    add(&text, &len, array_line, counts[0] * counts[1] * counts[2]);
    long written = 0;
    int g[3];
    for (g[0] = 0; g[0] < counts[0]; g[0]++)
        for (g[1] = 0; g[1] < counts[1]; g[1]++)
            for (g[2] = 0; g[2] < counts[2]; g[2]++) {
                if (values >= 0 && written == values)
                    continue;
                int xyz[3];
                for (int k = 0; k < 3; k++)
                    xyz[world_of[k]] = g[k];
                add(&text, &len, "%.6e%c", (double)cvt_value(xyz[0], xyz[1], xyz[2]),
                    ++written % 3 ? ' ' : '\n');
            }
    add(&text, &len,
        "\nattribute \"dep\" string \"positions\"\n"
        "object \"regular positions regular connections\" class field\n"
        "component \"positions\" value 1\ncomponent \"connections\" value 2\n"
        "component \"data\" value 3\n");
    const char *path = cvt_path(name);
    cvt_write_text(path, text);
    free(text);
    return path;
}

static const int XYZ[3] = {0, 1, 2};
static const char *DELTAS = "delta 5.000000e-01 0.000000e+00 0.000000e+00\n"
                            "delta 0.000000e+00 1.500000e+00 0.000000e+00\n"
                            "delta 0.000000e+00 0.000000e+00 2.000000e+00\n";
static const char *ARRAY = "object 3 class array type double rank 0 items %d data follows\n";

static void check_geometry(const cv_volume *vol) {
    const double spacing[3] = {0.5, 1.5, 2}, origin[3] = {-1, -2, -3};
    cvt_check_aligned(vol, spacing, origin, 1e-9);
}

static void test_dx_apbs(void **state) {
    (void)state;
    cv_volume vol;
    cvt_read_ok(write_dx("pot.dx", XYZ, DELTAS, ARRAY, -1), &vol);
    cvt_check_values(&vol, DIMS);
    assert_int_equal(vol.type, CV_DOUBLE);
    check_geometry(&vol);
    /* z fastest in the file: its second value is voxel (0,0,1) */
    assert_float_equal(vol.data[5 * 4], cvt_value(0, 0, 1), 0);
    cv_volume_free(&vol);
}

/* Grid index 0 runs along y, 1 along z, 2 along x; float values; found by
 * content under another name. */
static void test_dx_permuted_deltas(void **state) {
    (void)state;
    const int world_of[3] = {1, 2, 0};
    const char *deltas = "delta 0 1.5 0\ndelta 0 0 2\ndelta 0.5 0 0\n";
    const char *array = "object 3 class array type float rank 0 items %d data follows\n";
    cv_volume vol;
    cvt_read_ok(write_dx("perm.txt", world_of, deltas, array, -1), &vol);
    cvt_check_values(&vol, DIMS);
    assert_int_equal(vol.type, CV_FLOAT);
    check_geometry(&vol);
    cv_volume_free(&vol);
}

static void expect_error(const char *path, const char *want) {
    cv_volume vol;
    ivr_err err = {0};
    assert_int_equal(cv_read(path, NULL, &vol, &err), -1);
    print_message("    %s\n", err.msg);
    assert_null(vol.data);
    assert_non_null(strstr(err.msg, path));
    if (!strstr(err.msg, want))
        fail_msg("message \"%s\" lacks \"%s\"", err.msg, want);
}

static void test_dx_oblique_refused(void **state) {
    (void)state;
    const char *deltas = "delta 0.5 0 0\ndelta 0.3 1.5 0\ndelta 0 0 2\n";
    expect_error(write_dx("oblique.dx", XYZ, deltas, ARRAY, -1),
                 "DX delta 2 (0.3 1.5 0) runs obliquely");
    expect_error(write_dx("neg.dx", XYZ, "delta -0.5 0 0\ndelta 0 1.5 0\ndelta 0 0 2\n", ARRAY, -1),
                 "must be a positive step");
    expect_error(
        write_dx("twice.dx", XYZ, "delta 0.5 0 0\ndelta 0 1.5 0\ndelta 0 0.1 0\n", ARRAY, -1),
        "two DX delta lines run along world y");
}

static void test_dx_truncated(void **state) {
    (void)state;
    expect_error(write_dx("short.dx", XYZ, DELTAS, ARRAY, 41),
                 "DX data holds 41 of 60 values, then \"attribute\"");
    const char *path = write_dx("cut.dx", XYZ, DELTAS, ARRAY, 41);
    FILE *f = fopen(path, "r+b");
    assert_non_null(f);
    char line[256];
    long keep = 0;
    while (fgets(line, sizeof line, f) && strncmp(line, "attribute", 9) != 0)
        keep = ftell(f);
    fclose(f);
    assert_int_equal(truncate(path, keep), 0);
    expect_error(path, "DX data ends after 41 of 60 values (truncated file?)");
    expect_error(write_dx("items.dx", XYZ, DELTAS,
                          "object 3 class array type double rank 0 items 59 data follows\n%.0d",
                          -1),
                 "DX array has 59 items, the 5x4x3 grid needs 60");
    cvt_write_text(cvt_path("nodata.dx"), "object 1 class gridpositions counts 2 2 2\n"
                                          "origin 0 0 0\n");
    expect_error(cvt_path("nodata.dx"), "DX file has no data array");
}

static void test_dx_bad_headers(void **state) {
    (void)state;
    expect_error(write_dx("two.dx", XYZ, "delta 0.5 0 0\ndelta 0 1.5 0\n", ARRAY, -1),
                 "DX file has 2 delta lines before its data, needs 3");
    expect_error(write_dx("vec.dx", XYZ, DELTAS,
                          "object 3 class array type float rank 1 shape 3 items %d data follows\n",
                          -1),
                 "DX array of rank 1 (vectors)");
    expect_error(write_dx("bin.dx", XYZ, DELTAS,
                          "object 3 class array type float rank 0 items %d msb ieee binary data "
                          "follows\n",
                          -1),
                 "binary DX data is not supported");
    expect_error(write_dx("cplx.dx", XYZ, DELTAS,
                          "object 3 class array type complex rank 0 items %d data follows\n", -1),
                 "unsupported DX array type complex");
    cvt_write_text(cvt_path("2d.dx"), "object 1 class gridpositions counts 4 4\n");
    expect_error(cvt_path("2d.dx"), "three sizes (a 3-D grid), got 2");
    cvt_write_text(cvt_path("junk.dx"), "object 1 class gridpositions counts 4 4 4\nhello\n");
    expect_error(cvt_path("junk.dx"), "unexpected DX line starting with \"hello\"");
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_dx_apbs),
        cmocka_unit_test(test_dx_permuted_deltas),
        cmocka_unit_test(test_dx_oblique_refused),
        cmocka_unit_test(test_dx_truncated),
        cmocka_unit_test(test_dx_bad_headers),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
