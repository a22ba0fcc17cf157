/* MRC2014 and CCP4 maps (.mrc, .map, .ccp4): a 1024-byte header of 4-byte
 * words, NSYMBT bytes of extended header, then the voxels with columns
 * fastest, then rows, then sections. MAPC/MAPR/MAPS say which of x, y, z
 * the columns, rows and sections run along; the voxels are put in x,y,z
 * order here. Voxel size is cell length / grid intervals (MX MY MZ) per
 * axis, the voxel steps run along the cell's edges (a skewed cell, with
 * angles other than 90 degrees, is a sheared grid); the origin is ORIGIN (MRC2014 words 50-52) when
 * set, else the start indices NXSTART.. times the voxel size (CCP4). The machine stamp gives the
 * byte order. */
#include "cv_read.h"

#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "cv_io.h"
#include "cv_orient.h"
#include "cv_slab.h"
#include "cv_reorder.h"

#define MRC_HEADER_BYTES 1024

/* Header words, 0-based (the format description counts from 1). */
enum {
    MRC_W_N = 0,       /* NX NY NZ: columns, rows, sections */
    MRC_W_MODE = 3,    /* voxel type */
    MRC_W_START = 4,   /* NXSTART NYSTART NZSTART */
    MRC_W_M = 7,       /* MX MY MZ: grid intervals along the cell */
    MRC_W_CELL = 10,   /* cell lengths along x, y, z */
    MRC_W_ANGLES = 13, /* cell angles */
    MRC_W_MAP = 16,    /* MAPC MAPR MAPS */
    MRC_W_ISPG = 22,   /* space group; 401: a stack of volumes */
    MRC_W_NSYMBT = 23, /* extended header bytes */
    MRC_W_IMOD_STAMP = 38,
    MRC_W_IMOD_FLAGS = 39,
    MRC_W_ORIGIN = 49, /* MRC2014 ORIGIN x, y, z */
    MRC_W_MAGIC = 52,  /* "MAP " */
    MRC_W_MACHST = 53, /* machine stamp */
};

#define MRC_IMOD_STAMP 1146047817 /* IMOD's mark: the flags word means something */
#define MRC_IMOD_SIGNED_BYTES 1

enum {
    MRC_MODE_INT8 = 0,
    MRC_MODE_INT16 = 1,
    MRC_MODE_FLOAT = 2,
    MRC_MODE_UINT16 = 6,
    MRC_MODE_FLOAT16 = 12
};

typedef struct {
    const unsigned char *bytes;
    int big_endian;
} mrc_words;

static uint32_t mrc_u32(const mrc_words *h, int word) {
    const unsigned char *p = h->bytes + 4 * word;
    if (h->big_endian)
        return (uint32_t)p[0] << 24 | (uint32_t)p[1] << 16 | (uint32_t)p[2] << 8 | p[3];
    return (uint32_t)p[3] << 24 | (uint32_t)p[2] << 16 | (uint32_t)p[1] << 8 | p[0];
}

static int32_t mrc_i32(const mrc_words *h, int word) {
    uint32_t u = mrc_u32(h, word);
    int32_t v;
    memcpy(&v, &u, sizeof v);
    return v;
}

static double mrc_f32(const mrc_words *h, int word) {
    uint32_t u = mrc_u32(h, word);
    float v;
    memcpy(&v, &u, sizeof v);
    return v;
}

static int mrc_mode_known(int32_t mode) {
    return mode == MRC_MODE_INT8 || mode == MRC_MODE_INT16 || mode == MRC_MODE_FLOAT ||
           mode == MRC_MODE_UINT16 || mode == MRC_MODE_FLOAT16 || mode == 3 || mode == 4 ||
           mode == 101;
}

/* The machine stamp's first byte: 0x44 ("DD" or "DA") little-endian, 0x11
 * big-endian. Old files leave it zero; then the byte order under which the
 * mode and sizes make sense wins. */
static int mrc_byte_order(const unsigned char *head) {
    unsigned char stamp = head[4 * MRC_W_MACHST];
    if (stamp == 0x44 || stamp == 0x41)
        return 0;
    if (stamp == 0x11)
        return 1;
    mrc_words little = {head, 0};
    int32_t mode = mrc_i32(&little, MRC_W_MODE);
    int32_t nx = mrc_i32(&little, MRC_W_N);
    return !(mrc_mode_known(mode) && nx > 0 && nx < (1 << 24));
}

/* The voxel type of a mode; mode 0 is signed (MRC2014) unless IMOD marked
 * its bytes unsigned. */
