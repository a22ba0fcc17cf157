/* Orientation: files with flipped, permuted and oblique index->world
 * mappings (NIfTI qform and sform, NRRD space directions and spacings,
 * MetaImage TransformMatrix) are read and reoriented so that every voxel
 * keeps the world position the file gives it. The expected affines are
 * written out by hand here, not taken from the reader. */
#include "cv_test_util.h"

#include <math.h>
#include <nifti2_io.h>
#include <teem/nrrd.h>

#include "cv_ops.h"
#include "cv_orient.h"
#include "cv_read.h"
#include "cv_write.h"

static const int DIMS[3] = {5, 4, 3};

/* The world affine a test file is written with: step[k] is the world
 * vector from one voxel centre to the next along file index axis k. */
typedef struct {
    double step[3][3];
    double origin[3];
} affine;

static void world_of(const affine *f, const double idx[3], double p[3]) {
    for (int w = 0; w < 3; w++) {
        p[w] = f->origin[w];
        for (int k = 0; k < 3; k++)
            p[w] += idx[k] * f->step[k][w];
    }
}

/* Every file voxel (i,j,k) lands on an output voxel centre at the world
 * point the file gives it, holding the file's value there. */
static void check_world_kept(const affine *f, const cv_volume *out) {
    assert_true(cv_volume_aligned(out));
    size_t n = (size_t)out->dims[0] * out->dims[1] * out->dims[2];
    assert_int_equal(n, (size_t)DIMS[0] * DIMS[1] * DIMS[2]);
    for (int k = 0; k < DIMS[2]; k++)
        for (int j = 0; j < DIMS[1]; j++)
            for (int i = 0; i < DIMS[0]; i++) {
                const double idx[3] = {i, j, k};
                double p[3];
                world_of(f, idx, p);
                size_t at = 0, stride = 1;
                for (int a = 0; a < 3; a++) {
                    assert_true(out->spacing[a] > 0);
                    double x = (p[a] - out->origin[a]) / out->spacing[a];
                    long r = lround(x);
                    if (fabs(x - r) > 1e-6 || r < 0 || r >= out->dims[a])
                        fail_msg("file voxel (%d,%d,%d) at world (%g,%g,%g) is not on the "
                                 "output grid (axis %d: %g)",
                                 i, j, k, p[0], p[1], p[2], a, x);
                    at += (size_t)r * stride;
                    stride *= (size_t)out->dims[a];
                }
                if (out->data[at] != (float)cvt_value(i, j, k))
                    fail_msg("file voxel (%d,%d,%d): output holds %g, want %d", i, j, k,
                             out->data[at], cvt_value(i, j, k));
            }
}

static void read_oriented(const char *path, cv_oblique mode, cv_volume *vol) {
    ivr_err err = {0};
    if (cv_read(path, NULL, vol, &err) != 0 || cv_orient(vol, mode, &err) != 0)
        fail_msg("%s: %s", path, err.msg);
}

/* The written header holds `space: NAME`. */
static void check_space_line(const cv_volume *vol, const char *file, const char *name) {
    const char *path = cvt_path(file);
    ivr_err err = {0};
    assert_int_equal(cv_write_nrrd(path, vol, 0, &err), 0);
    char head[1024] = {0}, want[128];
    FILE *f = fopen(path, "rb");
    assert_non_null(f);
    assert_true(fread(head, 1, sizeof head - 1, f) > 0);
    fclose(f);
    snprintf(want, sizeof want, "\nspace: %s\n", name);
    if (!strstr(head, want))
        fail_msg("%s lacks \"space: %s\":\n%s", file, name, head);
}

/* ---- NIfTI ---- */

typedef struct {
    double pixdim[3];
    double quatern[3]; /* b, c, d */
    double qfac;
    double qoffset[3];
    const double (*sform)[4]; /* 3 rows of srow_x/y/z, or NULL */
} nifti_geom;

