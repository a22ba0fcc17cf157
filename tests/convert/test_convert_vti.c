/* VTK XML image data (.vti) built here in every encoding ParaView writes:
 * ascii, inline base64, appended raw and appended base64, each with and
 * without zlib blocks, UInt32 and UInt64 size headers, both byte orders;
 * which array is read; and the refusals, each with one message. */
#include "cv_test_util.h"

#include <zlib.h>

#include "cv_read.h"

static const int DIMS[3] = {5, 4, 3};

/* How the voxels are stored. */
typedef struct {
    const char *format;   /* ascii, binary, appended */
    const char *encoding; /* AppendedData's: raw or base64 */
    int zlib;
    int header64; /* UInt64 size header */
    int big_endian;
    size_t block; /* zlib block size */
} vti_enc;

typedef struct {
    unsigned char *p;
    size_t n;
} bytes;

static void append(bytes *b, const void *data, size_t n) {
    b->p = realloc(b->p, b->n + n + 1);
    assert_non_null(b->p);
    memcpy(b->p + b->n, data, n);
    b->n += n;
    b->p[b->n] = '\0';
}

static void append_text(bytes *b, const char *fmt, ...) {
    char buf[2048];
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    assert_true(n >= 0 && (size_t)n < sizeof buf);
    append(b, buf, (size_t)n);
}

static void append_word(bytes *b, uint64_t v, const vti_enc *e) {
    unsigned char w[8];
    int size = e->header64 ? 8 : 4;
    for (int i = 0; i < size; i++)
        w[e->big_endian ? size - 1 - i : i] = (unsigned char)(v >> (8 * i));
    append(b, w, (size_t)size);
}

