/* MRC/CCP4 maps written byte by byte: each mode, both byte orders, axis
 * orders other than columns = x, ORIGIN against NXSTART, the extended
 * header, a skewed cell resampled; then the bad headers, each refused with
 * one message. */
#include "cv_test_util.h"

#include <math.h>

#include "cv_note.h"
#include "cv_orient.h"
#include "cv_read.h"

static const int DIMS[3] = {5, 4, 3};

typedef struct {
    int n[3]; /* columns, rows, sections */
    int mode;
    int start[3];
    int m[3];
    float cell[3];
    float angles[3];
    int map[3];
    int ispg;
    int nsymbt;
    float origin[3];
    int big_endian;
    int magic;    /* write "MAP " at word 53 (MRC2000 and later) */
    int no_stamp; /* leave the machine stamp zero, as old files do */
} mrc_spec;

/* 5x4x3 voxels, x along columns: voxel size 0.5, 1.5, 2. */
static mrc_spec mrc_default(int mode) {
    return (mrc_spec){.n = {5, 4, 3},
                      .mode = mode,
                      .m = {5, 4, 3},
                      .cell = {2.5f, 6, 6},
                      .angles = {90, 90, 90},
                      .map = {1, 2, 3},
                      .origin = {-1, -2, -3},
                      .magic = 1};
}

static void put_word(unsigned char *head, int word, const void *value, int big_endian) {
    unsigned char b[4];
    memcpy(b, value, 4);
    for (int i = 0; i < 4; i++)
        head[4 * word + i] = b[big_endian != cvt_host_big() ? 3 - i : i];
}

static void put_int(unsigned char *head, int word, int32_t v, int big) {
    put_word(head, word, &v, big);
}

static void put_float(unsigned char *head, int word, float v, int big) {
    put_word(head, word, &v, big);
}

static void mrc_header(const mrc_spec *s, unsigned char head[1024]) {
    memset(head, 0, 1024);
    int big = s->big_endian;
    for (int k = 0; k < 3; k++) {
        put_int(head, 0 + k, s->n[k], big);
        put_int(head, 4 + k, s->start[k], big);
        put_int(head, 7 + k, s->m[k], big);
        put_float(head, 10 + k, s->cell[k], big);
        put_float(head, 13 + k, s->angles[k], big);
        put_int(head, 16 + k, s->map[k], big);
        put_float(head, 49 + k, s->origin[k], big);
    }
    put_int(head, 3, s->mode, big);
    put_int(head, 22, s->ispg, big);
    put_int(head, 23, s->nsymbt, big);
    if (s->magic)
        memcpy(head + 208, "MAP ", 4);
    const unsigned char stamp[2][4] = {{0x44, 0x44, 0, 0}, {0x11, 0x11, 0, 0}};
    if (!s->no_stamp)
        memcpy(head + 212, stamp[big], 4);
}

/* Half-precision bits of a small non-negative integer (exact below 2048). */
static uint16_t half_of(int v) {
    if (v == 0)
        return 0;
    int e = 0;
    while ((1 << (e + 1)) <= v)
        e++;
    return (uint16_t)((e + 15) << 10 | ((v << 10 >> e) & 0x3ff));
}

/* The voxels in file order: file axis k runs along volume axis map[k]-1. */
static void *mrc_voxels(const mrc_spec *s, size_t *bytes) {
    size_t size = s->mode == 0 ? 1 : s->mode == 2 ? 4 : 2;
    size_t n = (size_t)s->n[0] * s->n[1] * s->n[2];
    unsigned char *buf = malloc(n * size), *p = buf;
    assert_non_null(buf);
    int i[3];
    for (i[2] = 0; i[2] < s->n[2]; i[2]++)
        for (i[1] = 0; i[1] < s->n[1]; i[1]++)
            for (i[0] = 0; i[0] < s->n[0]; i[0]++, p += size) {
                int xyz[3];
                for (int k = 0; k < 3; k++)
                    xyz[s->map[k] - 1] = i[k];
                int v = cvt_value(xyz[0], xyz[1], xyz[2]);
                int16_t i16 = (int16_t)v;
                uint16_t u16 = s->mode == 12 ? half_of(v) : (uint16_t)v;
                float f = (float)v;
                const void *src = s->mode == 1   ? (const void *)&i16
                                  : s->mode == 2 ? (const void *)&f
                                                 : (const void *)&u16;
                if (size == 1) {
                    *p = (unsigned char)v;
                    continue;
                }
                unsigned char b[4];
                memcpy(b, src, size);
                for (size_t j = 0; j < size; j++)
                    p[j] = b[s->big_endian != cvt_host_big() ? size - 1 - j : j];
            }
    *bytes = n * size;
    return buf;
}

