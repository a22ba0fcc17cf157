/* TIFF stacks written here with libtiff itself: one multi-page file, a
 * folder of 2-D files in natural order, a printf pattern and a glob; 8- and
 * 16-bit integers of both signs and float; deflate, LZW, PackBits and none;
 * strips and tiles (partial edge tiles too); the voxel size from OME-XML,
 * ImageJ's description and the resolution tags, or 1; the values and
 * spacing of the NRRD written from one. Then the refusals: pages that
 * differ, RGB, a file that is no TIFF, several files with several pages,
 * an OME-TIFF with channels. Each volume is at most 20x18x4; takes well
 * under a second. */
#include "cv_test_util.h"

#include <math.h>
#include <tiffio.h>

#include "cv_note.h"
#include "cv_write.h"

static const int DIMS[3] = {5, 6, 4};

typedef struct {
    int width, height;
    cv_type type;
    uint16_t compression;
    int tile;                /* tile side (a multiple of 16), 0: strips of 2 rows */
    int samples;             /* samples per pixel: 1, or 3 for RGB */
    const char *description; /* ImageDescription of the first page, or NULL */
    float xres, yres;        /* 0: no resolution tags */
    uint16_t res_unit;
} page_spec;

static page_spec spec_default(cv_type type, uint16_t compression) {
    return (page_spec){DIMS[0], DIMS[1], type, compression, 0, 1, NULL, 0, 0, RESUNIT_NONE};
}

/* The value a page holds at (x,y) of slice z, as the type stores it. */
static double page_value(cv_type type, int x, int y, int z) {
    double v = cvt_value(x, y, z);
    return type == CV_INT16 ? -v : type == CV_FLOAT ? v + 0.25 : v;
}

static void put_sample(unsigned char *p, cv_type type, double v) {
    uint8_t u8 = (uint8_t)v;
    uint16_t u16 = (uint16_t)v;
    int16_t i16 = (int16_t)v;
    float f = (float)v;
    const void *src = type == CV_UINT8    ? (const void *)&u8
                      : type == CV_UINT16 ? (const void *)&u16
                      : type == CV_INT16  ? (const void *)&i16
                                          : (const void *)&f;
    memcpy(p, src, cv_type_size(type));
}

static void set_fields(TIFF *t, const page_spec *s, int first) {
    size_t size = cv_type_size(s->type);
    TIFFSetField(t, TIFFTAG_IMAGEWIDTH, (uint32_t)s->width);
    TIFFSetField(t, TIFFTAG_IMAGELENGTH, (uint32_t)s->height);
    TIFFSetField(t, TIFFTAG_BITSPERSAMPLE, (uint16_t)(8 * size));
    TIFFSetField(t, TIFFTAG_SAMPLESPERPIXEL, (uint16_t)s->samples);
    TIFFSetField(t, TIFFTAG_SAMPLEFORMAT,
                 (uint16_t)(s->type == CV_FLOAT   ? SAMPLEFORMAT_IEEEFP
                            : s->type == CV_INT16 ? SAMPLEFORMAT_INT
                                                  : SAMPLEFORMAT_UINT));
    TIFFSetField(t, TIFFTAG_PHOTOMETRIC,
                 (uint16_t)(s->samples == 3 ? PHOTOMETRIC_RGB : PHOTOMETRIC_MINISBLACK));
    TIFFSetField(t, TIFFTAG_PLANARCONFIG, (uint16_t)PLANARCONFIG_CONTIG);
    TIFFSetField(t, TIFFTAG_COMPRESSION, s->compression);
    if (s->tile) {
        TIFFSetField(t, TIFFTAG_TILEWIDTH, (uint32_t)s->tile);
        TIFFSetField(t, TIFFTAG_TILELENGTH, (uint32_t)s->tile);
    } else {
        TIFFSetField(t, TIFFTAG_ROWSPERSTRIP, (uint32_t)2);
    }
    if (first && s->description)
        TIFFSetField(t, TIFFTAG_IMAGEDESCRIPTION, s->description);
    if (s->xres > 0) {
        TIFFSetField(t, TIFFTAG_XRESOLUTION, s->xres);
        TIFFSetField(t, TIFFTAG_YRESOLUTION, s->yres);
        TIFFSetField(t, TIFFTAG_RESOLUTIONUNIT, s->res_unit);
    }
}

