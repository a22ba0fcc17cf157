/* TIFF stacks through libtiff: the pages of one multi-page TIFF, or the
 * 2-D TIFFs of a folder, pattern or glob (tiff_stack.c), are the z slices;
 * row 0 of a page is y = 0, column 0 is x = 0. One sample per pixel: 8- or
 * 16-bit integers (either sign), 32-bit integers, 32- or 64-bit float; any
 * compression libtiff decodes (deflate, LZW, PackBits, ...), strips or
 * tiles. Every page must have the first page's size and type. Reduced-
 * resolution pages (thumbnails) are skipped. The voxel size comes from the
 * first page's metadata (tiff_spacing.c), and a note says from where. */
#include "cv_read.h"

#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <tiffio.h>

#include "cv_io.h"
#include "cv_note.h"
#include "tiff_internal.h"

/* The most bytes of voxels one byte of file may decode to: above the best
 * ratio of deflate (1032) and of TIFF's LZW on constant data (about 1400),
 * so that a small file cannot make the reader allocate gigabytes. */
#define TIFF_MAX_RATIO 4096

/* libtiff reports through handlers; the last error is kept for our message
 * and warnings (unknown tags and the like) are dropped. */
static char tiff_last_error[256];

static void tiff_error_handler(const char *module, const char *fmt, va_list ap) {
    (void)module;
    vsnprintf(tiff_last_error, sizeof tiff_last_error, fmt, ap);
}

static void tiff_quiet(void) {
    TIFFSetErrorHandler(tiff_error_handler);
    TIFFSetWarningHandler(NULL);
    tiff_last_error[0] = '\0';
}

/* One page's layout. */
typedef struct {
    uint32_t width, height;
    uint16_t bits, format, samples, photometric;
    int tiled;
    cv_type type;
} tiff_page;

static int tiff_type_of(const tiff_page *p, cv_type *type) {
    static const struct {
        uint16_t format, bits;
        cv_type type;
    } map[] = {
        {SAMPLEFORMAT_UINT, 8, CV_UINT8},    {SAMPLEFORMAT_INT, 8, CV_INT8},
        {SAMPLEFORMAT_UINT, 16, CV_UINT16},  {SAMPLEFORMAT_INT, 16, CV_INT16},
        {SAMPLEFORMAT_UINT, 32, CV_UINT32},  {SAMPLEFORMAT_INT, 32, CV_INT32},
        {SAMPLEFORMAT_IEEEFP, 32, CV_FLOAT}, {SAMPLEFORMAT_IEEEFP, 64, CV_DOUBLE},
    };
    for (size_t i = 0; i < sizeof map / sizeof map[0]; i++)
        if (map[i].format == p->format && map[i].bits == p->bits) {
            *type = map[i].type;
            return 0;
        }
    return -1;
}

static const char *tiff_format_name(uint16_t format) {
    return format == SAMPLEFORMAT_UINT     ? "unsigned"
           : format == SAMPLEFORMAT_INT    ? "signed"
           : format == SAMPLEFORMAT_IEEEFP ? "float"
                                           : "other";
}

/* The current directory's layout; refuses what is no scalar image. */
static int tiff_page_read(TIFF *tif, tiff_page *p, ivr_err *err) {
    memset(p, 0, sizeof *p);
    TIFFGetFieldDefaulted(tif, TIFFTAG_BITSPERSAMPLE, &p->bits);
    TIFFGetFieldDefaulted(tif, TIFFTAG_SAMPLEFORMAT, &p->format);
    TIFFGetFieldDefaulted(tif, TIFFTAG_SAMPLESPERPIXEL, &p->samples);
    if (!TIFFGetField(tif, TIFFTAG_PHOTOMETRIC, &p->photometric))
        p->photometric = PHOTOMETRIC_MINISBLACK;
    if (!TIFFGetField(tif, TIFFTAG_IMAGEWIDTH, &p->width) ||
        !TIFFGetField(tif, TIFFTAG_IMAGELENGTH, &p->height) || p->width < 1 || p->height < 1 ||
        p->width > INT32_MAX || p->height > INT32_MAX)
        return ivr_fail(err, "bad TIFF page: no image width and length");
    p->tiled = TIFFIsTiled(tif);
    if (p->samples != 1 || p->photometric == PHOTOMETRIC_RGB ||
        p->photometric == PHOTOMETRIC_YCBCR || p->photometric == PHOTOMETRIC_SEPARATED)
        return ivr_fail(err,
                        "TIFF page has %u samples per pixel (RGB or another colour image): "
                        "ivr-convert reads one scalar per pixel; convert it to grey first",
                        (unsigned)p->samples);
    if (p->photometric == PHOTOMETRIC_PALETTE)
        return ivr_fail(err, "TIFF page is a palette (colour-mapped) image: need grey values");
    if (tiff_type_of(p, &p->type) != 0)
        return ivr_fail(err,
                        "TIFF page has %u-bit %s samples: need 8- or 16-bit integers, 32-bit "
                        "integers, or 32/64-bit float",
                        (unsigned)p->bits, tiff_format_name(p->format));
    return 0;
}

