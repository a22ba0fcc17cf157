/* Gaussian cube files written by hand: values in the file's order (first
 * axis slowest) put in x-fastest order, spacing and origin from the header
 * in the file's unit (Bohr, or Angstrom for negative counts), atoms and
 * orbital numbers skipped, axes along other world axes reordered, a sheared
 * grid resampled; then bad files, each refused with its message. Takes well
 * under a second. */
#include "cv_test_util.h"

#include "cv_note.h"
#include "cv_orient.h"

static const int DIMS[3] = {3, 2, 4};

/* A cube file: header text (lines 3 on, atoms included), then the test
 * values of DIMS with x slowest and z fastest, six to a line, and `extra`
 * (more text after the values). */
static const char *write_cube(const char *name, const char *header, int nvalues,
                              const char *extra) {
    const char *path = cvt_path(name);
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    fprintf(f, " written by test_convert_cube\n second comment line\n%s", header);
    int written = 0;
    for (int x = 0; x < DIMS[0]; x++)
        for (int y = 0; y < DIMS[1]; y++)
            for (int z = 0; z < DIMS[2]; z++)
                if (written < nvalues)
                    fprintf(f, " %12.5E%s", (double)cvt_value(x, y, z),
                            ++written % 6 == 0 ? "\n" : "");
    fprintf(f, "\n%s", extra);
    fclose(f);
    return path;
}

#define ALL (3 * 2 * 4)
#define ATOMS                                                                                      \
    "    8    8.000000    0.000000    0.000000    0.000000\n"                                      \
    "    1    1.000000    1.430000    0.000000    1.100000\n"

static void test_cube_bohr(void **state) {
    (void)state;
    cv_volume vol;
    cvt_read_ok(write_cube("h2o.cube",
                           "    2   -1.000000    2.000000    0.500000\n"
                           "    3    0.200000    0.000000    0.000000\n"
                           "    2    0.000000    0.300000    0.000000\n"
                           "    4    0.000000    0.000000    0.500000\n" ATOMS,
                           ALL, ""),
                &vol);
    cvt_check_values(&vol, DIMS);
    assert_int_equal(vol.type, CV_FLOAT);
    cvt_check_aligned(&vol, (const double[3]){0.2, 0.3, 0.5}, (const double[3]){-1, 2, 0.5}, 1e-12);
    assert_non_null(strstr(cv_note_last(), "in Bohr"));
    cv_volume_free(&vol);
}

/* Negative counts: Angstrom; NATOMS < 0: a line of orbital numbers (one
 * orbital) after the atoms; NVAL absent. */
static void test_cube_angstrom_orbital(void **state) {
    (void)state;
    cv_volume vol;
    cvt_read_ok(write_cube("mo.cube",
                           "   -2    0.000000    0.000000    0.000000\n"
                           "   -3    0.100000    0.000000    0.000000\n"
                           "   -2    0.000000    0.100000    0.000000\n"
                           "   -4    0.000000    0.000000    0.250000\n" ATOMS "    1   12\n",
                           ALL, ""),
                &vol);
    cvt_check_values(&vol, DIMS);
    cvt_check_aligned(&vol, (const double[3]){0.1, 0.1, 0.25}, (const double[3]){0, 0, 0}, 1e-12);
    assert_non_null(strstr(cv_note_last(), "in Angstrom"));
    cv_volume_free(&vol);
}

/* The first axis runs along world z, the third along world -x: after the
 * orientation world x is the file's third axis walked backwards. */
static void test_cube_axes_reordered(void **state) {
    (void)state;
    cv_volume vol;
    cvt_read_ok(write_cube("rot.cube",
                           "    0    0.000000    0.000000    0.000000    1\n"
                           "    3    0.000000    0.000000    0.200000\n"
                           "    2    0.000000    0.300000    0.000000\n"
                           "    4   -0.500000    0.000000    0.000000\n",
                           ALL, ""),
                &vol);
    ivr_err err = {0};
    if (cv_orient(&vol, CV_OBLIQUE_AUTO, &err) != 0)
        fail_msg("%s", err.msg);
    const int dims[3] = {4, 2, 3};
    for (int a = 0; a < 3; a++)
        assert_int_equal(vol.dims[a], dims[a]);
    cvt_check_aligned(&vol, (const double[3]){0.5, 0.3, 0.2}, (const double[3]){-1.5, 0, 0}, 1e-12);
    for (int z = 0; z < 3; z++)
        for (int y = 0; y < 2; y++)
            for (int x = 0; x < 4; x++)
                assert_float_equal(vol.data[x + 4 * (y + 2 * z)], cvt_value(z, y, 3 - x), 0);
    cv_volume_free(&vol);
}

