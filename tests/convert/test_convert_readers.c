/* Every input format, from small files written here with the formats' own
 * libraries (nifticlib, Teem, zlib) or byte by byte: same voxels, right
 * geometry. */
#include "cv_test_util.h"

#include <nifti2_io.h>
#include <teem/nrrd.h>
#include <zlib.h>

#include "cv_read.h"

static const int DIMS[3] = {5, 4, 3};

/* ---- NIfTI ---- */

/* nifticlib 3.0.1's nifti_image_write leaves the header out of a NIfTI-2
 * file, so the library fills the header and we write it: header, the
 * 4-byte extension flag, then the voxels at vox_offset 544. */
static void write_nifti2_gz(const nifti_image *nim, const char *path, size_t bytes) {
    nifti_2_header hdr;
    assert_int_equal(nifti_convert_nim2n2hdr(nim, &hdr), 0);
    hdr.vox_offset = 544;
    assert_int_equal(memcmp(hdr.magic, "n+2", 4), 0);
    const char ext[4] = {0, 0, 0, 0};
    gzFile gz = gzopen(path, "wb");
    assert_non_null(gz);
    assert_int_equal(gzwrite(gz, &hdr, sizeof hdr), (int)sizeof hdr);
    assert_int_equal(gzwrite(gz, ext, 4), 4);
    assert_int_equal(gzwrite(gz, nim->data, (unsigned)bytes), (int)bytes);
    assert_int_equal(gzclose(gz), Z_OK);
}

static void write_nifti(const char *path, int ftype, int datatype, const nifti_dmat44 *sform) {
    int64_t d[8] = {3, DIMS[0], DIMS[1], DIMS[2], 1, 1, 1, 1};
    nifti_image *nim = nifti_make_new_nim(d, datatype, 1);
    assert_non_null(nim);
    size_t bytes;
    void *buf = cvt_encode(DIMS, datatype == DT_INT16 ? CV_INT16 : CV_FLOAT, 0, &bytes);
    memcpy(nim->data, buf, bytes);
    free(buf);
    nim->dx = nim->pixdim[1] = 0.5;
    nim->dy = nim->pixdim[2] = 0.75;
    nim->dz = nim->pixdim[3] = 2.0;
    nim->qform_code = 1;
    nim->qfac = 1;
    nim->qoffset_x = -10;
    nim->qoffset_y = 20;
    nim->qoffset_z = 3.5;
    if (sform) {
        nim->sform_code = 1;
        nim->sto_xyz = *sform;
    }
    assert_int_equal(nifti_set_filenames(nim, path, 0, 1), 0);
    nim->nifti_type = ftype; /* after: nifti_set_filenames guesses it from the name */
    if (ftype == NIFTI_FTYPE_NIFTI2_1)
        write_nifti2_gz(nim, path, bytes);
    else
        nifti_image_write(nim);
    nifti_image_free(nim);
}

static void check_nifti_geometry(const cv_volume *vol) {
    assert_float_equal(vol->spacing[0], 0.5, 1e-9);
    assert_float_equal(vol->spacing[1], 0.75, 1e-9);
    assert_float_equal(vol->spacing[2], 2.0, 1e-9);
    assert_float_equal(vol->origin[0], -10, 1e-6);
    assert_float_equal(vol->origin[1], 20, 1e-6);
    assert_float_equal(vol->origin[2], 3.5, 1e-6);
}

static void test_nifti1(void **state) {
    (void)state;
    const char *path = cvt_path("n1.nii");
    write_nifti(path, NIFTI_FTYPE_NIFTI1_1, DT_INT16, NULL);
    cv_volume vol;
    ivr_err err = {0};
    assert_int_equal(cv_read(path, NULL, &vol, &err), 0);
    cvt_check_values(&vol, DIMS);
    assert_int_equal(vol.type, CV_INT16);
    check_nifti_geometry(&vol);
    cv_volume_free(&vol);
}

