/* MetaImage (.mha with the data inside, .mhd with ElementDataFile naming a
 * separate file): a "Key = Value" text header ending at ElementDataFile,
 * then raw, zlib-compressed (CompressedData = True) or ASCII voxels.
 * Geometry: ElementSpacing (else ElementSize), Offset/Origin/Position and
 * TransformMatrix/Rotation/Orientation, in ITK's LPS world. */
#include "cv_read.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "cv_io.h"
#include "cv_orient.h"
#include "cv_slab.h"

#define META_LINE 4096

typedef struct {
    int ndims;
    int dims[3];
    cv_type type;
    int has_type;
    double spacing[3];
    int has_spacing; /* ElementSpacing seen: ElementSize is only its fallback */
    double offset[3];
    double matrix[9];
    int has_matrix;
    int binary;
    int msb;
    int compressed;
    int channels;
    long long compressed_size; /* -1: unknown */
    long long header_size;     /* bytes to skip in a separate data file; -1: data at the end */
    char data_file[META_LINE];
} meta_header;

static void meta_header_init(meta_header *h) {
    memset(h, 0, sizeof *h);
    for (int k = 0; k < 3; k++)
        h->spacing[k] = 1.0;
    h->binary = 1;
    h->channels = 1;
    h->compressed_size = -1;
}

static char *meta_trim(char *s) {
    while (*s == ' ' || *s == '\t')
        s++;
    size_t len = strlen(s);
    while (len > 0 && strchr(" \t\r\n", s[len - 1]))
        s[--len] = '\0';
    return s;
}

/* Exactly n numbers. */
static int meta_numbers(const char *key, const char *value, int n, double *out, ivr_err *err) {
    const char *p = value;
    for (int i = 0; i < n; i++) {
        char *end;
        out[i] = strtod(p, &end);
        if (end == p)
            return ivr_fail(err, "%s needs %d numbers, got \"%s\"", key, n, value);
        p = end;
    }
    while (*p == ' ' || *p == '\t')
        p++;
    if (*p)
        return ivr_fail(err, "%s needs %d numbers, got \"%s\"", key, n, value);
    return 0;
}

static int meta_bool(const char *key, const char *value, int *out, ivr_err *err) {
    if (strcasecmp(value, "true") == 0 || strcmp(value, "1") == 0)
        *out = 1;
    else if (strcasecmp(value, "false") == 0 || strcmp(value, "0") == 0)
        *out = 0;
    else
        return ivr_fail(err, "%s must be True or False, got \"%s\"", key, value);
    return 0;
}

static int meta_element_type(const char *value, cv_type *type, ivr_err *err) {
    static const struct {
        const char *name;
        cv_type type;
    } map[] = {
        {"MET_CHAR", CV_INT8},         {"MET_UCHAR", CV_UINT8},  {"MET_SHORT", CV_INT16},
        {"MET_USHORT", CV_UINT16},     {"MET_INT", CV_INT32},    {"MET_UINT", CV_UINT32},
        {"MET_LONG", CV_INT32},        {"MET_ULONG", CV_UINT32}, {"MET_LONG_LONG", CV_INT64},
        {"MET_ULONG_LONG", CV_UINT64}, {"MET_FLOAT", CV_FLOAT},  {"MET_DOUBLE", CV_DOUBLE},
    };
    for (size_t i = 0; i < sizeof map / sizeof map[0]; i++) {
        if (strcasecmp(value, map[i].name) == 0) {
            *type = map[i].type;
            return 0;
        }
    }
    return ivr_fail(err, "unsupported ElementType %s", value);
}

static int meta_int(const char *key, const char *value, long long *out, ivr_err *err) {
    char *end;
    *out = strtoll(value, &end, 10);
    if (end == value || *meta_trim(end))
        return ivr_fail(err, "%s must be an integer, got \"%s\"", key, value);
    return 0;
}

