/* Bad inputs and failed writes: one clear message, no data left in the
 * volume, and no output file (or temporary) left behind. */
#include "cv_test_util.h"

#include <nifti2_io.h>
#include <teem/nrrd.h>
#include <zlib.h>

#include "cv_read.h"
#include "cv_write.h"

static const int DIMS[3] = {5, 4, 3};

/* Reading `path` fails with a message containing `want`. */
static void expect_read_error(const char *path, const cv_raw_params *raw, const char *want) {
    cv_volume vol;
    ivr_err err = {0};
    assert_int_equal(cv_read(path, raw, &vol, &err), -1);
    print_message("    %s\n", err.msg);
    assert_null(vol.data);
    assert_non_null(strstr(err.msg, path));
    if (!strstr(err.msg, want))
        fail_msg("message \"%s\" lacks \"%s\"", err.msg, want);
}

/* Cuts the file at path down to `keep` bytes. */
static void truncate_to(const char *path, long keep) {
    assert_int_equal(truncate(path, keep), 0);
}

static long file_size(const char *path) {
    struct stat st;
    assert_int_equal(stat(path, &st), 0);
    return (long)st.st_size;
}

static void test_missing_file(void **state) {
    (void)state;
    expect_read_error(cvt_path("nothere.nii.gz"), NULL, "No such file");
    cv_raw_params raw = {{2, 2, 2}, CV_UINT8, 0, 0};
    expect_read_error(cvt_path("nothere.raw"), &raw, "No such file");
}

static void test_unknown_format(void **state) {
    (void)state;
    cvt_write_text(cvt_path("what.dat"), "hello, I am not a volume\n");
    expect_read_error(cvt_path("what.dat"), NULL, "unknown format");
}

/* ---- NRRD ---- */

static void save_nrrd(const char *path, const NrrdEncoding *enc) {
    size_t bytes;
    void *buf = cvt_encode(DIMS, CV_INT16, cvt_host_big(), &bytes);
    Nrrd *n = nrrdNew();
    size_t sizes[3] = {DIMS[0], DIMS[1], DIMS[2]};
    assert_int_equal(nrrdWrap_nva(n, buf, nrrdTypeShort, 3, sizes), 0);
    NrrdIoState *nio = nrrdIoStateNew();
    nio->encoding = enc;
    assert_int_equal(nrrdSave(path, n, nio), 0);
    nrrdIoStateNix(nio);
    nrrdNix(n);
    free(buf);
}

static void test_nrrd_truncated_raw(void **state) {
    (void)state;
    const char *path = cvt_path("short.nrrd");
    save_nrrd(path, nrrdEncodingRaw);
    truncate_to(path, file_size(path) - 30);
    expect_read_error(path, NULL, "cannot read NRRD");
}

static void test_nrrd_gzip_ends_early(void **state) {
    (void)state;
    const char *path = cvt_path("short-gz.nrrd");
    save_nrrd(path, nrrdEncodingGzip);
    truncate_to(path, file_size(path) - 12);
    expect_read_error(path, NULL, "cannot read NRRD");
}

static void test_nrrd_sizes_lie(void **state) {
    (void)state;
    const char *path = cvt_path("lie.nrrd");
    size_t bytes;
    void *buf = cvt_encode(DIMS, CV_UINT8, 0, &bytes);
    cvt_write_text(path, "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 5 4 30\nencoding: raw\n\n");
    cvt_append(path, buf, bytes);
    free(buf);
    expect_read_error(path, NULL, "cannot read NRRD");
}

/* Fuzz regression: Teem 1.12 read past its line buffer when the last name
 * after "data file: LIST" had no newline. Such a header is refused; the same
 * list with the newline still reads. */