static void write_nifti(const char *path, const nifti_geom *g) {
    int64_t d[8] = {3, DIMS[0], DIMS[1], DIMS[2], 1, 1, 1, 1};
    nifti_image *nim = nifti_make_new_nim(d, DT_INT16, 1);
    assert_non_null(nim);
    size_t bytes;
    void *buf = cvt_encode(DIMS, CV_INT16, cvt_host_big(), &bytes);
    memcpy(nim->data, buf, bytes);
    free(buf);
    nim->dx = nim->pixdim[1] = g->pixdim[0];
    nim->dy = nim->pixdim[2] = g->pixdim[1];
    nim->dz = nim->pixdim[3] = g->pixdim[2];
    nim->qform_code = NIFTI_XFORM_SCANNER_ANAT;
    nim->quatern_b = g->quatern[0];
    nim->quatern_c = g->quatern[1];
    nim->quatern_d = g->quatern[2];
    nim->qfac = g->qfac;
    nim->qoffset_x = g->qoffset[0];
    nim->qoffset_y = g->qoffset[1];
    nim->qoffset_z = g->qoffset[2];
    if (g->sform) {
        nim->sform_code = NIFTI_XFORM_ALIGNED_ANAT;
        for (int r = 0; r < 3; r++)
            for (int c = 0; c < 4; c++)
                nim->sto_xyz.m[r][c] = g->sform[r][c];
    }
    assert_int_equal(nifti_set_filenames(nim, path, 0, 1), 0);
    nim->nifti_type = NIFTI_FTYPE_NIFTI1_1;
    nifti_image_write(nim);
    nifti_image_free(nim);
}

/* The user's report: qfac = -1 and a 180 degree turn about z, so that
 * x = -2i + 32. The volume must come out with spacing +2 along x and its
 * first voxel where the file's last one along i was (x = 24), not mirrored. */
static void test_nifti_reported_mirror(void **state) {
    (void)state;
    const nifti_geom g = {{2, 0.75, 1.5}, {0, 0, 1}, -1, {32, 20, 3.5}, NULL};
    const char *path = cvt_path("report.nii");
    write_nifti(path, &g);
    cv_volume vol;
    read_oriented(path, CV_OBLIQUE_REFUSE, &vol);
    /* x = -2i + 32, y = -0.75j + 20, z = -1.5k + 3.5 */
    const affine f = {{{-2, 0, 0}, {0, -0.75, 0}, {0, 0, -1.5}}, {32, 20, 3.5}};
    check_world_kept(&f, &vol);
    assert_int_equal(vol.dims[0], 5);
    assert_float_equal(vol.spacing[0], 2, 1e-12);
    assert_float_equal(vol.spacing[1], 0.75, 1e-12);
    assert_float_equal(vol.spacing[2], 1.5, 1e-12);
    assert_float_equal(vol.origin[0], 24, 1e-9);
    assert_float_equal(vol.origin[1], 17.75, 1e-9);
    assert_float_equal(vol.origin[2], 0.5, 1e-9);
    /* World (24, 17.75, 0.5) is file voxel (4, 3, 2). */
    assert_true(vol.data[0] == (float)cvt_value(4, 3, 2));
    assert_int_equal(vol.space, CV_SPACE_RAS);
    check_space_line(&vol, "report.nrrd", "right-anterior-superior");
    cv_volume_free(&vol);
}

/* Both signs of qfac, with and without the 180 degree turn about z. */
static void test_nifti_qfac_signs(void **state) {
    (void)state;
    for (int turn = 0; turn < 2; turn++)
        for (int q = -1; q <= 1; q += 2) {
            const nifti_geom g = {{0.5, 0.75, 2}, {0, 0, turn}, q, {-10, 20, 3.5}, NULL};
            const char *path = cvt_path("qfac.nii");
            write_nifti(path, &g);
            double sxy = turn ? -1 : 1;
            const affine f = {{{0.5 * sxy, 0, 0}, {0, 0.75 * sxy, 0}, {0, 0, 2.0 * q}},
                              {-10, 20, 3.5}};
            cv_volume vol;
            read_oriented(path, CV_OBLIQUE_REFUSE, &vol);
            check_world_kept(&f, &vol);
            assert_float_equal(vol.origin[2], q > 0 ? 3.5 : 3.5 - 4, 1e-9);
            cv_volume_free(&vol);
        }
}