/* One "Key = Value" line into the header. */
static int meta_field(meta_header *h, const char *key, char *value, ivr_err *err) {
    double v[9];
    long long i;
    if (strcasecmp(key, "ObjectType") == 0) {
        if (strcasecmp(value, "Image") != 0)
            return ivr_fail(err, "ObjectType is %s, need Image", value);
    } else if (strcasecmp(key, "NDims") == 0) {
        if (meta_int(key, value, &i, err) != 0)
            return -1;
        if (i != 3)
            return ivr_fail(err, "NDims is %lld, need a 3-D image", i);
        h->ndims = 3;
    } else if (strcasecmp(key, "DimSize") == 0) {
        if (meta_numbers(key, value, 3, v, err) != 0)
            return -1;
        for (int k = 0; k < 3; k++) {
            if (!(v[k] >= 1 && v[k] <= 1e9) || v[k] != floor(v[k]))
                return ivr_fail(err, "bad DimSize %s", value);
            h->dims[k] = (int)v[k];
        }
    } else if (strcasecmp(key, "ElementType") == 0) {
        if (meta_element_type(value, &h->type, err) != 0)
            return -1;
        h->has_type = 1;
    } else if (strcasecmp(key, "ElementSpacing") == 0 || strcasecmp(key, "ElementSize") == 0) {
        if (meta_numbers(key, value, 3, v, err) != 0)
            return -1;
        int is_spacing = strcasecmp(key, "ElementSpacing") == 0;
        if (is_spacing || !h->has_spacing)
            for (int k = 0; k < 3; k++)
                h->spacing[k] = fabs(v[k]) > 0 ? fabs(v[k]) : 1.0;
        h->has_spacing |= is_spacing;
    } else if (strcasecmp(key, "Offset") == 0 || strcasecmp(key, "Origin") == 0 ||
               strcasecmp(key, "Position") == 0) {
        if (meta_numbers(key, value, 3, h->offset, err) != 0)
            return -1;
    } else if (strcasecmp(key, "TransformMatrix") == 0 || strcasecmp(key, "Rotation") == 0 ||
               strcasecmp(key, "Orientation") == 0) {
        if (meta_numbers(key, value, 9, h->matrix, err) != 0)
            return -1;
        h->has_matrix = 1;
    } else if (strcasecmp(key, "BinaryData") == 0) {
        return meta_bool(key, value, &h->binary, err);
    } else if (strcasecmp(key, "BinaryDataByteOrderMSB") == 0 ||
               strcasecmp(key, "ElementByteOrderMSB") == 0) {
        return meta_bool(key, value, &h->msb, err);
    } else if (strcasecmp(key, "CompressedData") == 0) {
        return meta_bool(key, value, &h->compressed, err);
    } else if (strcasecmp(key, "CompressedDataSize") == 0) {
        return meta_int(key, value, &h->compressed_size, err);
    } else if (strcasecmp(key, "HeaderSize") == 0) {
        return meta_int(key, value, &h->header_size, err);
    } else if (strcasecmp(key, "ElementNumberOfChannels") == 0) {
        if (meta_int(key, value, &i, err) != 0)
            return -1;
        if (i != 1)
            return ivr_fail(err, "ElementNumberOfChannels is %lld, need scalar voxels", i);
    } else if (strcasecmp(key, "ElementDataFile") == 0) {
        snprintf(h->data_file, sizeof h->data_file, "%s", value);
    }
    return 0; /* other keys (AnatomicalOrientation, CenterOfRotation, ...) do not matter */
}