/* Slice z as the current page, strips or tiles. */
static void write_page(TIFF *t, const page_spec *s, int z, int first) {
    set_fields(t, s, first);
    size_t size = cv_type_size(s->type) * (size_t)s->samples;
    if (!s->tile) {
        unsigned char *row = malloc((size_t)s->width * size);
        for (int y = 0; y < s->height; y++) {
            for (int x = 0; x < s->width; x++)
                for (int c = 0; c < s->samples; c++)
                    put_sample(row + x * size + c * cv_type_size(s->type), s->type,
                               page_value(s->type, x, y, z));
            assert_int_equal(TIFFWriteScanline(t, row, (uint32_t)y, 0), 1);
        }
        free(row);
    } else {
        unsigned char *tile = calloc((size_t)s->tile * s->tile, size);
        for (int y0 = 0; y0 < s->height; y0 += s->tile)
            for (int x0 = 0; x0 < s->width; x0 += s->tile) {
                for (int y = 0; y < s->tile; y++)
                    for (int x = 0; x < s->tile; x++)
                        put_sample(tile + ((size_t)y * s->tile + x) * size, s->type,
                                   x0 + x < s->width && y0 + y < s->height
                                       ? page_value(s->type, x0 + x, y0 + y, z)
                                       : 99);
                assert_true(TIFFWriteTile(t, tile, (uint32_t)x0, (uint32_t)y0, 0, 0) > 0);
            }
        free(tile);
    }
    assert_int_equal(TIFFWriteDirectory(t), 1);
}

/* Slices z0 .. z0 + pages - 1 as the pages of one file. */
static const char *write_tiff(const char *path, const page_spec *s, int z0, int pages) {
    TIFF *t = TIFFOpen(path, "w");
    assert_non_null(t);
    for (int z = z0; z < z0 + pages; z++)
        write_page(t, s, z, z == z0);
    TIFFClose(t);
    return path;
}

/* The stack's values: page_value of each voxel, exactly. */
static void check_stack(const cv_volume *vol, cv_type type, int width, int height) {
    assert_int_equal(vol->dims[0], width);
    assert_int_equal(vol->dims[1], height);
    assert_int_equal(vol->dims[2], DIMS[2]);
    assert_int_equal(vol->type, type);
    size_t i = 0;
    for (int z = 0; z < DIMS[2]; z++)
        for (int y = 0; y < height; y++)
            for (int x = 0; x < width; x++, i++)
                if (vol->data[i] != (float)page_value(type, x, y, z))
                    fail_msg("voxel (%d,%d,%d) = %g, want %g", x, y, z, vol->data[i],
                             page_value(type, x, y, z));
}

static void read_stack(const char *path, cv_volume *vol) {
    cv_note_clear();
    cvt_read_ok(path, vol);
}

static void check_spacing(const cv_volume *vol, double sx, double sy, double sz) {
    cvt_check_aligned(vol, (const double[3]){sx, sy, sz}, (const double[3]){0, 0, 0}, 1e-6);
}

/* One 4-page file, uint8, deflate, strips; no size in it: 1 and a note;
 * then the NRRD written from it reads back with the same voxels. */