/* All eight sign combinations of a diagonal sform, which wins over the
 * (identity) qform. */
static void test_nifti_sform_signs(void **state) {
    (void)state;
    const double len[3] = {0.5, 0.75, 2};
    for (int signs = 0; signs < 8; signs++) {
        double s[4][4] = {{0}};
        affine f = {{{0}}, {7, -8, 9}};
        for (int k = 0; k < 3; k++) {
            double v = (signs >> k & 1) ? -len[k] : len[k];
            s[k][k] = v;
            s[k][3] = f.origin[k];
            f.step[k][k] = v;
        }
        const nifti_geom g = {{1, 1, 1}, {0, 0, 0}, 1, {100, 100, 100}, (const double(*)[4])s};
        const char *path = cvt_path("sform.nii");
        write_nifti(path, &g);
        cv_volume vol;
        read_oriented(path, CV_OBLIQUE_REFUSE, &vol);
        check_world_kept(&f, &vol);
        for (int k = 0; k < 3; k++) {
            assert_float_equal(vol.spacing[k], len[k], 1e-12);
            double last = f.origin[k] + (DIMS[k] - 1) * f.step[k][k];
            assert_float_equal(vol.origin[k], fmin(f.origin[k], last), 1e-9);
        }
        cv_volume_free(&vol);
    }
}

/* Index x along world -z, y along +x, z along -y: permuted and flipped. */
static void test_nifti_sform_permuted(void **state) {
    (void)state;
    const double s[3][4] = {{0, 0.75, 0, 1}, {0, 0, -2, 2}, {-0.5, 0, 0, 3}};
    const nifti_geom g = {{1, 1, 1}, {0, 0, 0}, 1, {0, 0, 0}, s};
    const char *path = cvt_path("perm.nii");
    write_nifti(path, &g);
    const affine f = {{{0, 0, -0.5}, {0.75, 0, 0}, {0, -2, 0}}, {1, 2, 3}};
    cv_volume vol;
    read_oriented(path, CV_OBLIQUE_REFUSE, &vol);
    check_world_kept(&f, &vol);
    assert_int_equal(vol.dims[0], 4); /* world x is file j */
    assert_int_equal(vol.dims[1], 3);
    assert_int_equal(vol.dims[2], 5);
    assert_float_equal(vol.spacing[0], 0.75, 1e-12);
    assert_float_equal(vol.spacing[1], 2, 1e-12);
    assert_float_equal(vol.spacing[2], 0.5, 1e-12);
    assert_float_equal(vol.origin[0], 1, 1e-12);
    assert_float_equal(vol.origin[1], 2 - 4, 1e-12);
    assert_float_equal(vol.origin[2], 3 - 2, 1e-12);
    cv_volume_free(&vol);
}

/* 35 degrees about z with y and z flipped. */
static const double TILT = 35 * 3.14159265358979323846 / 180;

static affine oblique_affine(void) {
    double c = cos(TILT), s = sin(TILT);
    affine f = {{{0.5 * c, 0.5 * s, 0}, {0.75 * s, -0.75 * c, 0}, {0, 0, -2}}, {5, -3, 7}};
    return f;
}