/* Reads header lines up to and including ElementDataFile. */
static int meta_parse(FILE *f, meta_header *h, ivr_err *err) {
    char line[META_LINE];
    while (fgets(line, sizeof line, f)) {
        if (!strchr(line, '\n') && !feof(f))
            return ivr_fail(err, "header line longer than %d characters", META_LINE - 1);
        char *eq = strchr(line, '=');
        char *key = meta_trim(line);
        if (!*key)
            continue;
        if (!eq)
            return ivr_fail(err, "header line \"%.60s\" is not Key = Value", key);
        *eq = '\0';
        key = meta_trim(key);
        if (meta_field(h, key, meta_trim(eq + 1), err) != 0)
            return -1;
        if (h->data_file[0])
            break;
    }
    if (!h->data_file[0])
        return ivr_fail(err, "MetaImage header has no ElementDataFile");
    if (h->ndims != 3 || h->dims[0] == 0 || !h->has_type)
        return ivr_fail(err, "MetaImage header lacks NDims = 3, DimSize or ElementType");
    if (strcasecmp(h->data_file, "LIST") == 0 || strchr(h->data_file, '%'))
        return ivr_fail(err, "ElementDataFile %s (a file list) is not supported", h->data_file);
    return 0;
}

/* The separate data file's path, named relative to the header's folder. */
static void meta_data_path(const char *header_path, const char *name, char *path, size_t len) {
    const char *slash = strrchr(header_path, '/');
    if (name[0] == '/' || !slash)
        snprintf(path, len, "%s", name);
    else
        snprintf(path, len, "%.*s/%s", (int)(slash - header_path), header_path, name);
}

/* Opens the separate data file, named relative to the header's folder. */
static FILE *meta_open_data(const char *header_path, const char *name, ivr_err *err) {
    char path[2 * META_LINE];
    meta_data_path(header_path, name, path, sizeof path);
    FILE *f = fopen(path, "rb");
    if (!f)
        ivr_fail(err, "cannot open data file %s: %s", path, strerror(errno));
    return f;
}

/* Positions a separate data file at its first voxel (HeaderSize). */
static int meta_seek_data(FILE *f, const meta_header *h, size_t bytes, ivr_err *err) {
    long long skip = h->header_size;
    if (skip < 0 && !h->compressed) {
        if (fseek(f, 0, SEEK_END) != 0)
            return ivr_fail(err, "cannot seek in the data file");
        skip = (long long)ftell(f) - (long long)bytes;
        if (skip < 0)
            return ivr_fail(err, "data file has fewer than the %zu bytes the header needs", bytes);
    }
    if (skip > 0 && fseek(f, (long)skip, SEEK_SET) != 0)
        return ivr_fail(err, "cannot skip %lld header bytes in the data file", skip);
    return 0;
}

static int meta_read_voxels(FILE *f, const meta_header *h, cv_volume *vol, ivr_err *err) {
    size_t n = cv_voxel_count(h->dims, 1);
    size_t size = cv_type_size(h->type);
    if (cv_voxel_count(h->dims, size) == 0)
        return ivr_fail(err, "DimSize %dx%dx%d is too large", h->dims[0], h->dims[1], h->dims[2]);
    cv_data_kind kind = !h->binary ? CV_DATA_ASCII : h->compressed ? CV_DATA_DEFLATE : CV_DATA_RAW;
    long long limit = h->compressed ? h->compressed_size : -1;
    if (cv_check_data_left(f, kind, n, n * size, limit, err) != 0 ||
        cv_volume_alloc(vol, h->dims, err) != 0)
        return -1;
    if (!h->binary)
        return cv_read_ascii_values(f, vol->data, n, err);
    void *raw = malloc(n * size);
    if (!raw)
        return ivr_fail(err, "out of memory for %zu bytes of voxels", n * size);
    int rc = h->compressed ? cv_inflate_exact(f, h->compressed_size, raw, n * size, err)
                           : cv_read_exact(f, raw, n * size, err);
    if (rc == 0)
        cv_decode(raw, h->type, h->msb, n, vol->data);
    free(raw);
    return rc;
}

/* ITK's convention: the world is LPS and row k of TransformMatrix is the
 * direction of index axis k. AnatomicalOrientation only restates the
 * matrix in letters (ITK does not read it either), so it is not used. */