static void test_nrrd_list_unterminated(void **state) {
    (void)state;
    unsigned char slice[4] = {1, 2, 3, 4};
    cvt_write(cvt_path("slice-number-one.raw"), slice, sizeof slice, "wb");
    cvt_write(cvt_path("slice-number-two.raw"), slice, sizeof slice, "wb");
    const char *head = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n"
                       "data file: LIST\nslice-number-one.raw\nslice-number-two.raw";
    cvt_write_text(cvt_path("list.nhdr"), head);
    expect_read_error(cvt_path("list.nhdr"), NULL, "does not end with a newline");
    cvt_append(cvt_path("list.nhdr"), "\n", 1);
    cv_volume vol;
    ivr_err err = {0};
    assert_int_equal(cv_read(cvt_path("list.nhdr"), NULL, &vol, &err), 0);
    assert_float_equal(vol.data[7], 4, 0);
    cv_volume_free(&vol);
}

static void test_nrrd_4d_refused(void **state) {
    (void)state;
    const char *path = cvt_path("4d.nrrd");
    unsigned char data[16] = {0};
    cvt_write_text(path, "NRRD0004\ntype: uint8\ndimension: 4\nsizes: 2 2 2 2\nencoding: raw\n\n");
    cvt_append(path, data, sizeof data);
    expect_read_error(path, NULL, "need a 3-D scalar volume");
}

/* ---- NIfTI ---- */

static void write_nifti(const char *path, int datatype, int nt) {
    int64_t d[8] = {nt > 1 ? 4 : 3, DIMS[0], DIMS[1], DIMS[2], nt, 1, 1, 1};
    nifti_image *nim = nifti_make_new_nim(d, datatype, 1);
    assert_non_null(nim);
    nim->nifti_type = NIFTI_FTYPE_NIFTI1_1;
    assert_int_equal(nifti_set_filenames(nim, path, 0, 1), 0);
    nifti_image_write(nim);
    nifti_image_free(nim);
}

static void test_nifti_truncated(void **state) {
    (void)state;
    const char *path = cvt_path("short.nii");
    write_nifti(path, DT_INT16, 1);
    truncate_to(path, file_size(path) - 40);
    expect_read_error(path, NULL, "ends after");
}

static void test_nifti_gzip_ends_early(void **state) {
    (void)state;
    const char *path = cvt_path("short.nii.gz");
    write_nifti(path, DT_FLOAT32, 1);
    truncate_to(path, file_size(path) - 10);
    expect_read_error(path, NULL, "cannot read the NIfTI voxels");
}

static void test_nifti_unsupported_type(void **state) {
    (void)state;
    write_nifti(cvt_path("complex.nii"), DT_COMPLEX64, 1);
    expect_read_error(cvt_path("complex.nii"), NULL, "unsupported NIfTI data type");
    write_nifti(cvt_path("rgb.nii"), DT_RGB24, 1);
    expect_read_error(cvt_path("rgb.nii"), NULL, "unsupported NIfTI data type");
}

/* Without --volume the message counts the volumes and names the option. */
static void test_nifti_4d_refused(void **state) {
    (void)state;
    write_nifti(cvt_path("4d.nii"), DT_UINT8, 3);
    expect_read_error(cvt_path("4d.nii"), NULL,
                      "NIfTI image is 4-D with 3 volumes: pick one with --volume K (K = 0 to 2)");
}

/* Reading `path` with --volume K fails with a message containing `want`. */
static void expect_volume_error(const char *path, long long volume, const char *want) {
    cv_volume vol;
    ivr_err err = {0};
    cv_read_choice choice = {volume, NULL};
    assert_int_equal(cv_read_chosen(path, NULL, &choice, &vol, &err), -1);
    print_message("    %s\n", err.msg);
    assert_null(vol.data);
    if (!strstr(err.msg, want))
        fail_msg("message \"%s\" lacks \"%s\"", err.msg, want);
}

static void test_nifti_volume_out_of_range(void **state) {
    (void)state;
    write_nifti(cvt_path("4d-range.nii"), DT_UINT8, 3);
    expect_volume_error(cvt_path("4d-range.nii"), 3,
                        "--volume 3: the NIfTI image has 3 volumes (K = 0 to 2)");
    write_nifti(cvt_path("3d.nii"), DT_UINT8, 1);
    expect_volume_error(cvt_path("3d.nii"), 1, "--volume 1: the NIfTI image has 1 volume (K = 0");
    cv_raw_params raw = {{2, 2, 2}, CV_UINT8, 0, 0};
    cvt_write(cvt_path("vol.raw"), "12345678", 8, "wb");
    cv_volume vol;
    ivr_err err = {0};
    cv_read_choice choice = {0, NULL};
    assert_int_equal(cv_read_chosen(cvt_path("vol.raw"), &raw, &choice, &vol, &err), -1);
    assert_non_null(strstr(err.msg, "--volume picks a volume of a 4-D NIfTI file"));
}