static const char *write_oblique_nifti(void) {
    affine f = oblique_affine();
    double s[3][4];
    for (int w = 0; w < 3; w++) {
        for (int k = 0; k < 3; k++)
            s[w][k] = f.step[k][w];
        s[w][3] = f.origin[w];
    }
    const nifti_geom g = {{0.5, 0.75, 2}, {0, 0, 0}, 1, {0, 0, 0}, s};
    const char *path = cvt_path("oblique.nii");
    write_nifti(path, &g);
    return path;
}

static void test_nifti_oblique_refused(void **state) {
    (void)state;
    const char *path = write_oblique_nifti();
    cv_volume vol;
    ivr_err err = {0};
    assert_int_equal(cv_read(path, NULL, &vol, &err), 0);
    assert_int_equal(cv_orient(&vol, CV_OBLIQUE_REFUSE, &err), -1);
    assert_non_null(strstr(err.msg, "oblique"));
    assert_non_null(strstr(err.msg, "--oblique resample"));
    assert_non_null(strstr(err.msg, "--oblique nearest"));
    assert_non_null(strstr(err.msg, "35 degrees"));
    cv_volume_free(&vol);
}

/* Nearest: axes snap to +x, -y, -z about the volume's centre, which stays. */
static void test_nifti_oblique_nearest(void **state) {
    (void)state;
    const char *path = write_oblique_nifti();
    cv_volume vol;
    read_oriented(path, CV_OBLIQUE_NEAREST, &vol);
    affine f = oblique_affine();
    const double mid[3] = {2, 1.5, 1};
    double centre[3];
    world_of(&f, mid, centre);
    const double len[3] = {0.5, 0.75, 2};
    for (int a = 0; a < 3; a++) {
        assert_int_equal(vol.dims[a], DIMS[a]);
        assert_float_equal(vol.spacing[a], len[a], 1e-12);
        assert_float_equal(vol.origin[a], centre[a] - mid[a] * len[a], 1e-9);
    }
    for (int z = 0; z < 3; z++)
        for (int y = 0; y < 4; y++)
            for (int x = 0; x < 5; x++)
                assert_true(vol.data[x + 5 * (y + 4 * z)] == (float)cvt_value(x, 3 - y, 2 - z));
    cv_volume_free(&vol);
}

/* Resample: the file's values are linear in the index (i + 3j + 7k), so
 * trilinear interpolation reproduces them exactly at every grid point
 * inside the rotated box; outside it holds the minimum, 0. */
static void test_nifti_oblique_resample(void **state) {
    (void)state;
    const char *path = write_oblique_nifti();
    cv_volume vol;
    read_oriented(path, CV_OBLIQUE_RESAMPLE, &vol);
    affine f = oblique_affine();
    double lo[3], hi[3];
    for (int w = 0; w < 3; w++)
        lo[w] = hi[w] = f.origin[w];
    for (int corner = 0; corner < 8; corner++) {
        const double idx[3] = {(corner & 1) * 4.0, (corner >> 1 & 1) * 3.0, (corner >> 2) * 2.0};
        double p[3];
        world_of(&f, idx, p);
        for (int w = 0; w < 3; w++) {
            lo[w] = fmin(lo[w], p[w]);
            hi[w] = fmax(hi[w], p[w]);
        }
    }
    for (int a = 0; a < 3; a++) {
        assert_float_equal(vol.spacing[a], 0.5, 1e-12);
        assert_float_equal(vol.origin[a], lo[a], 1e-9);
        assert_int_equal(vol.dims[a], (int)ceil((hi[a] - lo[a]) / 0.5 - 1e-9) + 1);
    }
    double c = cos(TILT), s = sin(TILT);
    int inside = 0, outside = 0;
    size_t at = 0;
    for (int z = 0; z < vol.dims[2]; z++)
        for (int y = 0; y < vol.dims[1]; y++)
            for (int x = 0; x < vol.dims[0]; x++, at++) {
                double d[3] = {lo[0] + 0.5 * x - 5, lo[1] + 0.5 * y + 3, lo[2] + 0.5 * z - 7};
                /* Inverse of the rotation, then the steps' lengths. */
                double u[3] = {(c * d[0] + s * d[1]) / 0.5, (s * d[0] - c * d[1]) / 0.75,
                               -d[2] / 2};
                int in = 1, out = 0;
                for (int k = 0; k < 3; k++) {
                    in &= u[k] > 1e-3 && u[k] < DIMS[k] - 1 - 1e-3;
                    out |= u[k] < -1e-3 || u[k] > DIMS[k] - 1 + 1e-3;
                }
                if (in) {
                    inside++;
                    assert_float_equal(vol.data[at], u[0] + 3 * u[1] + 7 * u[2], 1e-3);
                } else if (out) {
                    outside++;
                    assert_true(vol.data[at] == 0.0f);
                }
            }
    assert_true(inside > 20 && outside > 20);
    cv_volume_free(&vol);
}