/* Axes 60 degrees apart (a hexagonal cell): resampled, with the note. */
static void test_cube_sheared_resampled(void **state) {
    (void)state;
    cv_volume vol;
    cvt_read_ok(write_cube("hex.cube",
                           "    0    0.000000    0.000000    0.000000\n"
                           "    3    0.400000    0.000000    0.000000\n"
                           "    2    0.200000    0.346410    0.000000\n"
                           "    4    0.000000    0.000000    0.400000\n",
                           ALL, ""),
                &vol);
    cv_note_clear();
    ivr_err err = {0};
    if (cv_orient(&vol, CV_OBLIQUE_AUTO, &err) != 0)
        fail_msg("%s", err.msg);
    assert_true(cv_volume_aligned(&vol));
    assert_non_null(strstr(cv_note_last(), "30 degrees off perpendicular"));
    /* Spacing 0.4 everywhere, so voxel (0,0,z) is the input's voxel (0,0,z). */
    for (int z = 0; z < 4; z++)
        assert_float_equal(vol.data[(size_t)z * vol.dims[0] * vol.dims[1]], cvt_value(0, 0, z),
                           1e-5);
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

#define AXES "    3    0.2 0 0\n    2    0 0.3 0\n    4    0 0 0.5\n"

static void test_cube_bad(void **state) {
    (void)state;
    expect_error(write_cube("short.cube", "    0 0 0 0\n" AXES, ALL - 1, ""),
                 "ASCII data ends after 23 of 24 values");
    expect_error(write_cube("long.cube", "    0 0 0 0\n" AXES, ALL, "7.0\n"),
                 "more than the 3x2x4 = 24 values");
    expect_error(write_cube("mixed.cube",
                            "    0 0 0 0\n    3 0.2 0 0\n   -2 0 0.3 0\n    4 0 0 0.5\n", ALL, ""),
                 "the voxel counts' signs differ");
    expect_error(write_cube("nval.cube", "    0 0 0 0 2\n" AXES, ALL, ""),
                 "holds 2 values per grid point");
    expect_error(write_cube("orbs.cube", "   -2 0 0 0\n" AXES ATOMS "    2   12   13\n", ALL, ""),
                 "holds 2 values per grid point");
    expect_error(write_cube("zero.cube",
                            "    0 0 0 0\n    0 0.2 0 0\n    2 0 0.3 0\n    4 0 0 0.5\n", ALL, ""),
                 "line 4 must be N X Y Z");
    expect_error(write_cube("atoms.cube", "    5 0 0 0\n" AXES ATOMS, ALL, ""),
                 "bad cube atom line 3 of 5");
    expect_error(write_cube("words.cube", "  two 0 0 0\n" AXES, ALL, ""),
                 "line 3 must be NATOMS X0 Y0 Z0 [NVAL]");
    expect_error(write_cube("flat.cube",
                            "    0 0 0 0\n    3 0.2 0 0\n    2 0.4 0 0\n    4 0 0 0.5\n", ALL, ""),
                 "cube axis vectors: the axis directions do not span 3-D space");
    const char *path = cvt_path("empty.cube");
    cvt_write_text(path, "only a comment\n");
    expect_error(path, "cube file ends before its second comment line");
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_cube_bohr),
        cmocka_unit_test(test_cube_angstrom_orbital),
        cmocka_unit_test(test_cube_axes_reordered),
        cmocka_unit_test(test_cube_sheared_resampled),
        cmocka_unit_test(test_cube_bad),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
