/* Conversion advice that runs as printed (advice.h). The NIfTI header is
 * read here with zlib (gzread reads plain files too), only for the fields
 * that decide the options: the dims, the sform or qform. */
#include "input/advice.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#include <zlib.h>

#define ADVICE_OBLIQUE_RAD 1e-4 /* ivr-convert snaps axes closer than this */

typedef struct {
    const unsigned char *p;
    int swap;
} advice_bytes;

static uint64_t advice_word(const advice_bytes *b, size_t at, int size) {
    uint64_t v = 0;
    for (int i = 0; i < size; i++) {
        int k = b->swap ? i : size - 1 - i; /* little-endian unless swapped */
        v = v << 8 | b->p[at + (size_t)k];
    }
    return v;
}

static double advice_float(const advice_bytes *b, size_t at) {
    uint32_t u = (uint32_t)advice_word(b, at, 4);
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

static double advice_double(const advice_bytes *b, size_t at) {
    uint64_t u = advice_word(b, at, 8);
    double d;
    memcpy(&d, &u, sizeof d);
    return d;
}

/* The fields that matter, from a NIfTI-1 or NIfTI-2 header. */
typedef struct {
    int64_t dim[8];
    int qform_code, sform_code;
    double quatern[3], qfac, srow[3][4];
} advice_nifti;

static int advice_parse(const unsigned char *h, size_t n, advice_nifti *out) {
    advice_bytes b = {h, 0};
    if (n < 348)
        return -1;
    uint32_t size = (uint32_t)advice_word(&b, 0, 4);
    if (size != 348 && size != 540) {
        b.swap = 1;
        size = (uint32_t)advice_word(&b, 0, 4);
    }
    int two = size == 540;
    if ((size != 348 && !two) || (two && n < 540))
        return -1;
    for (int i = 0; i < 8; i++)
        out->dim[i] = two ? (int64_t)advice_word(&b, 16 + 8 * (size_t)i, 8)
                          : (int16_t)advice_word(&b, 40 + 2 * (size_t)i, 2);
    out->qfac = two ? advice_double(&b, 104) : advice_float(&b, 76);
    out->qform_code = two ? (int32_t)advice_word(&b, 344, 4) : (int16_t)advice_word(&b, 252, 2);
    out->sform_code = two ? (int32_t)advice_word(&b, 348, 4) : (int16_t)advice_word(&b, 254, 2);
    for (int i = 0; i < 3; i++)
        out->quatern[i] =
            two ? advice_double(&b, 352 + 8 * (size_t)i) : advice_float(&b, 256 + 4 * (size_t)i);
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 4; c++)
            out->srow[r][c] = two ? advice_double(&b, 400 + 32 * (size_t)r + 8 * (size_t)c)
                                  : advice_float(&b, 280 + 16 * (size_t)r + 4 * (size_t)c);
    return 0;
}

/* Column k of the index-to-world rotation: the sform's when sform_code > 0,
 * else the qform's quaternion (as nifticlib builds it), else identity. */
static void advice_axes(const advice_nifti *h, double axis[3][3]) {
    if (h->sform_code > 0) {
        for (int k = 0; k < 3; k++)
            for (int w = 0; w < 3; w++)
                axis[k][w] = h->srow[w][k];
        return;
    }
    double b = h->quatern[0], c = h->quatern[1], d = h->quatern[2];
    double a = 1 - (b * b + c * c + d * d);
    a = h->qform_code > 0 && a > 0 ? sqrt(a) : (h->qform_code > 0 ? 0 : 1);
    if (h->qform_code <= 0)
        b = c = d = 0;
    const double r[3][3] = {
        {a * a + b * b - c * c - d * d, 2 * (b * c - a * d), 2 * (b * d + a * c)},
        {2 * (b * c + a * d), a * a + c * c - b * b - d * d, 2 * (c * d - a * b)},
        {2 * (b * d - a * c), 2 * (c * d + a * b), a * a + d * d - c * c - b * b}};
    double qfac = h->qfac < 0 ? -1 : 1;
    for (int k = 0; k < 3; k++)
        for (int w = 0; w < 3; w++)
            axis[k][w] = r[w][k] * (k == 2 ? qfac : 1);
}

/* Whether an index axis runs more than ADVICE_OBLIQUE_RAD off its nearest
 * world axis. */
static int advice_oblique(const advice_nifti *h) {
    double axis[3][3];
    advice_axes(h, axis);
    for (int k = 0; k < 3; k++) {
        double norm = 0, top = 0;
        for (int w = 0; w < 3; w++) {
            norm += axis[k][w] * axis[k][w];
            top = fabs(axis[k][w]) > top ? fabs(axis[k][w]) : top;
        }
        if (norm > 0 && acos(fmin(1.0, top / sqrt(norm))) > ADVICE_OBLIQUE_RAD)
            return 1;
    }
    return 0;
}

void advice_nifti_options(const char *path, char *out, size_t len) {
    unsigned char h[540];
    advice_nifti hdr;
    out[0] = '\0';
    gzFile f = gzopen(path, "rb");
    if (!f)
        return;
    int n = gzread(f, h, sizeof h);
    gzclose(f);
    if (n <= 0 || advice_parse(h, (size_t)n, &hdr) != 0)
        return;
    int four_d = hdr.dim[0] >= 4 && hdr.dim[4] > 1;
    snprintf(out, len, "%s%s", four_d ? " --volume 0" : "",
             advice_oblique(&hdr) ? " --oblique resample" : "");
}

void advice_free_output(const char *stem, char *out, size_t len) {
    struct stat st;
    snprintf(out, len, "%s.nrrd", stem);
    for (int k = 1; k < 1000 && stat(out, &st) == 0; k++)
        snprintf(out, len, "%s-%d.nrrd", stem, k);
}

void advice_folder_of(const char *path, char *out, size_t len) {
    const char *slash = strrchr(path, '/');
    if (!slash)
        snprintf(out, len, ".");
    else
        snprintf(out, len, "%.*s", slash == path ? 1 : (int)(slash - path), path);
}