static int meta_geometry(const meta_header *h, cv_volume *vol, ivr_err *err) {
    vol->type = h->type;
    double step[3][3];
    for (int k = 0; k < 3; k++) {
        double row[3], len = 0;
        for (int w = 0; w < 3; w++) {
            row[w] = h->has_matrix ? h->matrix[3 * k + w] : k == w;
            len += row[w] * row[w];
        }
        /* ElementSpacing is the step length whatever the row's norm. */
        len = len > 0 ? sqrt(len) : 1.0;
        for (int w = 0; w < 3; w++)
            step[k][w] = h->spacing[k] * row[w] / len;
    }
    if (cv_set_affine(vol, step, h->offset, err) != 0)
        return ivr_fail_prefix(err, "MetaImage TransformMatrix");
    vol->space = CV_SPACE_LPS;
    return 0;
}

int cv_read_meta(const char *path, cv_volume *vol, ivr_err *err) {
    FILE *f = fopen(path, "rb");
    if (!f)
        return ivr_fail(err, "cannot open: %s", strerror(errno));
    meta_header *h = malloc(sizeof *h);
    if (!h) {
        fclose(f);
        return ivr_fail(err, "out of memory");
    }
    meta_header_init(h);
    int rc = meta_parse(f, h, err);
    if (rc == 0 && strcasecmp(h->data_file, "LOCAL") != 0) {
        fclose(f);
        f = meta_open_data(path, h->data_file, err);
        size_t bytes = cv_voxel_count(h->dims, 1) * cv_type_size(h->type);
        rc = f ? meta_seek_data(f, h, bytes, err) : -1;
    }
    if (rc == 0)
        rc = meta_read_voxels(f, h, vol, err);
    if (rc == 0)
        rc = meta_geometry(h, vol, err);
    if (f)
        fclose(f);
    free(h);
    return rc;
}

/* The source of raw voxels f holds from its position on (0: too few). */
static int meta_fill_source(FILE *f, const meta_header *h, cv_slab_source *src) {
    ivr_err quiet = {0};
    size_t bytes = cv_voxel_count(h->dims, cv_type_size(h->type));
    long long left = cv_bytes_left(f);
    off_t at = ftello(f);
    if (!h->binary || h->compressed || bytes == 0 || left < 0 || (unsigned long long)left < bytes ||
        at < 0)
        return 0;
    cv_volume_init(&src->geom);
    memcpy(src->geom.dims, h->dims, sizeof src->geom.dims);
    if (meta_geometry(h, &src->geom, &quiet) != 0)
        return 0;
    src->offset = (long long)at;
    src->type = h->type;
    src->big_endian = h->msb;
    return 1;
}

int cv_meta_source(const char *path, cv_slab_source *src) {
    ivr_err quiet = {0};
    FILE *f = fopen(path, "rb");
    meta_header *h = malloc(sizeof *h);
    int ok = f && h;
    if (ok) {
        meta_header_init(h);
        ok = meta_parse(f, h, &quiet) == 0;
    }
    if (ok && strcasecmp(h->data_file, "LOCAL") != 0) {
        char data[2 * META_LINE];
        meta_data_path(path, h->data_file, data, sizeof data);
        fclose(f);
        f = meta_open_data(path, h->data_file, &quiet);
        size_t bytes = cv_voxel_count(h->dims, 1) * cv_type_size(h->type);
        ok = f && meta_seek_data(f, h, bytes, &quiet) == 0 && strlen(data) < sizeof src->path;
        if (ok)
            memcpy(src->path, data, strlen(data) + 1); /* fits: checked above */
    } else if (ok) {
        ok = strlen(path) < sizeof src->path;
        if (ok)
            snprintf(src->path, sizeof src->path, "%s", path);
    }
    if (ok)
        ok = meta_fill_source(f, h, src);
    if (f)
        fclose(f);
    free(h);
    return ok;
}
