/* VTK legacy STRUCTURED_POINTS (.vtk): DIMENSIONS, SPACING (or the older
 * ASPECT_RATIO), ORIGIN, POINT_DATA, SCALARS with one component and an
 * optional LOOKUP_TABLE line, then the voxels: ASCII numbers or, for BINARY,
 * big-endian values (the legacy format's byte order). */
#include "cv_read.h"

#include <errno.h>
#include <limits.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "cv_io.h"
#include "cv_slab.h"

#define VTK_LINE 1024

typedef struct {
    int binary;
    int dims[3];
    int has_dims;
    double spacing[3];
    double origin[3];
    long long points; /* POINT_DATA count, -1 until seen */
    cv_type type;
    int has_scalars;
} vtk_header;

/* VTK's type names; "long" is refused since its size depends on the writer. */
static int vtk_type(const char *name, cv_type *type, ivr_err *err) {
    static const struct {
        const char *name;
        cv_type type;
    } map[] = {
        {"unsigned_char", CV_UINT8},
        {"char", CV_INT8},
        {"signed_char", CV_INT8},
        {"unsigned_short", CV_UINT16},
        {"short", CV_INT16},
        {"unsigned_int", CV_UINT32},
        {"int", CV_INT32},
        {"float", CV_FLOAT},
        {"double", CV_DOUBLE},
        {"vtktypeint8", CV_INT8},
        {"vtktypeuint8", CV_UINT8},
        {"vtktypeint16", CV_INT16},
        {"vtktypeuint16", CV_UINT16},
        {"vtktypeint32", CV_INT32},
        {"vtktypeuint32", CV_UINT32},
        {"vtktypeint64", CV_INT64},
        {"vtktypeuint64", CV_UINT64},
        {"vtktypefloat32", CV_FLOAT},
        {"vtktypefloat64", CV_DOUBLE},
    };
    for (size_t i = 0; i < sizeof map / sizeof map[0]; i++) {
        if (strcasecmp(name, map[i].name) == 0) {
            *type = map[i].type;
            return 0;
        }
    }
    return ivr_fail(err, "unsupported VTK scalar type %s", name);
}

static int vtk_line(FILE *f, char *line, ivr_err *err) {
    if (!fgets(line, VTK_LINE, f))
        return ivr_fail(err, "VTK header ends early");
    line[strcspn(line, "\r\n")] = '\0';
    return 0;
}

/* The three fixed lines: version, title, ASCII|BINARY, then the dataset. */
static int vtk_preamble(FILE *f, vtk_header *h, ivr_err *err) {
    char line[VTK_LINE], word[64];
    if (vtk_line(f, line, err) != 0 || strncmp(line, "# vtk DataFile", 14) != 0)
        return ivr_fail(err, "not a VTK legacy file (no \"# vtk DataFile\" line)");
    if (vtk_line(f, line, err) != 0 || vtk_line(f, line, err) != 0)
        return -1;
    if (sscanf(line, "%63s", word) != 1 ||
        (strcasecmp(word, "BINARY") != 0 && strcasecmp(word, "ASCII") != 0))
        return ivr_fail(err, "third VTK line must be ASCII or BINARY, got \"%.40s\"", line);
    h->binary = strcasecmp(word, "BINARY") == 0;
    do {
        if (vtk_line(f, line, err) != 0)
            return -1;
    } while (sscanf(line, "%63s", word) != 1);
    char kind[64];
    if (strcasecmp(word, "DATASET") != 0 || sscanf(line, "%*s %63s", kind) != 1 ||
        strcasecmp(kind, "STRUCTURED_POINTS") != 0)
        return ivr_fail(err, "only DATASET STRUCTURED_POINTS is supported, got \"%.60s\"", line);
    return 0;
}

static int vtk_triple(const char *line, const char *key, double v[3], ivr_err *err) {
    if (sscanf(line, "%*s %lf %lf %lf", &v[0], &v[1], &v[2]) != 3)
        return ivr_fail(err, "%s needs three numbers: \"%.60s\"", key, line);
    return 0;
}

/* One keyword line before the scalars. */
static int vtk_keyword(const char *word, const char *line, vtk_header *h, ivr_err *err) {
    double v[3];
    if (strcasecmp(word, "DIMENSIONS") == 0) {
        if (vtk_triple(line, word, v, err) != 0)
            return -1;
        for (int k = 0; k < 3; k++) {
            if (!(v[k] >= 1 && v[k] <= 1e9))
                return ivr_fail(err, "bad DIMENSIONS \"%.60s\"", line);
            h->dims[k] = (int)v[k];
        }
        h->has_dims = 1;
    } else if (strcasecmp(word, "SPACING") == 0 || strcasecmp(word, "ASPECT_RATIO") == 0) {
        return vtk_triple(line, word, h->spacing, err);
    } else if (strcasecmp(word, "ORIGIN") == 0) {
        return vtk_triple(line, word, h->origin, err);
    } else if (strcasecmp(word, "POINT_DATA") == 0) {
        if (sscanf(line, "%*s %lld", &h->points) != 1 || h->points < 0)
            return ivr_fail(err, "bad POINT_DATA \"%.60s\"", line);
    } else if (strcasecmp(word, "SCALARS") == 0) {
        char type[64];
        int comps = 1;
        if (sscanf(line, "%*s %*s %63s %d", type, &comps) < 1)
            return ivr_fail(err, "bad SCALARS line \"%.60s\"", line);
        if (comps != 1)
            return ivr_fail(err, "SCALARS with %d components: need one", comps);
        if (vtk_type(type, &h->type, err) != 0)
            return -1;
        h->has_scalars = 1;
    } else {
        return ivr_fail(err, "unsupported VTK section %s (need POINT_DATA SCALARS)", word);
    }
    return 0;
}