static int tiff_page_same(const tiff_page *a, const tiff_page *b) {
    return a->width == b->width && a->height == b->height && a->type == b->type;
}

/* Strips: each strip decoded whole (any compression), its rows copied. */
static int tiff_read_strips(TIFF *tif, const tiff_page *p, unsigned char *buf, tmsize_t cap,
                            float *dst, ivr_err *err) {
    uint32_t rows_per = p->height;
    TIFFGetFieldDefaulted(tif, TIFFTAG_ROWSPERSTRIP, &rows_per);
    if (rows_per < 1 || rows_per > p->height)
        rows_per = p->height;
    size_t row_bytes = (size_t)p->width * (p->bits / 8);
    for (uint32_t row = 0; row < p->height; row += rows_per) {
        uint32_t rows = p->height - row < rows_per ? p->height - row : rows_per;
        tmsize_t want = (tmsize_t)(rows * row_bytes);
        tstrip_t strip = TIFFComputeStrip(tif, row, 0);
        if (want > cap || TIFFReadEncodedStrip(tif, strip, buf, want) < want)
            return ivr_fail(err, "cannot decode TIFF strip %u%s%s", (unsigned)strip,
                            tiff_last_error[0] ? ": " : " (truncated file?)", tiff_last_error);
        cv_decode(buf, p->type, cv_host_big_endian(), (size_t)rows * p->width,
                  dst + (size_t)row * p->width);
    }
    return 0;
}

/* Tiles: each tile decoded whole, the part inside the image copied. */
static int tiff_read_tiles(TIFF *tif, const tiff_page *p, unsigned char *buf, tmsize_t cap,
                           float *dst, ivr_err *err) {
    uint32_t tw = 0, th = 0;
    if (!TIFFGetField(tif, TIFFTAG_TILEWIDTH, &tw) || !TIFFGetField(tif, TIFFTAG_TILELENGTH, &th) ||
        tw < 1 || th < 1 || (size_t)tw * th * (p->bits / 8) > (size_t)cap)
        return ivr_fail(err, "bad TIFF tiles (%ux%u)", (unsigned)tw, (unsigned)th);
    size_t size = p->bits / 8;
    float *line = malloc((size_t)tw * sizeof *line);
    if (!line)
        return ivr_fail(err, "out of memory for a TIFF tile");
    int rc = 0;
    for (uint32_t y0 = 0; rc == 0 && y0 < p->height; y0 += th)
        for (uint32_t x0 = 0; rc == 0 && x0 < p->width; x0 += tw) {
            if (TIFFReadTile(tif, buf, x0, y0, 0, 0) < (tmsize_t)((size_t)tw * th * size)) {
                rc = ivr_fail(err, "cannot decode the TIFF tile at %u,%u%s%s", (unsigned)x0,
                              (unsigned)y0, tiff_last_error[0] ? ": " : " (truncated file?)",
                              tiff_last_error);
                break;
            }
            uint32_t w = p->width - x0 < tw ? p->width - x0 : tw;
            uint32_t h = p->height - y0 < th ? p->height - y0 : th;
            for (uint32_t y = 0; y < h; y++) {
                cv_decode(buf + (size_t)y * tw * size, p->type, cv_host_big_endian(), w, line);
                memcpy(dst + (size_t)(y0 + y) * p->width + x0, line, w * sizeof *line);
            }
        }
    free(line);
    return rc;
}