static const char *write_mrc(const char *name, const mrc_spec *s) {
    const char *path = cvt_path(name);
    unsigned char head[1024];
    mrc_header(s, head);
    cvt_write(path, head, sizeof head, "wb");
    for (int i = 0; i < s->nsymbt; i++)
        cvt_append(path, "x", 1);
    size_t bytes;
    void *buf = mrc_voxels(s, &bytes);
    cvt_append(path, buf, bytes);
    free(buf);
    return path;
}

static void check_geometry(const cv_volume *vol, const double origin[3]) {
    const double spacing[3] = {0.5, 1.5, 2};
    cvt_check_aligned(vol, spacing, origin, 1e-6);
}

static void test_mrc_float_extended_header(void **state) {
    (void)state;
    mrc_spec s = mrc_default(2);
    s.nsymbt = 160;
    cv_volume vol;
    cvt_read_ok(write_mrc("f.mrc", &s), &vol);
    cvt_check_values(&vol, DIMS);
    assert_int_equal(vol.type, CV_FLOAT);
    check_geometry(&vol, (const double[3]){-1, -2, -3});
    cv_volume_free(&vol);
}

/* Columns along z, rows along x, sections along y; big-endian int16; no
 * ORIGIN, so the start indices (columns, rows, sections) give the origin. */
static void test_mrc_big_endian_permuted_nstart(void **state) {
    (void)state;
    mrc_spec s = mrc_default(1);
    s.big_endian = 1;
    memcpy(s.map, (int[3]){3, 1, 2}, sizeof s.map);
    memcpy(s.n, (int[3]){3, 5, 4}, sizeof s.n);
    memcpy(s.start, (int[3]){2, -4, 1}, sizeof s.start);
    memset(s.origin, 0, sizeof s.origin);
    cv_volume vol;
    cvt_read_ok(write_mrc("be.map", &s), &vol);
    cvt_check_values(&vol, DIMS);
    assert_int_equal(vol.type, CV_INT16);
    check_geometry(&vol, (const double[3]){-4 * 0.5, 1 * 1.5, 2 * 2.0});
    /* spot checks: volume (x,y,z) = file (column z, row x, section y) */
    assert_float_equal(vol.data[4 + 5 * (3 + 4 * 2)], cvt_value(4, 3, 2), 0);
    assert_float_equal(vol.data[1 + 5 * (0 + 4 * 2)], cvt_value(1, 0, 2), 0);
    cv_volume_free(&vol);
}

/* Sections along x, columns along y, rows along z (2,3,1), uint16; named
 * .dat: found by the "MAP " word. */
static void test_mrc_uint16_by_magic(void **state) {
    (void)state;
    mrc_spec s = mrc_default(6);
    memcpy(s.map, (int[3]){2, 3, 1}, sizeof s.map);
    memcpy(s.n, (int[3]){4, 3, 5}, sizeof s.n);
    cv_volume vol;
    cvt_read_ok(write_mrc("u16.dat", &s), &vol);
    cvt_check_values(&vol, DIMS);
    assert_int_equal(vol.type, CV_UINT16);
    check_geometry(&vol, (const double[3]){-1, -2, -3});
    cv_volume_free(&vol);
}

static void test_mrc_int8_and_float16(void **state) {
    (void)state;
    mrc_spec s = mrc_default(0);
    cv_volume vol;
    cvt_read_ok(write_mrc("i8.ccp4", &s), &vol);
    cvt_check_values(&vol, DIMS);
    assert_int_equal(vol.type, CV_INT8);
    cv_volume_free(&vol);
    s = mrc_default(12);
    s.big_endian = 1;
    cvt_read_ok(write_mrc("f16.mrc", &s), &vol);
    cvt_check_values(&vol, DIMS);
    assert_int_equal(vol.type, CV_FLOAT);
    cv_volume_free(&vol);
}

/* Without a machine stamp, the byte order that gives a sane mode and size. */
static void test_mrc_no_stamp(void **state) {
    (void)state;
    for (int big = 0; big < 2; big++) {
        mrc_spec s = mrc_default(2);
        s.big_endian = big;
        s.no_stamp = 1;
        cv_volume vol;
        cvt_read_ok(write_mrc("nostamp.mrc", &s), &vol);
        cvt_check_values(&vol, DIMS);
        check_geometry(&vol, (const double[3]){-1, -2, -3});
        cv_volume_free(&vol);
    }
}