static void test_nifti2_gz(void **state) {
    (void)state;
    const char *path = cvt_path("n2.nii.gz");
    write_nifti(path, NIFTI_FTYPE_NIFTI2_1, DT_FLOAT32, NULL);
    cv_volume vol;
    ivr_err err = {0};
    assert_int_equal(cv_read(path, NULL, &vol, &err), 0);
    cvt_check_values(&vol, DIMS);
    assert_int_equal(vol.type, CV_FLOAT);
    check_nifti_geometry(&vol);
    cv_volume_free(&vol);
}

/* A 4-D int16 time series, volume t holding the test values plus 50 t: with
 * --volume K exactly volume K comes back, geometry as for 3-D. */
static void test_nifti_4d_volume(void **state) {
    (void)state;
    int64_t d[8] = {4, DIMS[0], DIMS[1], DIMS[2], 3, 1, 1, 1};
    nifti_image *nim = nifti_make_new_nim(d, DT_INT16, 1);
    assert_non_null(nim);
    size_t bytes, n = (size_t)DIMS[0] * DIMS[1] * DIMS[2];
    int16_t *buf = cvt_encode(DIMS, CV_INT16, cvt_host_big(), &bytes);
    for (int t = 0; t < 3; t++)
        for (size_t i = 0; i < n; i++)
            ((int16_t *)nim->data)[t * n + i] = (int16_t)(buf[i] + 50 * t);
    free(buf);
    nim->dx = nim->pixdim[1] = 0.5;
    nim->dy = nim->pixdim[2] = 0.75;
    nim->dz = nim->pixdim[3] = 2.0;
    nim->qform_code = 1;
    nim->qfac = 1;
    nim->qoffset_x = -10;
    nim->qoffset_y = 20;
    nim->qoffset_z = 3.5;
    const char *path = cvt_path("fmri.nii.gz");
    assert_int_equal(nifti_set_filenames(nim, path, 0, 1), 0);
    nifti_image_write(nim);
    nifti_image_free(nim);
    for (int k = 0; k < 3; k++) {
        cv_volume vol;
        ivr_err err = {0};
        cv_read_choice choice = {k, NULL};
        if (cv_read_chosen(path, NULL, &choice, &vol, &err) != 0)
            fail_msg("%s", err.msg);
        for (int a = 0; a < 3; a++)
            assert_int_equal(vol.dims[a], DIMS[a]);
        assert_float_equal(vol.data[0], 50 * k, 0);
        assert_float_equal(vol.data[4 + 5 * (3 + 4 * 2)], cvt_value(4, 3, 2) + 50 * k, 0);
        assert_float_equal(vol.data[n - 1], cvt_value(4, 3, 2) + 50 * k, 0);
        assert_float_equal(vol.data[1 + 5 * 2], cvt_value(1, 2, 0) + 50 * k, 0);
        assert_int_equal(vol.type, CV_INT16);
        check_nifti_geometry(&vol);
        cv_volume_free(&vol);
    }
}

/* ---- NRRD through Teem ---- */

static void save_nrrd(const char *path, const NrrdEncoding *enc, const double dirs[3][3]) {
    size_t bytes;
    void *buf = cvt_encode(DIMS, CV_INT16, cvt_host_big(), &bytes);
    (void)bytes;
    Nrrd *n = nrrdNew();
    size_t sizes[3] = {DIMS[0], DIMS[1], DIMS[2]};
    assert_int_equal(nrrdWrap_nva(n, buf, nrrdTypeShort, 3, sizes), 0);
    assert_int_equal(nrrdSpaceSet(n, nrrdSpace3DRightHanded), 0);
    double origin[3] = {1, 2, 3};
    assert_int_equal(nrrdSpaceOriginSet(n, origin), 0);
    double sd[NRRD_DIM_MAX][NRRD_SPACE_DIM_MAX] = {{0}};
    for (int k = 0; k < 3; k++)
        for (int w = 0; w < 3; w++)
            sd[k][w] = dirs[k][w];
    nrrdAxisInfoSet_nva(n, nrrdAxisInfoSpaceDirection, sd);
    NrrdIoState *nio = nrrdIoStateNew();
    nio->encoding = enc;
    assert_int_equal(nrrdSave(path, n, nio), 0);
    nrrdIoStateNix(nio);
    nrrdNix(n);
    free(buf);
}