static void test_tiff_multipage_deflate(void **state) {
    (void)state;
    page_spec s = spec_default(CV_UINT8, COMPRESSION_ADOBE_DEFLATE);
    cv_volume vol;
    read_stack(write_tiff(cvt_path("multi.tif"), &s, 0, 4), &vol);
    check_stack(&vol, CV_UINT8, DIMS[0], DIMS[1]);
    check_spacing(&vol, 1, 1, 1);
    assert_non_null(strstr(cv_note_last(), "TIFF stack of 4 pages from 1 file"));
    assert_non_null(strstr(cv_note_last(), "none in the file: 1,1,1"));
    ivr_err err = {0};
    vol.spacing[2] = 2.5;
    assert_int_equal(cv_write_nrrd(cvt_path("multi.nrrd"), &vol, 0, &err), 0);
    cv_volume_free(&vol);
    cvt_read_ok(cvt_path("multi.nrrd"), &vol);
    check_stack(&vol, CV_UINT8, DIMS[0], DIMS[1]);
    check_spacing(&vol, 1, 1, 2.5);
    cv_volume_free(&vol);
}

/* A folder of 2-D uint16 LZW files numbered 1, 2, 9, 10: natural order
 * (byte order would put 10 second); ImageJ's description gives the size. */
static void test_tiff_folder_lzw_natural_order(void **state) {
    (void)state;
    const char *dir = cvt_path("folder");
    mkdir(dir, 0755);
    static const int numbers[4] = {1, 2, 9, 10};
    page_spec s = spec_default(CV_UINT16, COMPRESSION_LZW);
    s.description = "ImageJ=1.54f\nimages=4\nslices=4\nunit=micron\nspacing=2.5\n";
    s.xres = 4, s.yres = 2;
    for (int z = 0; z < 4; z++) {
        char name[4200];
        snprintf(name, sizeof name, "%s/p_%d.tif", dir, numbers[z]);
        write_tiff(name, &s, z, 1);
    }
    char other[4200];
    snprintf(other, sizeof other, "%s/notes.txt", dir);
    cvt_write_text(other, "not a slice\n");
    cv_volume vol;
    read_stack(dir, &vol);
    check_stack(&vol, CV_UINT16, DIMS[0], DIMS[1]);
    check_spacing(&vol, 0.25, 0.5, 2.5);
    assert_non_null(strstr(cv_note_last(), "from 4 files"));
    assert_non_null(strstr(cv_note_last(), "ImageJ"));
    cv_volume_free(&vol);
}

/* slice_%02d.tif from 00, and a glob; int16 PackBits with negative values;
 * resolution tags in centimetres give x and y (z stays 1). */
static void test_tiff_pattern_and_glob(void **state) {
    (void)state;
    page_spec s = spec_default(CV_INT16, COMPRESSION_PACKBITS);
    s.xres = 1000, s.yres = 500, s.res_unit = RESUNIT_CENTIMETER;
    for (int z = 0; z < 4; z++) {
        char name[64];
        snprintf(name, sizeof name, "slice_%02d.tif", z);
        write_tiff(cvt_path(name), &s, z, 1);
    }
    cv_volume vol;
    read_stack(cvt_path("slice_%02d.tif"), &vol);
    check_stack(&vol, CV_INT16, DIMS[0], DIMS[1]);
    check_spacing(&vol, 10, 20, 1);
    assert_non_null(strstr(cv_note_last(), "XResolution/YResolution"));
    cv_volume_free(&vol);
    read_stack(cvt_path("slice_0?.tif"), &vol);
    check_stack(&vol, CV_INT16, DIMS[0], DIMS[1]);
    cv_volume_free(&vol);
}

/* Float, tiled 16x16 over 20x18 pixels (edge tiles partly outside), no
 * compression, in one file; OME-XML sizes, one of them in nanometres. */