/* Mode 0 bytes are signed, and a negative one reads negative. */
static void test_mrc_int8_negative(void **state) {
    (void)state;
    mrc_spec s = mrc_default(0);
    memcpy(s.n, (int[3]){2, 1, 1}, sizeof s.n);
    const char *path = cvt_path("neg.mrc");
    unsigned char head[1024];
    mrc_header(&s, head);
    cvt_write(path, head, sizeof head, "wb");
    cvt_append(path, "\xff\x80", 2);
    cv_volume vol;
    cvt_read_ok(path, &vol);
    assert_float_equal(vol.data[0], -1, 0);
    assert_float_equal(vol.data[1], -128, 0);
    cv_volume_free(&vol);
}

/* Fails with a message containing `want` (and the path), leaving no data. */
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

static void test_mrc_truncated(void **state) {
    (void)state;
    mrc_spec s = mrc_default(2);
    const char *path = write_mrc("short.mrc", &s);
    assert_int_equal(truncate(path, 1024 + 5 * 4 * 3 * 4 - 1), 0);
    expect_error(path, "data ends after 239 of 240 bytes");
    assert_int_equal(truncate(path, 1000), 0);
    expect_error(path, "MRC header ends after 1000 of 1024 bytes");
    s.nsymbt = 100000;
    unsigned char head[1024];
    mrc_header(&s, head);
    cvt_write(path, head, sizeof head, "wb");
    expect_error(path, "extended header (NSYMBT 100000 bytes) runs past the end");
}

static void test_mrc_bad_headers(void **state) {
    (void)state;
    mrc_spec s = mrc_default(2);
    s.n[1] = 0;
    expect_error(write_mrc("zero.mrc", &s), "bad MRC header: NX NY NZ = 5 0 3");
    s = mrc_default(2);
    memcpy(s.map, (int[3]){1, 3, 3}, sizeof s.map);
    expect_error(write_mrc("map.mrc", &s), "MAPC/MAPR/MAPS = 1,3,3 is not an order");
    s = mrc_default(2);
    s.angles[1] = 180;
    expect_error(write_mrc("flat.mrc", &s), "cell angles 90,180,90 (each must lie between 0");
    s = mrc_default(2);
    s.angles[0] = s.angles[1] = s.angles[2] = 120;
    expect_error(write_mrc("plane.mrc", &s), "cell angles 120,120,120 make no cell");
    s = mrc_default(2);
    s.ispg = 401;
    s.m[2] = 1;
    expect_error(write_mrc("stack.mrc", &s), "stack of 3 volumes");
    s = mrc_default(2);
    s.nsymbt = -4;
    expect_error(write_mrc("neg.mrc", &s), "NSYMBT -4 is negative");
}

/* A skewed cell: beta = 120 degrees (c leans back along -x), voxel steps
 * 0.5, 0.5, 1 along a, b, c, ORIGIN 1,2,3. Each voxel holds the linear
 * field SKEW_FIELD of its world position, which trilinear resampling
 * reproduces exactly wherever the output voxel lies inside the input. */
#define SKEW_FIELD(x, y, z) (2 * (x) + 3 * (y) - (z) + 5)
static const int SKEW_N[3] = {6, 5, 4};
static const double SKEW_O[3] = {1, 2, 3};

static const char *write_skewed_mrc_at(const int start[3], int with_origin) {
    mrc_spec s = mrc_default(2);
    memcpy(s.start, start, sizeof s.start);
    memcpy(s.n, SKEW_N, sizeof s.n);
    memcpy(s.m, SKEW_N, sizeof s.m);
    memcpy(s.cell, (float[3]){3, 2.5f, 4}, sizeof s.cell);
    s.angles[1] = 120;
    for (int w = 0; w < 3; w++)
        s.origin[w] = with_origin ? (float)SKEW_O[w] : 0;
    const char *path = cvt_path(with_origin ? "skew.mrc" : "skew-start.mrc");
    unsigned char head[1024];
    mrc_header(&s, head);
    cvt_write(path, head, sizeof head, "wb");
    const double cb = -0.5, sb = sqrt(0.75);
    for (int k = 0; k < SKEW_N[2]; k++)
        for (int j = 0; j < SKEW_N[1]; j++)
            for (int i = 0; i < SKEW_N[0]; i++) {
                double x = SKEW_O[0] + 0.5 * i + k * cb, y = SKEW_O[1] + 0.5 * j,
                       z = SKEW_O[2] + k * sb;
                float v = (float)SKEW_FIELD(x, y, z);
                cvt_append(path, &v, sizeof v);
            }
    return path;
}

static const char *write_skewed_mrc(void) {
    return write_skewed_mrc_at((const int[3]){0, 0, 0}, 1);
}