/* A sform whose axes are within the tolerance of the world axes is snapped
 * silently; one just outside it is refused. */
static void test_nifti_tolerance(void **state) {
    (void)state;
    const double tilts[2] = {0.5 * CV_OBLIQUE_TOL, 2 * CV_OBLIQUE_TOL};
    for (int t = 0; t < 2; t++) {
        double c = cos(tilts[t]), s = sin(tilts[t]);
        const double m[3][4] = {
            {0.5 * c, -0.75 * s, 0, 0}, {0.5 * s, 0.75 * c, 0, 0}, {0, 0, 2, 0}};
        const nifti_geom g = {{1, 1, 1}, {0, 0, 0}, 1, {0, 0, 0}, m};
        const char *path = cvt_path("tilt.nii");
        write_nifti(path, &g);
        cv_volume vol;
        ivr_err err = {0};
        assert_int_equal(cv_read(path, NULL, &vol, &err), 0);
        assert_int_equal(cv_orient(&vol, CV_OBLIQUE_REFUSE, &err), t == 0 ? 0 : -1);
        if (t == 0) {
            assert_true(cv_volume_aligned(&vol));
            cvt_check_values(&vol, DIMS);
        }
        cv_volume_free(&vol);
    }
}

/* ---- NRRD ---- */

static void save_nrrd(const char *path, int space, const double dirs[3][3],
                      const double origin[3]) {
    size_t bytes;
    void *buf = cvt_encode(DIMS, CV_INT16, cvt_host_big(), &bytes);
    Nrrd *n = nrrdNew();
    size_t sizes[3] = {DIMS[0], DIMS[1], DIMS[2]};
    assert_int_equal(nrrdWrap_nva(n, buf, nrrdTypeShort, 3, sizes), 0);
    assert_int_equal(nrrdSpaceSet(n, space), 0);
    assert_int_equal(nrrdSpaceOriginSet(n, (double *)origin), 0);
    double sd[NRRD_DIM_MAX][NRRD_SPACE_DIM_MAX] = {{0}};
    for (int k = 0; k < 3; k++)
        for (int w = 0; w < 3; w++)
            sd[k][w] = dirs[k][w];
    nrrdAxisInfoSet_nva(n, nrrdAxisInfoSpaceDirection, sd);
    assert_int_equal(nrrdSave(path, n, NULL), 0);
    nrrdNix(n);
    free(buf);
}

/* LPS space, axis x along -y, y along +z, z along -x. */
static void test_nrrd_permuted_flipped(void **state) {
    (void)state;
    const affine f = {{{0, -1.5, 0}, {0, 0, 0.5}, {-2, 0, 0}}, {1, 2, 3}};
    save_nrrd(cvt_path("pf.nrrd"), nrrdSpaceLeftPosteriorSuperior, f.step, f.origin);
    cv_volume vol;
    read_oriented(cvt_path("pf.nrrd"), CV_OBLIQUE_REFUSE, &vol);
    check_world_kept(&f, &vol);
    assert_int_equal(vol.dims[0], 3);
    assert_int_equal(vol.dims[1], 5);
    assert_int_equal(vol.dims[2], 4);
    assert_float_equal(vol.origin[0], 1 - 4, 1e-12);
    assert_float_equal(vol.origin[1], 2 - 6, 1e-12);
    assert_float_equal(vol.origin[2], 3, 1e-12);
    assert_int_equal(vol.space, CV_SPACE_LPS);
    check_space_line(&vol, "pf-out.nrrd", "left-posterior-superior");
    cv_volume_free(&vol);
}