static int mrc_voxel_type(const mrc_words *h, int32_t mode, cv_type *type, ivr_err *err) {
    switch (mode) {
    case MRC_MODE_INT8:
        *type = CV_INT8;
        if (mrc_i32(h, MRC_W_IMOD_STAMP) == MRC_IMOD_STAMP &&
            !(mrc_i32(h, MRC_W_IMOD_FLAGS) & MRC_IMOD_SIGNED_BYTES))
            *type = CV_UINT8;
        return 0;
    case MRC_MODE_INT16:
        *type = CV_INT16;
        return 0;
    case MRC_MODE_FLOAT:
    case MRC_MODE_FLOAT16: /* decoded here into float */
        *type = CV_FLOAT;
        return 0;
    case MRC_MODE_UINT16:
        *type = CV_UINT16;
        return 0;
    case 3:
    case 4:
        return ivr_fail(err, "MRC mode %d (complex values) is not supported: need a real map",
                        (int)mode);
    case 101:
        return ivr_fail(err, "MRC mode 101 (4-bit values) is not supported");
    default:
        return ivr_fail(err,
                        "unsupported MRC mode %d (need 0 int8, 1 int16, 2 float32, 6 uint16 or "
                        "12 float16)",
                        (int)mode);
    }
}

typedef struct {
    int dims[3];    /* columns, rows, sections */
    int axis_of[3]; /* volume axis (0 x, 1 y, 2 z) of columns, rows, sections */
    int32_t mode;
    cv_type type;
    size_t voxel_bytes; /* in the file: 2 for float16 */
    long long nsymbt;
    double step[3][3]; /* step[w]: world vector of one voxel along volume axis w */
    double origin[3];  /* x, y, z */
} mrc_header;

static int mrc_axes(const mrc_words *h, mrc_header *m, ivr_err *err) {
    int32_t map[3];
    for (int k = 0; k < 3; k++)
        map[k] = mrc_i32(h, MRC_W_MAP + k);
    if (map[0] == 0 && map[1] == 0 && map[2] == 0) { /* unset in some old files */
        map[0] = 1, map[1] = 2, map[2] = 3;
    }
    int seen[4] = {0, 0, 0, 0};
    for (int k = 0; k < 3; k++) {
        if (map[k] < 1 || map[k] > 3 || seen[map[k]]++)
            return ivr_fail(err,
                            "bad MRC header: MAPC/MAPR/MAPS = %d,%d,%d is not an order of the "
                            "axes 1,2,3",
                            (int)map[0], (int)map[1], (int)map[2]);
        m->axis_of[k] = map[k] - 1;
    }
    return 0;
}

/* The cell's edge vectors for lengths 1 in the crystallographic convention
 * (a along x, b in the x-y plane, c completing it): edge[w] of axis w. The
 * angles are alpha (b,c), beta (a,c), gamma (a,b), in degrees; all zero
 * means unset (a right-angled cell). */
static int mrc_cell_edges(const mrc_words *h, double edge[3][3], ivr_err *err) {
    double a[3], c[3], s[3];
    int unset = 1;
    for (int k = 0; k < 3; k++) {
        a[k] = mrc_f32(h, MRC_W_ANGLES + k);
        unset &= a[k] == 0;
    }
    for (int k = 0; k < 3; k++) {
        double deg = unset ? 90 : a[k];
        if (!(deg > 0 && deg < 180))
            return ivr_fail(err,
                            "bad MRC header: cell angles %g,%g,%g (each must lie between 0 "
                            "and 180 degrees)",
                            a[0], a[1], a[2]);
        /* Right angles exactly, so that a square cell stays axis-aligned. */
        c[k] = fabs(deg - 90) < 1e-3 ? 0 : cos(deg * 3.14159265358979323846 / 180);
        s[k] = sqrt(1 - c[k] * c[k]);
    }
    double cz2 = 1 - c[0] * c[0] - c[1] * c[1] - c[2] * c[2] + 2 * c[0] * c[1] * c[2];
    if (!(cz2 > 1e-9))
        return ivr_fail(err,
                        "bad MRC header: cell angles %g,%g,%g make no cell (the edges lie "
                        "in a plane)",
                        a[0], a[1], a[2]);
    const double e[3][3] = {
        {1, 0, 0}, {c[2], s[2], 0}, {c[1], (c[0] - c[1] * c[2]) / s[2], sqrt(cz2) / s[2]}};
    memcpy(edge, e, sizeof e);
    return 0;
}

/* Voxel size cell/M along x, y, z (1 where either is unset), then the
 * origin: ORIGIN when the file has the MRC2000+ layout and sets it, else
 * the start indices (in column, row, section order) in voxel steps along
 * the cell's edges. A cell whose angles are not right gives a sheared grid,
 * which cv_orient resamples (cv_orient.h). */