/* A .hdr whose .img is not there: the message names the missing file. */
static void test_nifti_pair_image_missing(void **state) {
    (void)state;
    int64_t d[8] = {3, DIMS[0], DIMS[1], DIMS[2], 1, 1, 1, 1};
    nifti_image *nim = nifti_make_new_nim(d, DT_INT16, 1);
    assert_non_null(nim);
    assert_int_equal(nifti_set_filenames(nim, cvt_path("pair.hdr"), 0, 1), 0);
    nim->nifti_type = NIFTI_FTYPE_NIFTI1_2;
    nifti_image_write(nim);
    nifti_image_free(nim);
    assert_true(cvt_exists(cvt_path("pair.img")));
    assert_int_equal(unlink(cvt_path("pair.img")), 0);
    char want[4300];
    snprintf(want, sizeof want, "the image file %s that holds the voxels is missing",
             cvt_path("pair.img"));
    expect_read_error(cvt_path("pair.hdr"), NULL, want);
}

/* ---- DICOM: refused with the dcm2niix command ---- */

static void test_dicom_refused(void **state) {
    (void)state;
    char folder[4300], want[4600];
    snprintf(folder, sizeof folder, "%s", cvt_path("series 1"));
    assert_int_equal(mkdir(folder, 0755), 0);
    snprintf(want, sizeof want,
             "is a folder (a DICOM series?): ivr-convert does not read DICOM; "
             "convert the series to NIfTI with \"dcm2niix -z y -f volume -o . "
             "'%s'\"",
             folder);
    expect_read_error(folder, NULL, want);
    expect_read_error(folder, NULL, "then run \"ivr-convert volume.nii.gz OUTPUT.nrrd\"");
    /* a DICOM file, by its name or by "DICM" after the 128-byte preamble */
    char path[4400];
    snprintf(path, sizeof path, "%s/IM0001.dcm", folder);
    cvt_write_text(path, "not really DICOM");
    expect_read_error(path, NULL, "is a DICOM file: ivr-convert does not read DICOM");
    expect_read_error(path, NULL, "dcm2niix -z y -f volume -o . '");
    unsigned char dicm[200] = {0};
    memcpy(dicm + 128, "DICM", 4);
    cvt_write(cvt_path("IM0002"), dicm, sizeof dicm, "wb");
    snprintf(want, sizeof want, "dcm2niix -z y -f volume -o . %s\"", cvt_dir());
    expect_read_error(cvt_path("IM0002"), NULL, want);
}

/* A NIfTI-2 file written field by field (nifticlib would not write these):
 * dims[0..3], int16 voxels, two voxels of data. */
static void write_nifti2(const char *path, int64_t dim0, int64_t n, int gz) {
    nifti_2_header h;
    memset(&h, 0, sizeof h);
    h.sizeof_hdr = sizeof h;
    memcpy(h.magic, "n+2\0\r\n\032\n", 8);
    h.datatype = DT_INT16;
    h.bitpix = 16;
    h.dim[0] = dim0;
    for (int i = 1; i <= 7; i++)
        h.dim[i] = i <= 3 ? n : 1;
    for (int i = 0; i <= 7; i++)
        h.pixdim[i] = 1;
    h.vox_offset = sizeof h + 4;
    unsigned char tail[8] = {0};
    if (gz) {
        gzFile f = gzopen(path, "wb");
        assert_non_null(f);
        assert_int_equal(gzwrite(f, &h, sizeof h), (int)sizeof h);
        assert_int_equal(gzwrite(f, tail, sizeof tail), (int)sizeof tail);
        assert_int_equal(gzclose(f), Z_OK);
    } else {
        cvt_write(path, &h, sizeof h, "wb");
        cvt_append(path, tail, sizeof tail);
    }
}