/* LAS is written as RAS: world x changes sign, so index x along LAS +x
 * runs along RAS -x. */
static void test_nrrd_las_becomes_ras(void **state) {
    (void)state;
    const double dirs[3][3] = {{0.5, 0, 0}, {0, 1.5, 0}, {0, 0, 2}};
    const double origin[3] = {10, 20, 30};
    save_nrrd(cvt_path("las.nrrd"), nrrdSpaceLeftAnteriorSuperior, dirs, origin);
    const affine ras = {{{-0.5, 0, 0}, {0, 1.5, 0}, {0, 0, 2}}, {-10, 20, 30}};
    cv_volume vol;
    read_oriented(cvt_path("las.nrrd"), CV_OBLIQUE_REFUSE, &vol);
    check_world_kept(&ras, &vol);
    assert_int_equal(vol.space, CV_SPACE_RAS);
    assert_float_equal(vol.origin[0], -12, 1e-12);
    cv_volume_free(&vol);
}

/* No space: a negative spacing walks towards -axis from the axis min. */
static void test_nrrd_negative_spacing(void **state) {
    (void)state;
    const char *path = cvt_path("negsp.nrrd");
    char head[256];
    snprintf(head, sizeof head,
             "NRRD0004\ntype: short\ndimension: 3\nsizes: 5 4 3\nendian: %s\n"
             "spacings: 1 -2 0.5\naxis mins: 0 10 0\nencoding: raw\n\n",
             cvt_host_big() ? "big" : "little");
    size_t bytes;
    void *buf = cvt_encode(DIMS, CV_INT16, cvt_host_big(), &bytes);
    cvt_write_text(path, head);
    cvt_append(path, buf, bytes);
    free(buf);
    const affine f = {{{1, 0, 0}, {0, -2, 0}, {0, 0, 0.5}}, {0, 10, 0}};
    cv_volume vol;
    read_oriented(path, CV_OBLIQUE_REFUSE, &vol);
    check_world_kept(&f, &vol);
    assert_float_equal(vol.origin[1], 4, 1e-12);
    assert_int_equal(vol.space, CV_SPACE_RIGHT_HANDED);
    check_space_line(&vol, "negsp-out.nrrd", "3D-right-handed");
    cv_volume_free(&vol);
}

static void test_nrrd_oblique_and_degenerate(void **state) {
    (void)state;
    const double oblique[3][3] = {{0.5, 0.1, 0}, {0, 1.5, 0}, {0, 0, 2}};
    const double origin[3] = {0, 0, 0};
    save_nrrd(cvt_path("ob.nrrd"), nrrdSpace3DRightHanded, oblique, origin);
    cv_volume vol;
    ivr_err err = {0};
    assert_int_equal(cv_read(cvt_path("ob.nrrd"), NULL, &vol, &err), 0);
    assert_int_equal(cv_orient(&vol, CV_OBLIQUE_REFUSE, &err), -1);
    assert_non_null(strstr(err.msg, "index axis x"));
    assert_non_null(strstr(err.msg, "--oblique"));
    cv_volume_free(&vol);
    const double flat[3][3] = {{1, 0, 0}, {2, 0, 0}, {0, 0, 1}};
    save_nrrd(cvt_path("flat.nrrd"), nrrdSpace3DRightHanded, flat, origin);
    assert_int_equal(cv_read(cvt_path("flat.nrrd"), NULL, &vol, &err), -1);
    assert_non_null(strstr(err.msg, "same direction"));
    assert_null(vol.data);
}