static int mrc_geometry(const mrc_words *h, mrc_header *m, ivr_err *err) {
    double edge[3][3] = {{0}};
    if (mrc_cell_edges(h, edge, err) != 0)
        return -1;
    for (int w = 0; w < 3; w++) {
        double cell = mrc_f32(h, MRC_W_CELL + w);
        int32_t intervals = mrc_i32(h, MRC_W_M + w);
        double s = intervals > 0 ? cell / intervals : 0;
        s = isfinite(s) && s > 0 ? s : 1.0;
        for (int c = 0; c < 3; c++)
            m->step[w][c] = s * edge[w][c];
    }
    int has_origin = 0;
    if (memcmp(h->bytes + 4 * MRC_W_MAGIC, "MAP ", 4) == 0)
        for (int w = 0; w < 3; w++) {
            m->origin[w] = mrc_f32(h, MRC_W_ORIGIN + w);
            if (!isfinite(m->origin[w]))
                m->origin[w] = 0;
            has_origin |= m->origin[w] != 0;
        }
    if (!has_origin) {
        memset(m->origin, 0, sizeof m->origin);
        for (int k = 0; k < 3; k++) {
            int w = m->axis_of[k];
            for (int c = 0; c < 3; c++)
                m->origin[c] += (double)mrc_i32(h, MRC_W_START + k) * m->step[w][c];
        }
    }
    return 0;
}

static int mrc_parse(const unsigned char *head, mrc_header *m, ivr_err *err) {
    mrc_words h = {head, mrc_byte_order(head)};
    for (int k = 0; k < 3; k++) {
        int32_t n = mrc_i32(&h, MRC_W_N + k);
        if (n < 1)
            return ivr_fail(err, "bad MRC header: NX NY NZ = %d %d %d (need sizes >= 1)",
                            (int)mrc_i32(&h, MRC_W_N), (int)mrc_i32(&h, MRC_W_N + 1),
                            (int)mrc_i32(&h, MRC_W_N + 2));
        m->dims[k] = n;
    }
    m->mode = mrc_i32(&h, MRC_W_MODE);
    if (mrc_voxel_type(&h, m->mode, &m->type, err) != 0 || mrc_axes(&h, m, err) != 0)
        return -1;
    m->voxel_bytes = m->mode == MRC_MODE_FLOAT16 ? 2 : cv_type_size(m->type);
    int32_t mz = mrc_i32(&h, MRC_W_M + 2);
    if (mrc_i32(&h, MRC_W_ISPG) == 401 && mz >= 1 && m->dims[2] / mz > 1)
        return ivr_fail(err, "MRC file is a stack of %d volumes (ISPG 401): not supported",
                        (int)(m->dims[2] / mz));
    m->nsymbt = mrc_i32(&h, MRC_W_NSYMBT);
    if (m->nsymbt < 0)
        return ivr_fail(err, "bad MRC header: NSYMBT %lld is negative", m->nsymbt);
    return mrc_geometry(&h, m, err);
}

/* IEEE 754 half precision (mode 12) to float. */
static float mrc_half_to_float(uint16_t h) {
    int sign = h >> 15, exponent = (h >> 10) & 0x1f, fraction = h & 0x3ff;
    double v;
    if (exponent == 0)
        v = ldexp(fraction, -24); /* zero and subnormals */
    else if (exponent == 31)
        v = fraction ? NAN : INFINITY;
    else
        v = ldexp(fraction + 1024, exponent - 25);
    return (float)(sign ? -v : v);
}

static void mrc_decode(const unsigned char *raw, const mrc_header *m, int big_endian, size_t n,
                       float *dst) {
    if (m->mode != MRC_MODE_FLOAT16) {
        cv_decode(raw, m->type, big_endian, n, dst);
        return;
    }
    for (size_t i = 0; i < n; i++, raw += 2)
        dst[i] = mrc_half_to_float(big_endian ? (uint16_t)(raw[0] << 8 | raw[1])
                                              : (uint16_t)(raw[1] << 8 | raw[0]));
}

/* The extended header must lie inside the file, the voxels after it. */
static int mrc_seek_data(FILE *f, const mrc_header *m, ivr_err *err) {
    long long left = cv_bytes_left(f);
    if (left >= 0 && m->nsymbt > left)
        return ivr_fail(err,
                        "MRC extended header (NSYMBT %lld bytes) runs past the end of the file",
                        m->nsymbt);
    if (fseeko(f, (off_t)m->nsymbt, SEEK_CUR) != 0)
        return ivr_fail(err, "cannot skip the %lld-byte MRC extended header", m->nsymbt);
    return 0;
}