static void test_tiff_float_tiles_ome(void **state) {
    (void)state;
    page_spec s = spec_default(CV_FLOAT, COMPRESSION_NONE);
    s.width = 20, s.height = 18, s.tile = 16;
    s.description = "<?xml version=\"1.0\"?><OME xmlns=\"http://www.openmicroscopy.org/Schemas/"
                    "OME/2016-06\"><Image ID=\"Image:0\"><Pixels DimensionOrder=\"XYZCT\" "
                    "ID=\"Pixels:0\" PhysicalSizeX=\"0.5\" PhysicalSizeY=\"250\" "
                    "PhysicalSizeYUnit=\"nm\" PhysicalSizeZ=\"2.0\" SizeC=\"1\" SizeT=\"1\" "
                    "SizeX=\"20\" SizeY=\"18\" SizeZ=\"4\" Type=\"float\"></Pixels></Image>"
                    "</OME>";
    cv_volume vol;
    read_stack(write_tiff(cvt_path("ome.ome.tif"), &s, 0, 4), &vol);
    check_stack(&vol, CV_FLOAT, 20, 18);
    check_spacing(&vol, 0.5, 0.25, 2);
    assert_non_null(strstr(cv_note_last(), "OME-XML PhysicalSizeX/Y/Z, in micrometres"));
    cv_volume_free(&vol);
}

static void expect_error(const char *path, const char *want) {
    cv_volume vol;
    ivr_err err = {0};
    assert_int_equal(cv_read(path, NULL, &vol, &err), -1);
    print_message("    %s\n", err.msg);
    assert_null(vol.data);
    if (!strstr(err.msg, want))
        fail_msg("message \"%s\" lacks \"%s\"", err.msg, want);
}

static void test_tiff_refused(void **state) {
    (void)state;
    /* Page 2 smaller than the others. */
    const char *path = cvt_path("mismatch.tif");
    TIFF *t = TIFFOpen(path, "w");
    page_spec s = spec_default(CV_UINT8, COMPRESSION_NONE);
    page_spec small = s;
    small.height = 4;
    write_page(t, &s, 0, 1);
    write_page(t, &s, 1, 0);
    write_page(t, &small, 2, 0);
    TIFFClose(t);
    expect_error(path, "mismatch.tif: page 2 is 5x4 uint8, the first page 5x6 uint8: every page");
    /* A folder whose files differ in type. */
    const char *dir = cvt_path("mixed");
    mkdir(dir, 0755);
    char name[4200];
    snprintf(name, sizeof name, "%s/a_0.tif", dir);
    write_tiff(name, &s, 0, 1);
    page_spec wide = spec_default(CV_UINT16, COMPRESSION_NONE);
    snprintf(name, sizeof name, "%s/a_1.tif", dir);
    write_tiff(name, &wide, 1, 1);
    expect_error(dir, "a_1.tif page 0 is 5x6 uint16, the first page 5x6 uint8");
    /* RGB. */
    page_spec rgb = spec_default(CV_UINT8, COMPRESSION_LZW);
    rgb.samples = 3;
    expect_error(write_tiff(cvt_path("rgb.tif"), &rgb, 0, 1),
                 "rgb.tif: page 0: TIFF page has 3 samples per pixel (RGB or another colour");
    /* Text named .tif. */
    cvt_write_text(cvt_path("text.tif"), "hello, not a TIFF\n");
    expect_error(cvt_path("text.tif"), "text.tif: not a readable TIFF (Not a TIFF");
    /* A pattern of multi-page files. */
    write_tiff(cvt_path("two_0.tif"), &s, 0, 2);
    write_tiff(cvt_path("two_1.tif"), &s, 0, 2);
    expect_error(cvt_path("two_%d.tif"), "two_0.tif has 2 pages: a stack of files needs one");
    /* An OME-TIFF with two channels. */
    s.description = "<OME><Image><Pixels SizeC=\"2\" SizeT=\"1\" SizeZ=\"2\"></Pixels></Image>"
                    "</OME>";
    expect_error(write_tiff(cvt_path("channels.tif"), &s, 0, 4),
                 "holds 2 channels x time points per z slice");
    /* A pattern nothing matches. */
    expect_error(cvt_path("none_%03d.tif"), "no file matches the pattern");
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_tiff_multipage_deflate),
        cmocka_unit_test(test_tiff_folder_lzw_natural_order),
        cmocka_unit_test(test_tiff_pattern_and_glob),
        cmocka_unit_test(test_tiff_float_tiles_ome),
        cmocka_unit_test(test_tiff_refused),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