static const double DIAG[3][3] = {{0.5, 0, 0}, {0, 1.5, 0}, {0, 0, 2}};

static void read_nrrd_and_check(const char *path) {
    cv_volume vol;
    ivr_err err = {0};
    assert_int_equal(cv_read(path, NULL, &vol, &err), 0);
    cvt_check_values(&vol, DIMS);
    assert_int_equal(vol.type, CV_INT16);
    assert_float_equal(vol.spacing[0], 0.5, 1e-12);
    assert_float_equal(vol.spacing[1], 1.5, 1e-12);
    assert_float_equal(vol.spacing[2], 2.0, 1e-12);
    assert_float_equal(vol.origin[0], 1, 1e-12);
    assert_float_equal(vol.origin[2], 3, 1e-12);
    cv_volume_free(&vol);
}

static void test_nrrd_gzip(void **state) {
    (void)state;
    save_nrrd(cvt_path("g.nrrd"), nrrdEncodingGzip, DIAG);
    read_nrrd_and_check(cvt_path("g.nrrd"));
}

static void test_nrrd_ascii_detached(void **state) {
    (void)state;
    save_nrrd(cvt_path("a.nhdr"), nrrdEncodingAscii, DIAG);
    assert_true(cvt_exists(cvt_path("a.ascii")));
    read_nrrd_and_check(cvt_path("a.nhdr"));
}

/* ---- MetaImage ---- */

static const char *META_HEAD = "ObjectType = Image\nNDims = 3\nBinaryData = True\n"
                               "DimSize = 5 4 3\nElementSpacing = 0.5 1.5 2\n"
                               "Offset = -1 -2 -3\n";

static void check_meta(const char *path, cv_type type) {
    cv_volume vol;
    ivr_err err = {0};
    assert_int_equal(cv_read(path, NULL, &vol, &err), 0);
    cvt_check_values(&vol, DIMS);
    assert_int_equal(vol.type, type);
    assert_float_equal(vol.spacing[1], 1.5, 1e-12);
    assert_float_equal(vol.origin[0], -1, 1e-12);
    assert_float_equal(vol.origin[2], -3, 1e-12);
    cv_volume_free(&vol);
}

static void test_mha_raw(void **state) {
    (void)state;
    const char *path = cvt_path("r.mha");
    char head[512];
    snprintf(head, sizeof head,
             "%sBinaryDataByteOrderMSB = False\nElementType = MET_SHORT\n"
             "ElementDataFile = LOCAL\n",
             META_HEAD);
    size_t bytes;
    void *buf = cvt_encode(DIMS, CV_INT16, 0, &bytes);
    cvt_write_text(path, head);
    cvt_append(path, buf, bytes);
    free(buf);
    check_meta(path, CV_INT16);
}

static void test_mha_zlib(void **state) {
    (void)state;
    const char *path = cvt_path("z.mha");
    size_t bytes;
    void *buf = cvt_encode(DIMS, CV_FLOAT, 0, &bytes);
    uLongf zlen = compressBound(bytes);
    unsigned char *z = malloc(zlen);
    assert_int_equal(compress2(z, &zlen, buf, bytes, 9), Z_OK);
    char head[512];
    snprintf(head, sizeof head,
             "%sCompressedData = True\nCompressedDataSize = %lu\n"
             "ElementType = MET_FLOAT\nElementDataFile = LOCAL\n",
             META_HEAD, (unsigned long)zlen);
    cvt_write_text(path, head);
    cvt_append(path, z, zlen);
    free(z);
    free(buf);
    check_meta(path, CV_FLOAT);
}