/* ---- MetaImage ---- */

/* Rows of TransformMatrix: index x along -y, y along +z, z along +x (LPS). */
static void test_meta_transform_matrix(void **state) {
    (void)state;
    const char *path = cvt_path("m.mha");
    char head[512];
    snprintf(head, sizeof head,
             "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = %s\n"
             "TransformMatrix = 0 -1 0 0 0 1 1 0 0\nOffset = -1 -2 -3\n"
             "AnatomicalOrientation = PSR\nDimSize = 5 4 3\nElementSpacing = 0.5 1.5 2\n"
             "ElementType = MET_SHORT\nElementDataFile = LOCAL\n",
             cvt_host_big() ? "True" : "False");
    size_t bytes;
    void *buf = cvt_encode(DIMS, CV_INT16, cvt_host_big(), &bytes);
    cvt_write_text(path, head);
    cvt_append(path, buf, bytes);
    free(buf);
    const affine f = {{{0, -0.5, 0}, {0, 0, 1.5}, {2, 0, 0}}, {-1, -2, -3}};
    cv_volume vol;
    read_oriented(path, CV_OBLIQUE_REFUSE, &vol);
    check_world_kept(&f, &vol);
    assert_float_equal(vol.spacing[0], 2, 1e-12);
    assert_float_equal(vol.spacing[1], 0.5, 1e-12);
    assert_float_equal(vol.spacing[2], 1.5, 1e-12);
    assert_float_equal(vol.origin[1], -4, 1e-12);
    assert_int_equal(vol.space, CV_SPACE_LPS);
    check_space_line(&vol, "m-out.nrrd", "left-posterior-superior");
    cv_volume_free(&vol);
}

/* ---- the user's operations come after the orientation ---- */

/* --permute and --flip act on the reoriented axes: after reorienting the
 * permuted NRRD, --flip x mirrors world x, whatever file axis that was. */
static void test_user_ops_after_orientation(void **state) {
    (void)state;
    const affine f = {{{0, -1.5, 0}, {0, 0, 0.5}, {-2, 0, 0}}, {1, 2, 3}};
    save_nrrd(cvt_path("ops.nrrd"), nrrdSpaceLeftPosteriorSuperior, f.step, f.origin);
    cv_volume vol;
    read_oriented(cvt_path("ops.nrrd"), CV_OBLIQUE_REFUSE, &vol);
    float first = vol.data[0], last_x = vol.data[vol.dims[0] - 1];
    cv_flip(&vol, 0);
    assert_true(vol.data[0] == last_x && vol.data[vol.dims[0] - 1] == first);
    const int perm[3] = {1, 0, 2};
    assert_int_equal(cv_permute(&vol, perm, NULL), 0);
    assert_int_equal(vol.dims[0], 5);
    assert_int_equal(vol.dims[1], 3);
    assert_true(cv_volume_aligned(&vol));
    cv_volume_free(&vol);
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_nifti_reported_mirror),
        cmocka_unit_test(test_nifti_qfac_signs),
        cmocka_unit_test(test_nifti_sform_signs),
        cmocka_unit_test(test_nifti_sform_permuted),
        cmocka_unit_test(test_nifti_oblique_refused),
        cmocka_unit_test(test_nifti_oblique_nearest),
        cmocka_unit_test(test_nifti_oblique_resample),
        cmocka_unit_test(test_nifti_tolerance),
        cmocka_unit_test(test_nrrd_permuted_flipped),
        cmocka_unit_test(test_nrrd_las_becomes_ras),
        cmocka_unit_test(test_nrrd_negative_spacing),
        cmocka_unit_test(test_nrrd_oblique_and_degenerate),
        cmocka_unit_test(test_meta_transform_matrix),
        cmocka_unit_test(test_user_ops_after_orientation),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