/* Fuzz regression: nifticlib loops to a NIfTI-2 dim[0] over its 8-element
 * dim[] before checking it, overwriting the stack. */
static void test_nifti2_bad_dim0(void **state) {
    (void)state;
    write_nifti2(cvt_path("dim0.nii"), 0x300400040LL, 1, 0);
    expect_read_error(cvt_path("dim0.nii"), NULL, "dim[0] is 12889096256");
    write_nifti2(cvt_path("dim0.nii.gz"), 8, 1, 1);
    expect_read_error(cvt_path("dim0.nii.gz"), NULL, "dim[0] is 8");
    write_nifti2(cvt_path("dim0-neg.nii"), -5, 1, 0);
    expect_read_error(cvt_path("dim0-neg.nii"), NULL, "dim[0] is -5");
}

/* Fuzz regression (UBSan): nifticlib's voxel count wraps for 2^21 cubed and the
 * size check overflowed. */
static void test_nifti2_sizes_overflow(void **state) {
    (void)state;
    write_nifti2(cvt_path("huge.nii"), 3, (int64_t)1 << 21, 0);
    expect_read_error(cvt_path("huge.nii"), NULL, "too large");
}

/* ---- MetaImage ---- */

static const char *META = "ObjectType = Image\nNDims = 3\nDimSize = 5 4 3\n";

static void test_mha_raw_truncated(void **state) {
    (void)state;
    const char *path = cvt_path("short.mha");
    char head[256];
    snprintf(head, sizeof head, "%sElementType = MET_SHORT\nElementDataFile = LOCAL\n", META);
    cvt_write_text(path, head);
    unsigned char data[100] = {0}; /* 120 needed */
    cvt_append(path, data, sizeof data);
    expect_read_error(path, NULL, "data ends after 100 of 120 bytes");
}

/* Fuzz regression: a header promising far more voxels than the file holds
 * is refused before the voxels are allocated (raw, ASCII and zlib data). */