static void test_mhd_separate_big_endian(void **state) {
    (void)state;
    char head[512];
    snprintf(head, sizeof head,
             "%sElementByteOrderMSB = True\nElementType = MET_USHORT\n"
             "ElementDataFile = s.raw\n",
             META_HEAD);
    cvt_write_text(cvt_path("s.mhd"), head);
    size_t bytes;
    void *buf = cvt_encode(DIMS, CV_UINT16, 1, &bytes);
    cvt_write(cvt_path("s.raw"), buf, bytes, "wb");
    free(buf);
    check_meta(cvt_path("s.mhd"), CV_UINT16);
}

/* ---- VTK legacy ---- */

static const char *VTK_HEAD = "DATASET STRUCTURED_POINTS\nDIMENSIONS 5 4 3\n"
                              "SPACING 0.5 1.5 2\nORIGIN -1 -2 -3\nPOINT_DATA 60\n";

static void test_vtk_binary(void **state) {
    (void)state;
    const char *path = cvt_path("b.vtk");
    char head[512];
    snprintf(head, sizeof head,
             "# vtk DataFile Version 3.0\ntest\nBINARY\n%s"
             "SCALARS density short 1\nLOOKUP_TABLE default\n",
             VTK_HEAD);
    size_t bytes;
    void *buf = cvt_encode(DIMS, CV_INT16, 1, &bytes);
    cvt_write_text(path, head);
    cvt_append(path, buf, bytes);
    free(buf);
    check_meta(path, CV_INT16);
}

static void test_vtk_ascii(void **state) {
    (void)state;
    const char *path = cvt_path("t.vtk");
    char text[4096];
    int len = snprintf(text, sizeof text,
                       "# vtk DataFile Version 2.0\ntest\nASCII\n%s"
                       "SCALARS density float\nLOOKUP_TABLE default\n",
                       VTK_HEAD);
    for (int z = 0; z < 3; z++)
        for (int y = 0; y < 4; y++)
            for (int x = 0; x < 5; x++)
                len += snprintf(text + len, sizeof text - len, "%d%c", cvt_value(x, y, z),
                                x == 4 ? '\n' : ' ');
    cvt_write_text(path, text);
    check_meta(path, CV_FLOAT);
}

/* ---- raw ---- */

static void test_raw_skip_big_endian(void **state) {
    (void)state;
    const char *path = cvt_path("r.raw");
    size_t bytes;
    void *buf = cvt_encode(DIMS, CV_UINT16, 1, &bytes);
    cvt_write_text(path, "17 bytes of junk!");
    cvt_append(path, buf, bytes);
    free(buf);
    cv_raw_params raw = {{5, 4, 3}, CV_UINT16, 1, 17};
    cv_volume vol;
    ivr_err err = {0};
    assert_int_equal(cv_read(path, &raw, &vol, &err), 0);
    cvt_check_values(&vol, DIMS);
    cv_volume_free(&vol);
}

static void test_raw_little_double(void **state) {
    (void)state;
    const char *path = cvt_path("d.raw");
    size_t bytes;
    void *buf = cvt_encode(DIMS, CV_DOUBLE, 0, &bytes);
    cvt_write(path, buf, bytes, "wb");
    free(buf);
    cv_raw_params raw = {{5, 4, 3}, CV_DOUBLE, 0, 0};
    cv_volume vol;
    ivr_err err = {0};
    assert_int_equal(cv_read(path, &raw, &vol, &err), 0);
    cvt_check_values(&vol, DIMS);
    cv_volume_free(&vol);
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_nifti1),
        cmocka_unit_test(test_nifti2_gz),
        cmocka_unit_test(test_nifti_4d_volume),
        cmocka_unit_test(test_nrrd_gzip),
        cmocka_unit_test(test_nrrd_ascii_detached),
        cmocka_unit_test(test_mha_raw),
        cmocka_unit_test(test_mha_zlib),
        cmocka_unit_test(test_mhd_separate_big_endian),
        cmocka_unit_test(test_vtk_binary),
        cmocka_unit_test(test_vtk_ascii),
        cmocka_unit_test(test_raw_skip_big_endian),
        cmocka_unit_test(test_raw_little_double),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