/* Keyword lines up to SCALARS, then an optional LOOKUP_TABLE line. */
static int vtk_attributes(FILE *f, vtk_header *h, ivr_err *err) {
    char line[VTK_LINE], word[64];
    while (!h->has_scalars) {
        if (vtk_line(f, line, err) != 0)
            return -1;
        if (sscanf(line, "%63s", word) == 1 && vtk_keyword(word, line, h, err) != 0)
            return -1;
    }
    long pos = ftell(f);
    if (fgets(line, sizeof line, f) && sscanf(line, "%63s", word) == 1 &&
        strcasecmp(word, "LOOKUP_TABLE") == 0)
        return 0;
    if (pos < 0 || fseek(f, pos, SEEK_SET) != 0)
        return ivr_fail(err, "cannot seek back after SCALARS");
    return 0;
}

static int vtk_check(const vtk_header *h, ivr_err *err) {
    if (!h->has_dims)
        return ivr_fail(err, "VTK header has no DIMENSIONS");
    /* Each size is at most 1e9: the product can overflow a long long. */
    size_t n = cv_voxel_count(h->dims, 1);
    if (n == 0 || n > LLONG_MAX)
        return ivr_fail(err, "DIMENSIONS %dx%dx%d are too large", h->dims[0], h->dims[1],
                        h->dims[2]);
    if (h->points != (long long)n)
        return ivr_fail(err, "POINT_DATA %lld does not match DIMENSIONS %dx%dx%d (%zu points)",
                        h->points, h->dims[0], h->dims[1], h->dims[2], n);
    return 0;
}

static int vtk_read_voxels(FILE *f, const vtk_header *h, cv_volume *vol, ivr_err *err) {
    size_t size = cv_type_size(h->type);
    if (cv_voxel_count(h->dims, size) == 0)
        return ivr_fail(err, "DIMENSIONS %dx%dx%d are too large", h->dims[0], h->dims[1],
                        h->dims[2]);
    size_t n = cv_voxel_count(h->dims, 1);
    if (cv_check_data_left(f, h->binary ? CV_DATA_RAW : CV_DATA_ASCII, n, n * size, -1, err) != 0 ||
        cv_volume_alloc(vol, h->dims, err) != 0)
        return -1;
    if (!h->binary)
        return cv_read_ascii_values(f, vol->data, n, err);
    void *raw = malloc(n * size);
    if (!raw)
        return ivr_fail(err, "out of memory for %zu bytes of voxels", n * size);
    int rc = cv_read_exact(f, raw, n * size, err);
    if (rc == 0)
        cv_decode(raw, h->type, 1, n, vol->data);
    free(raw);
    return rc;
}

int cv_read_vtk(const char *path, cv_volume *vol, ivr_err *err) {
    FILE *f = fopen(path, "rb");
    if (!f)
        return ivr_fail(err, "cannot open: %s", strerror(errno));
    vtk_header h = {.spacing = {1, 1, 1}, .points = -1};
    int rc = vtk_preamble(f, &h, err);
    if (rc == 0)
        rc = vtk_attributes(f, &h, err);
    if (rc == 0)
        rc = vtk_check(&h, err);
    if (rc == 0)
        rc = vtk_read_voxels(f, &h, vol, err);
    fclose(f);
    if (rc != 0)
        return -1;
    vol->type = h.type;
    memcpy(vol->spacing, h.spacing, sizeof vol->spacing);
    memcpy(vol->origin, h.origin, sizeof vol->origin);
    return 0;
}

int cv_vtk_source(const char *path, cv_slab_source *src) {
    ivr_err quiet = {0};
    FILE *f = fopen(path, "rb");
    if (!f)
        return 0;
    vtk_header h = {.spacing = {1, 1, 1}, .points = -1};
    int ok = vtk_preamble(f, &h, &quiet) == 0 && vtk_attributes(f, &h, &quiet) == 0 &&
             vtk_check(&h, &quiet) == 0 && h.binary && strlen(path) < sizeof src->path;
    size_t bytes = ok ? cv_voxel_count(h.dims, cv_type_size(h.type)) : 0;
    long long left = ok ? cv_bytes_left(f) : -1;
    off_t at = ftello(f);
    ok = ok && bytes > 0 && left >= 0 && (unsigned long long)left >= bytes && at >= 0;
    if (ok) {
        cv_volume_init(&src->geom);
        memcpy(src->geom.dims, h.dims, sizeof src->geom.dims);
        memcpy(src->geom.spacing, h.spacing, sizeof src->geom.spacing);
        memcpy(src->geom.origin, h.origin, sizeof src->geom.origin);
        src->geom.type = h.type;
        src->type = h.type;
        src->big_endian = 1; /* the legacy format's byte order */
        src->offset = (long long)at;
        snprintf(src->path, sizeof src->path, "%s", path);
    }
    fclose(f);
    return ok;
}