static int tiff_read_page(TIFF *tif, const tiff_page *p, float *dst, ivr_err *err) {
    tmsize_t cap = p->tiled ? TIFFTileSize(tif) : TIFFStripSize(tif);
    if (cap <= 0)
        return ivr_fail(err, "bad TIFF page: %s size unknown", p->tiled ? "tile" : "strip");
    unsigned char *buf = malloc((size_t)cap);
    if (!buf)
        return ivr_fail(err, "out of memory for a TIFF %s", p->tiled ? "tile" : "strip");
    int rc = p->tiled ? tiff_read_tiles(tif, p, buf, cap, dst, err)
                      : tiff_read_strips(tif, p, buf, cap, dst, err);
    free(buf);
    return rc;
}

/* Whether the current page is a reduced-resolution copy (a thumbnail). */
static int tiff_page_reduced(TIFF *tif) {
    uint32_t subfile = 0;
    return TIFFGetField(tif, TIFFTAG_SUBFILETYPE, &subfile) && (subfile & FILETYPE_REDUCEDIMAGE);
}

/* The state of a stack being read: its first page's layout, the volume. */
typedef struct {
    const tiff_files *files;
    tiff_page first;
    long long file_bytes; /* of every file: caps the voxels (TIFF_MAX_RATIO) */
    int pages;            /* full-resolution pages */
    double spacing[3];
    char spacing_source[160];
    long planes_per_z;
} tiff_stack;

/* How messages name file f: by its name in a stack of files; the one file
 * of a multi-page stack is the path cv_read puts before the message. */
static const char *tiff_label(const tiff_stack *s, size_t f, char *buf, size_t len) {
    if (s->files->count == 1)
        return "";
    snprintf(buf, len, "%s ", s->files->names[f]);
    return buf;
}

static TIFF *tiff_open(const char *name, const char *label, ivr_err *err) {
    tiff_last_error[0] = '\0';
    TIFF *tif = TIFFOpen(name, "rm"); /* "m": read, not memory-mapped */
    if (!tif && tiff_last_error[0])
        ivr_fail(err, "%snot a readable TIFF (%s)", label, tiff_last_error);
    else if (!tif)
        ivr_fail(err, "%snot a readable TIFF", label);
    return tif;
}

/* The first page's metadata: the voxel size and OME's planes. */
static void tiff_stack_meta(TIFF *tif, tiff_stack *s) {
    char *description = NULL;
    float xres = 0, yres = 0;
    uint16_t unit = RESUNIT_NONE; /* unless the file names one (the default inch is no size) */
    TIFFGetField(tif, TIFFTAG_IMAGEDESCRIPTION, &description);
    TIFFGetField(tif, TIFFTAG_XRESOLUTION, &xres);
    TIFFGetField(tif, TIFFTAG_YRESOLUTION, &yres);
    TIFFGetField(tif, TIFFTAG_RESOLUTIONUNIT, &unit);
    tiff_spacing(description, xres, yres, unit, s->spacing, s->spacing_source,
                 sizeof s->spacing_source);
    s->planes_per_z = tiff_ome_planes_per_z(description);
}

/* Pass 1: every page's layout, checked against the first; counts pages. */
static int tiff_stack_scan(tiff_stack *s, ivr_err *err) {
    for (size_t f = 0; f < s->files->count; f++) {
        const char *name = s->files->names[f];
        char buf[4200];
        const char *label = tiff_label(s, f, buf, sizeof buf);
        long long bytes = cv_file_size(name);
        s->file_bytes += bytes > 0 ? bytes : 0;
        TIFF *tif = tiff_open(name, label, err);
        if (!tif)
            return -1;
        int in_file = 0, rc = 0;
        do {
            if (tiff_page_reduced(tif))
                continue;
            tiff_page p;
            if (tiff_page_read(tif, &p, err) != 0) {
                rc = ivr_fail_prefix(err, "%spage %d", label, in_file);
                break;
            }
            if (s->pages == 0) {
                s->first = p;
                tiff_stack_meta(tif, s);
            } else if (!tiff_page_same(&p, &s->first)) {
                rc = ivr_fail(err,
                              "%spage %d is %ux%u %s, the first page %ux%u %s: every page "
                              "of a stack must have the same size and type",
                              label, in_file, (unsigned)p.width, (unsigned)p.height,
                              cv_type_name(p.type), (unsigned)s->first.width,
                              (unsigned)s->first.height, cv_type_name(s->first.type));
                break;
            }
            in_file++;
            s->pages++;
        } while (s->pages < INT32_MAX && TIFFReadDirectory(tif));
        TIFFClose(tif);
        if (rc != 0)
            return -1;
        if (s->files->count > 1 && in_file != 1)
            return ivr_fail(err,
                            "%s has %d pages: a stack of files needs one 2-D image per file "
                            "(or give one multi-page TIFF)",
                            name, in_file);
    }
    return 0;
}