static void append_base64(bytes *b, const bytes *data) {
    static const char digits[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    for (size_t i = 0; i < data->n; i += 3) {
        uint32_t v = (uint32_t)data->p[i] << 16;
        if (i + 1 < data->n)
            v |= (uint32_t)data->p[i + 1] << 8;
        if (i + 2 < data->n)
            v |= data->p[i + 2];
        char q[4] = {digits[v >> 18], digits[(v >> 12) & 63],
                     i + 1 < data->n ? digits[(v >> 6) & 63] : '=',
                     i + 2 < data->n ? digits[v & 63] : '='};
        append(b, q, 4);
    }
}

/* Size header and data as VTK writes them: header then voxels, or with
 * zlib the block table then the blocks. head and body are kept apart
 * because VTK base64-encodes them separately when compressing. */
static void payload(const void *voxels, size_t n, const vti_enc *e, bytes *head, bytes *body) {
    if (!e->zlib) {
        append_word(head, n, e);
        append(body, voxels, n);
        return;
    }
    size_t blocks = (n + e->block - 1) / e->block;
    append_word(head, blocks, e);
    append_word(head, e->block, e);
    append_word(head, n % e->block, e);
    for (size_t b = 0; b < blocks; b++) {
        size_t len = b + 1 < blocks || n % e->block == 0 ? e->block : n % e->block;
        uLongf zlen = compressBound(len);
        unsigned char *z = malloc(zlen);
        assert_int_equal(compress2(z, &zlen, (const unsigned char *)voxels + b * e->block, len, 6),
                         Z_OK);
        append_word(head, zlen, e);
        append(body, z, zlen);
        free(z);
    }
}

/* The array's encoded bytes: what goes inline, or after the '_'. */
static void encode(const void *voxels, size_t n, const vti_enc *e, bytes *out) {
    bytes head = {0}, body = {0};
    payload(voxels, n, e, &head, &body);
    int text = strcmp(e->format, "binary") == 0 || (e->encoding && !strcmp(e->encoding, "base64"));
    if (!text) {
        append(out, head.p, head.n);
        append(out, body.p, body.n);
    } else if (e->zlib) {
        append_base64(out, &head);
        append_base64(out, &body);
    } else {
        append(&head, body.p, body.n);
        append_base64(out, &head);
    }
    free(head.p);
    free(body.p);
}

static const char *TYPE_NAME[CV_TYPE_COUNT] = {[CV_INT16] = "Int16",
                                               [CV_UINT16] = "UInt16",
                                               [CV_UINT8] = "UInt8",
                                               [CV_FLOAT] = "Float32",
                                               [CV_DOUBLE] = "Float64"};

/* Extent 2..6 x 0..3 x -1..1 with Origin 1 2 3 and Spacing 0.5 1.5 2: voxel
 * (0,0,0) lies at (2, 2, 1). Before the array "density" of `type` comes a
 * three-component "velocity" one (appended: at offset 0, before density). */
static const char *write_vti(const char *name, const vti_enc *e, cv_type type,
                             const char *point_data_attrs, const char *direction) {
    bytes doc = {0}, appended = {0};
    append_text(&doc, "<?xml version=\"1.0\"?>\n<!-- written by the ivr tests -->\n");
    append_text(&doc,
                "<VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"%s\" "
                "header_type=\"%s\"%s>\n",
                e->big_endian ? "BigEndian" : "LittleEndian", e->header64 ? "UInt64" : "UInt32",
                e->zlib ? " compressor=\"vtkZLibDataCompressor\"" : "");
    append_text(
        &doc,
        "  <ImageData WholeExtent=\"2 6 0 3 -1 1\" Origin=\"1 2 3\" Spacing=\"0.5 1.5 2\"%s>\n"
        "    <Piece Extent=\"2 6 0 3 -1 1\">\n      <PointData %s>\n",
        direction, point_data_attrs);
    size_t n;
    int appended_format = strcmp(e->format, "appended") == 0;
    float velocity[60 * 3] = {0};
    if (appended_format) {
        unsigned char swapped[sizeof velocity];
        memcpy(swapped, velocity, sizeof velocity);
        encode(swapped, sizeof velocity, e, &appended);
        append_text(&doc, "        <DataArray type=\"Float32\" Name=\"velocity\" "
                          "NumberOfComponents=\"3\" format=\"appended\" offset=\"0\"/>\n");
    }
    void *voxels = cvt_encode(DIMS, type, e->big_endian, &n);
    if (strcmp(e->format, "ascii") == 0) {
        append_text(&doc, "        <DataArray type=\"%s\" Name=\"density\" format=\"ascii\">\n",
                    TYPE_NAME[type]);
        for (int z = 0; z < 3; z++)
            for (int y = 0; y < 4; y++)
                for (int x = 0; x < 5; x++)
                    append_text(&doc, "%d%s", cvt_value(x, y, z), x == 4 ? "\n" : " ");
        append_text(&doc, "        </DataArray>\n");
    } else if (!appended_format) {
        append_text(&doc,
                    "        <DataArray type=\"%s\" Name=\"density\" format=\"binary\">\n"
                    "          ",
                    TYPE_NAME[type]);
        encode(voxels, n, e, &doc);
        append_text(&doc, "\n        </DataArray>\n");
    } else {
        append_text(&doc,
                    "        <DataArray type=\"%s\" Name=\"density\" format=\"appended\" "
                    "RangeMin=\"0\" RangeMax=\"27\" offset=\"%zu\">\n"
                    "          <InformationKey name=\"L2_NORM_RANGE\" location=\"vtkDataArray\" "
                    "length=\"2\">\n            <Value index=\"0\">0</Value>\n"
                    "          </InformationKey>\n        </DataArray>\n",
                    TYPE_NAME[type], appended.n);
        encode(voxels, n, e, &appended);
    }
    free(voxels);
    append_text(&doc, "      </PointData>\n      <CellData>\n      </CellData>\n"
                      "    </Piece>\n  </ImageData>\n");
    if (appended_format) {
        append_text(&doc, "  <AppendedData encoding=\"%s\">\n   _", e->encoding);
        append(&doc, appended.p, appended.n);
        append_text(&doc, "\n  </AppendedData>\n");
    }
    append_text(&doc, "</VTKFile>\n");
    const char *path = cvt_path(name);
    cvt_write(path, doc.p, doc.n, "wb");
    free(doc.p);
    free(appended.p);
    return path;
}

static const char *SCALARS = "Scalars=\"density\"";

static void check_vti(const char *path, const char *array, cv_type type) {
    cv_volume vol;
    ivr_err err = {0};
    cv_read_choice choice = {-1, array};
    if (cv_read_chosen(path, NULL, &choice, &vol, &err) != 0)
        fail_msg("%s", err.msg);
    cvt_check_values(&vol, DIMS);
    assert_int_equal(vol.type, type);
    const double spacing[3] = {0.5, 1.5, 2}, origin[3] = {2, 2, 1};
    cvt_check_aligned(&vol, spacing, origin, 1e-12);
    cv_volume_free(&vol);
}

static void test_vti_ascii(void **state) {
    (void)state;
    vti_enc e = {.format = "ascii"};
    check_vti(write_vti("a.vti", &e, CV_FLOAT, SCALARS, ""), NULL, CV_FLOAT);
}

static void test_vti_binary(void **state) {
    (void)state;
    vti_enc e = {.format = "binary"};
    check_vti(write_vti("b.vti", &e, CV_INT16, SCALARS, " Direction=\"1 0 0 0 1 0 0 0 1\""), NULL,
              CV_INT16);
    e.header64 = 1;
    e.big_endian = 1;
    check_vti(write_vti("b64be.vti", &e, CV_FLOAT, SCALARS, ""), NULL, CV_FLOAT);
}

/* zlib in blocks of 64 bytes: several full blocks and a partial last one. */
static void test_vti_binary_zlib(void **state) {
    (void)state;
    vti_enc e = {.format = "binary", .zlib = 1, .header64 = 1, .block = 64};
    check_vti(write_vti("bz.vti", &e, CV_FLOAT, SCALARS, ""), NULL, CV_FLOAT);
    e.header64 = 0;
    e.big_endian = 1;
    e.block = 40; /* 120 bytes of uint16: a full last block */
    check_vti(write_vti("bzbe.vti", &e, CV_UINT16, SCALARS, ""), NULL, CV_UINT16);
}

/* Appended after a three-component array: picked as the active scalars,
 * as the first one-component array (no or vector active scalars), and by
 * --array. */
static void test_vti_appended_raw(void **state) {
    (void)state;
    vti_enc e = {.format = "appended", .encoding = "raw", .header64 = 1};
    check_vti(write_vti("ar.vti", &e, CV_DOUBLE, SCALARS, ""), NULL, CV_DOUBLE);
    check_vti(write_vti("ar-first.vti", &e, CV_UINT8, "", ""), NULL, CV_UINT8);
    const char *path = write_vti("ar-named.vti", &e, CV_INT16, "Scalars=\"velocity\"", "");
    check_vti(path, "density", CV_INT16);
    check_vti(path, NULL, CV_INT16); /* active scalars of 3 components: the first scalar one */
    e.big_endian = 1;
    e.header64 = 0;
    check_vti(write_vti("ar-be.vti", &e, CV_FLOAT, SCALARS, ""), NULL, CV_FLOAT);
}

static void test_vti_appended_raw_zlib(void **state) {
    (void)state;
    vti_enc e = {.format = "appended", .encoding = "raw", .zlib = 1, .block = 100};
    check_vti(write_vti("arz.vti", &e, CV_FLOAT, SCALARS, ""), NULL, CV_FLOAT);
    e.header64 = 1;
    e.big_endian = 1;
    check_vti(write_vti("arz-be.vti", &e, CV_INT16, SCALARS, ""), NULL, CV_INT16);
}

static void test_vti_appended_base64(void **state) {
    (void)state;
    vti_enc e = {.format = "appended", .encoding = "base64"};
    check_vti(write_vti("ab.vti", &e, CV_FLOAT, SCALARS, ""), NULL, CV_FLOAT);
    e.zlib = 1;
    e.block = 32;
    e.header64 = 1;
    check_vti(write_vti("abz.vti", &e, CV_INT16, SCALARS, ""), NULL, CV_INT16);
}

static void expect_error(const char *path, const char *array, const char *want) {
    cv_volume vol;
    ivr_err err = {0};
    cv_read_choice choice = {-1, array};
    assert_int_equal(cv_read_chosen(path, NULL, &choice, &vol, &err), -1);
    print_message("    %s\n", err.msg);
    assert_null(vol.data);
    assert_non_null(strstr(err.msg, path));
    if (!strstr(err.msg, want))
        fail_msg("message \"%s\" lacks \"%s\"", err.msg, want);
}

static long file_size(const char *path) {
    struct stat st;
    assert_int_equal(stat(path, &st), 0);
    return (long)st.st_size;
}

/* Where `text` first occurs in the file's first 4 KiB. */
static long offset_of(const char *path, const char *text) {
    char buf[4096] = {0};
    FILE *f = fopen(path, "rb");
    assert_non_null(f);
    assert_true(fread(buf, 1, sizeof buf - 1, f) > 0);
    fclose(f);
    char *at = strstr(buf, text);
    assert_non_null(at);
    return (long)(at - buf);
}

/* Cut inside the appended voxels (the trailer is 30 bytes). */
static void test_vti_truncated(void **state) {
    (void)state;
    vti_enc e = {.format = "appended", .encoding = "raw"};
    const char *path = write_vti("cut.vti", &e, CV_FLOAT, SCALARS, "");
    assert_int_equal(truncate(path, file_size(path) - 30 - 10), 0);
    expect_error(path, NULL, "VTK array data ends after 230 of 240 bytes");
    e.zlib = 1;
    e.block = 64;
    path = write_vti("cutz.vti", &e, CV_FLOAT, SCALARS, "");
    assert_int_equal(truncate(path, file_size(path) - 30 - 3), 0);
    expect_error(path, NULL, "VTK compressed block 3 ends past the data");
    e = (vti_enc){.format = "binary"};
    path = write_vti("cutb.vti", &e, CV_FLOAT, SCALARS, "");
    assert_int_equal(truncate(path, 700), 0);
    expect_error(path, NULL, "VTK DataArray has no </DataArray> after its values");
    assert_int_equal(truncate(path, offset_of(path, "<DataArray") + 15), 0);
    expect_error(path, NULL, "VTK XML: tag <DataArray> is not closed");
}

/* A corrupt zlib block, a size header that disagrees with the extent. */
static void test_vti_bad_data(void **state) {
    (void)state;
    vti_enc e = {.format = "appended", .encoding = "raw", .zlib = 1, .block = 64};
    const char *path = write_vti("corrupt.vti", &e, CV_FLOAT, SCALARS, "");
    FILE *f = fopen(path, "r+b");
    assert_non_null(f);
    assert_int_equal(fseek(f, -30 - 5, SEEK_END), 0);
    fputc('X', f);
    fputc('X', f);
    fclose(f);
    expect_error(path, NULL, "VTK compressed block 3 is corrupt");
    e = (vti_enc){.format = "binary"};
    path = write_vti("size.vti", &e, CV_FLOAT, SCALARS, "");
    /* "8AAAAA" is the base64 of the UInt32 header 240; make it 232 */
    long at = offset_of(path, "8AAAAA");
    f = fopen(path, "r+b");
    assert_non_null(f);
    assert_int_equal(fseek(f, at, SEEK_SET), 0);
    fputs("6AAAAA", f);
    fclose(f);
    expect_error(path, NULL, "VTK array holds 232 bytes, its extent needs 240");
}

static void test_vti_refusals(void **state) {
    (void)state;
    vti_enc e = {.format = "binary"};
    expect_error(write_vti("rot.vti", &e, CV_FLOAT, SCALARS, " Direction=\"0 1 0 1 0 0 0 0 1\""),
                 NULL, "VTK Direction 0 1 0 1 0 0 0 0 1 is not the identity");
    e = (vti_enc){.format = "appended", .encoding = "raw"};
    const char *path = write_vti("vec.vti", &e, CV_FLOAT, SCALARS, "");
    expect_error(path, "velocity", "point-data array velocity has 3 components: need one");
    expect_error(path, "pressure",
                 "--array pressure: no such point-data array (there are: "
                 "velocity, density)");
    cvt_write_text(cvt_path("poly.vti"), "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\">"
                                         "</VTKFile>\n");
    expect_error(cvt_path("poly.vti"), NULL, "VTK XML file of type \"PolyData\": only ImageData");
    cvt_write_text(cvt_path("lz4.vti"), "<VTKFile type=\"ImageData\" "
                                        "compressor=\"vtkLZ4DataCompressor\"></VTKFile>\n");
    expect_error(cvt_path("lz4.vti"), NULL, "VTK compressor vtkLZ4DataCompressor is not supported");
    cvt_write_text(cvt_path("cells.vti"),
                   "<VTKFile type=\"ImageData\"><ImageData WholeExtent=\"0 1 0 1 0 1\">"
                   "<Piece Extent=\"0 1 0 1 0 1\"><CellData><DataArray type=\"Float32\" "
                   "Name=\"c\" format=\"ascii\">1</DataArray></CellData></Piece></ImageData>"
                   "</VTKFile>\n");
    expect_error(cvt_path("cells.vti"), NULL, "no one-component point-data array");
    cvt_write_text(cvt_path("mismatch.vti"),
                   "<VTKFile type=\"ImageData\"><ImageData WholeExtent=\"0 1 0 1 0 1\">"
                   "<Piece Extent=\"0 1 0 1 0 1\"></ImageData></VTKFile>\n");
    expect_error(cvt_path("mismatch.vti"), NULL, "</ImageData> closes no open element");
    cvt_write_text(cvt_path("attr.vti"), "<VTKFile type=ImageData></VTKFile>\n");
    expect_error(cvt_path("attr.vti"), NULL, "attribute value without quotes");
}

/* --array is for .vti input only. */
static void test_vti_array_elsewhere(void **state) {
    (void)state;
    cvt_write_text(cvt_path("grid.dx"), "object 1 class gridpositions counts 1 1 1\n");
    expect_error(cvt_path("grid.dx"), "density", "--array picks a point-data array of a .vti");
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_vti_ascii),
        cmocka_unit_test(test_vti_binary),
        cmocka_unit_test(test_vti_binary_zlib),
        cmocka_unit_test(test_vti_appended_raw),
        cmocka_unit_test(test_vti_appended_raw_zlib),
        cmocka_unit_test(test_vti_appended_base64),
        cmocka_unit_test(test_vti_truncated),
        cmocka_unit_test(test_vti_bad_data),
        cmocka_unit_test(test_vti_refusals),
        cmocka_unit_test(test_vti_array_elsewhere),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