/* Whether world point p lies inside the skewed input's voxel centres. */
static int skew_inside(const double p[3]) {
    const double cb = -0.5, sb = sqrt(0.75), eps = 1e-6;
    double k = (p[2] - SKEW_O[2]) / sb;
    double i = (p[0] - SKEW_O[0] - k * cb) / 0.5, j = (p[1] - SKEW_O[1]) / 0.5;
    return i >= -eps && i <= SKEW_N[0] - 1 + eps && j >= -eps && j <= SKEW_N[1] - 1 + eps &&
           k >= -eps && k <= SKEW_N[2] - 1 + eps;
}

static void test_mrc_skewed_cell_resampled(void **state) {
    (void)state;
    const char *path = write_skewed_mrc();
    cv_volume vol;
    cvt_read_ok(path, &vol);
    cv_note_clear();
    ivr_err err = {0};
    if (cv_orient(&vol, CV_OBLIQUE_AUTO, &err) != 0)
        fail_msg("%s", err.msg);
    assert_non_null(strstr(cv_note_last(), "30 degrees off perpendicular (a sheared grid)"));
    /* The box of the voxel centres: x from 1 - 3 * 0.5 to 1 + 5 * 0.5, y 2..4,
     * z 3..3 + 3 sin(120); spacing 0.5, the smallest step. */
    const int dims[3] = {9, 5, 7};
    const double spacing[3] = {0.5, 0.5, 0.5}, origin[3] = {-0.5, 2, 3};
    for (int a = 0; a < 3; a++)
        assert_int_equal(vol.dims[a], dims[a]);
    cvt_check_aligned(&vol, spacing, origin, 1e-9);
    float lowest = (float)SKEW_FIELD(SKEW_O[0] + 3 * -0.5, SKEW_O[1], SKEW_O[2] + 3 * sqrt(0.75));
    size_t at = 0, inside = 0;
    for (int z = 0; z < dims[2]; z++)
        for (int y = 0; y < dims[1]; y++)
            for (int x = 0; x < dims[0]; x++, at++) {
                const double p[3] = {origin[0] + 0.5 * x, origin[1] + 0.5 * y, origin[2] + 0.5 * z};
                int in = skew_inside(p);
                double want = in ? SKEW_FIELD(p[0], p[1], p[2]) : lowest;
                inside += in;
                if (fabs(vol.data[at] - want) > 1e-4)
                    fail_msg("voxel (%d,%d,%d) = %.7g, want %.7g (%s)", x, y, z, vol.data[at], want,
                             in ? "inside" : "outside: the minimum");
            }
    assert_true(inside > 100 && inside < at);
    cv_volume_free(&vol);
}

/* --oblique refuse keeps the old refusal, naming the way out; the start
 * indices of a skewed cell. */
static void test_mrc_skewed_cell_refused(void **state) {
    (void)state;
    cv_volume vol;
    cvt_read_ok(write_skewed_mrc(), &vol);
    ivr_err err = {0};
    assert_int_equal(cv_orient(&vol, CV_OBLIQUE_REFUSE, &err), -1);
    print_message("    %s\n", err.msg);
    assert_non_null(strstr(err.msg, "index axis z runs 30 degrees off world axis +z (oblique, "
                                    "sheared: axes 30 degrees off perpendicular;"));
    assert_non_null(strstr(err.msg, "--oblique resample"));
    cv_volume_free(&vol);
    /* Without ORIGIN the start indices are voxel steps along the cell's
     * edges: 2 along a (0.5 each), 1 along c (-0.5, 0, sin 120). */
    cvt_read_ok(write_skewed_mrc_at((const int[3]){2, 0, 1}, 0), &vol);
    const double want[3] = {2 * 0.5 - 0.5, 0, sqrt(0.75)};
    for (int w = 0; w < 3; w++)
        assert_float_equal(vol.origin[w], want[w], 1e-6);
    cv_volume_free(&vol);
}

static void test_mrc_unsupported_modes(void **state) {
    (void)state;
    mrc_spec s = mrc_default(2);
    s.mode = 4;
    expect_error(write_mrc("complex.mrc", &s), "MRC mode 4 (complex values) is not supported");
    s.mode = 7;
    expect_error(write_mrc("seven.mrc", &s), "unsupported MRC mode 7");
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_mrc_float_extended_header),
        cmocka_unit_test(test_mrc_big_endian_permuted_nstart),
        cmocka_unit_test(test_mrc_uint16_by_magic),
        cmocka_unit_test(test_mrc_int8_and_float16),
        cmocka_unit_test(test_mrc_no_stamp),
        cmocka_unit_test(test_mrc_int8_negative),
        cmocka_unit_test(test_mrc_truncated),
        cmocka_unit_test(test_mrc_bad_headers),
        cmocka_unit_test(test_mrc_unsupported_modes),
        cmocka_unit_test(test_mrc_skewed_cell_resampled),
        cmocka_unit_test(test_mrc_skewed_cell_refused),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