/* The stack's sizes make sense and fit what the files can hold. */
static int tiff_stack_check(const tiff_stack *s, int dims[3], ivr_err *err) {
    if (s->pages == 0)
        return ivr_fail(err, "the TIFF has no full-resolution page");
    if (s->planes_per_z > 1)
        return ivr_fail(err,
                        "the OME-TIFF holds %ld channels x time points per z slice: "
                        "ivr-convert reads a single z stack; split it first",
                        s->planes_per_z);
    dims[0] = (int)s->first.width;
    dims[1] = (int)s->first.height;
    dims[2] = s->pages;
    size_t n = cv_voxel_count(dims, s->first.bits / 8);
    if (n == 0 || cv_voxel_count(dims, sizeof(float)) == 0)
        return ivr_fail(err, "TIFF stack %dx%dx%d is too large", dims[0], dims[1], dims[2]);
    if ((double)n > (double)s->file_bytes * TIFF_MAX_RATIO + 65536)
        return ivr_fail(err,
                        "TIFF stack %dx%dx%d (%zu bytes of voxels) cannot come from %lld bytes "
                        "of files (corrupt header?)",
                        dims[0], dims[1], dims[2], n, s->file_bytes);
    return 0;
}

/* Pass 2: the pages' voxels, slice after slice. */
static int tiff_stack_read(const tiff_stack *s, cv_volume *vol, ivr_err *err) {
    size_t slice = (size_t)vol->dims[0] * vol->dims[1];
    int z = 0;
    for (size_t f = 0; f < s->files->count; f++) {
        char buf[4200];
        const char *label = tiff_label(s, f, buf, sizeof buf);
        TIFF *tif = tiff_open(s->files->names[f], label, err);
        if (!tif)
            return -1;
        int rc = 0, in_file = 0;
        do {
            if (tiff_page_reduced(tif))
                continue;
            tiff_page p;
            rc = tiff_page_read(tif, &p, err);
            if (rc == 0)
                rc = tiff_read_page(tif, &p, vol->data + (size_t)z * slice, err);
            if (rc != 0)
                rc = ivr_fail_prefix(err, "%spage %d", label, in_file);
            z++, in_file++;
        } while (rc == 0 && z < s->pages && TIFFReadDirectory(tif));
        TIFFClose(tif);
        if (rc != 0)
            return -1;
    }
    return 0;
}

int cv_read_tiff(const char *path, cv_volume *vol, ivr_err *err) {
    tiff_quiet();
    tiff_files files;
    if (tiff_files_list(path, &files, err) != 0)
        return -1;
    tiff_stack s;
    memset(&s, 0, sizeof s);
    s.files = &files;
    int dims[3];
    int rc = tiff_stack_scan(&s, err);
    if (rc == 0)
        rc = tiff_stack_check(&s, dims, err);
    if (rc == 0)
        rc = cv_volume_alloc(vol, dims, err);
    if (rc == 0)
        rc = tiff_stack_read(&s, vol, err);
    size_t count = files.count;
    tiff_files_free(&files);
    if (rc != 0)
        return -1;
    vol->type = s.first.type;
    memcpy(vol->spacing, s.spacing, sizeof vol->spacing);
    cv_note("TIFF stack of %d page%s from %zu file%s; spacing %g,%g,%g: %s", s.pages,
            s.pages == 1 ? "" : "s", count, count == 1 ? "" : "s", s.spacing[0], s.spacing[1],
            s.spacing[2], s.spacing_source);
    return 0;
}