/* Reads the voxels in file order, then puts them in x,y,z order (straight
 * into the volume when the file already has that order). */
static int mrc_read_voxels(FILE *f, const mrc_header *m, int big_endian, cv_volume *vol,
                           ivr_err *err) {
    size_t n = cv_voxel_count(m->dims, 1);
    if (cv_voxel_count(m->dims, m->voxel_bytes) == 0 || cv_voxel_count(m->dims, sizeof(float)) == 0)
        return ivr_fail(err, "MRC size %dx%dx%d is too large", m->dims[0], m->dims[1], m->dims[2]);
    size_t bytes = n * m->voxel_bytes;
    if (cv_check_data_left(f, CV_DATA_RAW, n, bytes, -1, err) != 0)
        return -1;
    int in_place = cv_reorder_is_identity(m->axis_of);
    if (in_place && cv_volume_alloc(vol, m->dims, err) != 0)
        return -1;
    unsigned char *raw = malloc(bytes);
    float *values = in_place ? vol->data : malloc(n * sizeof *values);
    int rc = raw && values ? 0 : ivr_fail(err, "out of memory for %zu voxels", n);
    if (rc == 0)
        rc = cv_read_exact(f, raw, bytes, err);
    if (rc == 0)
        mrc_decode(raw, m, big_endian, n, values);
    if (rc == 0 && !in_place)
        rc = cv_reorder_into(values, m->dims, m->axis_of, vol, err);
    free(raw);
    if (!in_place)
        free(values);
    return rc;
}

int cv_read_mrc(const char *path, cv_volume *vol, ivr_err *err) {
    FILE *f = fopen(path, "rb");
    if (!f)
        return ivr_fail(err, "cannot open: %s", strerror(errno));
    unsigned char head[MRC_HEADER_BYTES];
    mrc_header m;
    memset(&m, 0, sizeof m);
    int rc = 0;
    size_t got = fread(head, 1, sizeof head, f);
    if (got < sizeof head)
        rc = ivr_fail(err, "MRC header ends after %zu of %d bytes (truncated file?)", got,
                      MRC_HEADER_BYTES);
    if (rc == 0)
        rc = mrc_parse(head, &m, err);
    if (rc == 0)
        rc = mrc_seek_data(f, &m, err);
    if (rc == 0)
        rc = mrc_read_voxels(f, &m, mrc_byte_order(head), vol, err);
    fclose(f);
    if (rc == 0)
        rc = cv_set_affine(vol, m.step, m.origin, err);
    if (rc != 0)
        return -1;
    vol->type = m.type;
    return 0;
}

/* Whether the cell is orthogonal (every angle 90 degrees, or all unset):
 * only such a map streams as it is stored. */
static int mrc_cell_square(const unsigned char *head) {
    mrc_words h = {head, mrc_byte_order(head)};
    int unset = 1, square = 1;
    for (int k = 0; k < 3; k++) {
        double a = mrc_f32(&h, MRC_W_ANGLES + k);
        unset &= a == 0;
        square &= fabs(a - 90) < 1e-3;
    }
    return unset || square;
}

int cv_mrc_source(const char *path, cv_slab_source *src) {
    ivr_err quiet = {0};
    FILE *f = fopen(path, "rb");
    if (!f)
        return 0;
    unsigned char head[MRC_HEADER_BYTES];
    mrc_header m;
    memset(&m, 0, sizeof m);
    int ok = fread(head, 1, sizeof head, f) == sizeof head && mrc_cell_square(head) &&
             mrc_parse(head, &m, &quiet) == 0 && mrc_seek_data(f, &m, &quiet) == 0 &&
             m.mode != MRC_MODE_FLOAT16 && cv_reorder_is_identity(m.axis_of) &&
             strlen(path) < sizeof src->path;
    size_t bytes = ok ? cv_voxel_count(m.dims, m.voxel_bytes) : 0;
    long long left = ok ? cv_bytes_left(f) : -1;
    off_t at = ftello(f);
    if (ok && bytes > 0 && left >= 0 && (unsigned long long)left >= bytes && at >= 0) {
        cv_volume_init(&src->geom);
        memcpy(src->geom.dims, m.dims, sizeof src->geom.dims);
        for (int w = 0; w < 3; w++) /* a square cell: the steps lie along x, y, z */
            src->geom.spacing[w] = m.step[w][w];
        memcpy(src->geom.origin, m.origin, sizeof src->geom.origin);
        src->geom.type = m.type;
        src->type = m.type;
        src->big_endian = mrc_byte_order(head);
        src->offset = (long long)at;
        snprintf(src->path, sizeof src->path, "%s", path);
    } else {
        ok = 0;
    }
    fclose(f);
    return ok;
}