static void test_mha_sizes_lie(void **state) {
    (void)state;
    static const struct {
        const char *fields, *want;
    } cases[] = {
        {"", "data ends after 3 of 8000000000 bytes"},
        {"BinaryData = False\n", "too few for 1000000000 values"},
        {"CompressedData = True\n", "3 bytes cannot inflate to 8000000000"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        char head[512];
        snprintf(head, sizeof head,
                 "NDims = 3\nDimSize = 1000 1000 1000\n%sElementType = MET_DOUBLE\n"
                 "ElementDataFile = LOCAL\n1 2",
                 cases[i].fields);
        cvt_write_text(cvt_path("lie.mha"), head);
        expect_read_error(cvt_path("lie.mha"), NULL, cases[i].want);
    }
}

static void test_mha_zlib_ends_early(void **state) {
    (void)state;
    const char *path = cvt_path("short-z.mha");
    size_t bytes;
    void *buf = cvt_encode(DIMS, CV_FLOAT, 0, &bytes);
    uLongf zlen = compressBound(bytes);
    unsigned char *z = malloc(zlen);
    assert_int_equal(compress2(z, &zlen, buf, bytes, 9), Z_OK);
    char head[256];
    snprintf(head, sizeof head,
             "%sCompressedData = True\nElementType = MET_FLOAT\nElementDataFile = LOCAL\n", META);
    cvt_write_text(path, head);
    cvt_append(path, z, zlen / 2);
    free(z);
    free(buf);
    expect_read_error(path, NULL, "compressed data ends early");
}

static void test_mha_unsupported(void **state) {
    (void)state;
    char head[256];
    snprintf(head, sizeof head, "%sElementType = MET_UCHAR_ARRAY\nElementDataFile = LOCAL\n", META);
    cvt_write_text(cvt_path("arr.mha"), head);
    expect_read_error(cvt_path("arr.mha"), NULL, "unsupported ElementType MET_UCHAR_ARRAY");
    snprintf(head, sizeof head,
             "%sElementNumberOfChannels = 3\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n",
             META);
    cvt_write_text(cvt_path("rgb.mha"), head);
    expect_read_error(cvt_path("rgb.mha"), NULL, "ElementNumberOfChannels is 3");
    snprintf(head, sizeof head, "%sElementType = MET_UCHAR\nElementDataFile = gone.raw\n", META);
    cvt_write_text(cvt_path("gone.mhd"), head);
    expect_read_error(cvt_path("gone.mhd"), NULL, "cannot open data file");
}

/* ---- VTK ---- */

static void write_vtk(const char *name, const char *mode, const char *points, const char *type,
                      size_t data_bytes) {
    char head[512];
    snprintf(head, sizeof head,
             "# vtk DataFile Version 3.0\nbad\n%s\nDATASET STRUCTURED_POINTS\n"
             "DIMENSIONS 5 4 3\nSPACING 1 1 1\nORIGIN 0 0 0\nPOINT_DATA %s\n"
             "SCALARS v %s 1\nLOOKUP_TABLE default\n",
             mode, points, type);
    cvt_write_text(cvt_path(name), head);
    unsigned char *data = calloc(1, data_bytes + 1);
    memset(data, '1', data_bytes);
    cvt_append(cvt_path(name), data, data_bytes);
    free(data);
}

static void test_vtk_sizes_lie(void **state) {
    (void)state;
    write_vtk("lie.vtk", "BINARY", "61", "unsigned_char", 60);
    expect_read_error(cvt_path("lie.vtk"), NULL, "POINT_DATA 61 does not match");
    /* Fuzz regression (UBSan): the point count of 1e9^3 overflowed a long long. */
    cvt_write_text(cvt_path("overflow.vtk"),
                   "# vtk DataFile Version 3.0\nx\nBINARY\nDATASET STRUCTURED_POINTS\n"
                   "DIMENSIONS 1000000000 1000000000 1000000000\nPOINT_DATA 1\nSCALARS v double\n");
    expect_read_error(cvt_path("overflow.vtk"), NULL, "are too large");
}

static void test_vtk_truncated(void **state) {
    (void)state;
    write_vtk("short.vtk", "BINARY", "60", "short", 100);
    expect_read_error(cvt_path("short.vtk"), NULL, "data ends after 100 of 120 bytes");
    write_vtk("short-ascii.vtk", "ASCII", "60", "float", 0);
    /* Blanks pad the file past one byte per value: the values run out. */
    cvt_append(cvt_path("short-ascii.vtk"), "1 2 3\n", 6);
    char blanks[64];
    memset(blanks, ' ', sizeof blanks);
    cvt_append(cvt_path("short-ascii.vtk"), blanks, sizeof blanks);
    expect_read_error(cvt_path("short-ascii.vtk"), NULL, "ASCII data ends after 3 of 60");
    /* Fuzz regression: a short file whose header promises 1000^3 voxels is
     * refused before gigabytes are allocated for them. */
    cvt_write_text(cvt_path("huge.vtk"), "# vtk DataFile Version 3.0\nhuge\nASCII\n"
                                         "DATASET STRUCTURED_POINTS\nDIMENSIONS 1000 1000 1000\n"
                                         "POINT_DATA 1000000000\nSCALARS v float\n1 2 3\n");
    expect_read_error(cvt_path("huge.vtk"), NULL, "too few for 1000000000 values");
}

static void test_vtk_unsupported(void **state) {
    (void)state;
    write_vtk("long.vtk", "BINARY", "60", "long", 480);
    expect_read_error(cvt_path("long.vtk"), NULL, "unsupported VTK scalar type long");
    cvt_write_text(cvt_path("grid.vtk"), "# vtk DataFile Version 3.0\nx\nASCII\n"
                                         "DATASET RECTILINEAR_GRID\n");
    expect_read_error(cvt_path("grid.vtk"), NULL, "only DATASET STRUCTURED_POINTS");
}

/* ---- raw ---- */

static void test_raw_size_mismatch(void **state) {
    (void)state;
    unsigned char data[64] = {0};
    cvt_write(cvt_path("odd.raw"), data, sizeof data, "wb");
    cv_raw_params raw = {{4, 4, 4}, CV_UINT16, 0, 0};
    expect_read_error(cvt_path("odd.raw"), &raw, "check --dims, --type and --skip");
    cv_raw_params skip = {{4, 4, 4}, CV_UINT8, 0, 100};
    expect_read_error(cvt_path("odd.raw"), &skip, "cannot skip 100 bytes");
}

/* ---- writing ---- */

static void test_write_failures_leave_nothing(void **state) {
    (void)state;
    cv_volume vol;
    int dims[3] = {2, 2, 2};
    cvt_ramp(&vol, dims, 1, 2, 3, 0);
    vol.type = CV_FLOAT;
    ivr_err err = {0};
    /* A folder that does not exist. */
    assert_int_equal(cv_write_nrrd(cvt_path("no/such/dir/out.nrrd"), &vol, 0, &err), -1);
    print_message("    %s\n", err.msg);
    assert_non_null(strstr(err.msg, "temporary folder"));
    /* Geometry ivr cannot render. */
    vol.spacing[1] = -1;
    assert_int_equal(cv_write_nrrd(cvt_path("negative.nrrd"), &vol, 1, &err), -1);
    print_message("    %s\n", err.msg);
    assert_non_null(strstr(err.msg, "must be positive"));
    assert_false(cvt_exists(cvt_path("negative.nrrd")));
    assert_false(cvt_exists(cvt_path("negative.raw")));
    /* A type ivr does not read. */
    vol.spacing[1] = 1;
    vol.type = CV_DOUBLE;
    assert_int_equal(cv_write_nrrd(cvt_path("double.nrrd"), &vol, 0, &err), -1);
    assert_false(cvt_exists(cvt_path("double.nrrd")));
    assert_int_equal(cvt_count_prefix(".negative"), 0);
    assert_int_equal(cvt_count_prefix(".double"), 0);
    cv_volume_free(&vol);
}

/* An output that cannot be renamed into place (a folder is in the way)
 * leaves neither the detached data nor the temporary folder. */
static void test_write_rename_failure_cleans_up(void **state) {
    (void)state;
    mkdir(cvt_path("blocked.nrrd"), 0755);
    mkdir(cvt_path("blocked.nrrd/inside"), 0755);
    cv_volume vol;
    int dims[3] = {2, 2, 2};
    cvt_ramp(&vol, dims, 1, 2, 3, 0);
    vol.type = CV_FLOAT;
    ivr_err err = {0};
    assert_int_equal(cv_write_nrrd(cvt_path("blocked.nrrd"), &vol, 1, &err), -1);
    print_message("    %s\n", err.msg);
    assert_false(cvt_exists(cvt_path("blocked.raw")));
    assert_int_equal(cvt_count_prefix(".blocked"), 0);
    cv_volume_free(&vol);
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_missing_file),
        cmocka_unit_test(test_unknown_format),
        cmocka_unit_test(test_nrrd_truncated_raw),
        cmocka_unit_test(test_nrrd_gzip_ends_early),
        cmocka_unit_test(test_nrrd_sizes_lie),
        cmocka_unit_test(test_nrrd_4d_refused),
        cmocka_unit_test(test_nrrd_list_unterminated),
        cmocka_unit_test(test_nifti_truncated),
        cmocka_unit_test(test_nifti_gzip_ends_early),
        cmocka_unit_test(test_nifti_unsupported_type),
        cmocka_unit_test(test_nifti_4d_refused),
        cmocka_unit_test(test_nifti_volume_out_of_range),
        cmocka_unit_test(test_nifti_pair_image_missing),
        cmocka_unit_test(test_dicom_refused),
        cmocka_unit_test(test_nifti2_bad_dim0),
        cmocka_unit_test(test_nifti2_sizes_overflow),
        cmocka_unit_test(test_mha_raw_truncated),
        cmocka_unit_test(test_mha_zlib_ends_early),
        cmocka_unit_test(test_mha_sizes_lie),
        cmocka_unit_test(test_mha_unsupported),
        cmocka_unit_test(test_vtk_sizes_lie),
        cmocka_unit_test(test_vtk_truncated),
        cmocka_unit_test(test_vtk_unsupported),
        cmocka_unit_test(test_raw_size_mismatch),
        cmocka_unit_test(test_write_failures_leave_nothing),
        cmocka_unit_test(test_write_rename_failure_cleans_up),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
