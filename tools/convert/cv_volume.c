#include "cv_volume.h"

#include <float.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

static const struct {
    const char *name;
    size_t size;
    double lo, hi;
} cv_type_table[CV_TYPE_COUNT] = {
    [CV_INT8] = {"int8", 1, INT8_MIN, INT8_MAX},
    [CV_UINT8] = {"uint8", 1, 0, UINT8_MAX},
    [CV_INT16] = {"int16", 2, INT16_MIN, INT16_MAX},
    [CV_UINT16] = {"uint16", 2, 0, UINT16_MAX},
    [CV_INT32] = {"int32", 4, INT32_MIN, INT32_MAX},
    [CV_UINT32] = {"uint32", 4, 0, UINT32_MAX},
    [CV_INT64] = {"int64", 8, (double)INT64_MIN, (double)INT64_MAX},
    [CV_UINT64] = {"uint64", 8, 0, (double)UINT64_MAX},
    [CV_FLOAT] = {"float", 4, -FLT_MAX, FLT_MAX},
    [CV_DOUBLE] = {"double", 8, -DBL_MAX, DBL_MAX},
};

/* Other spellings users bring from NRRD, NIfTI, VTK and numpy. */
static const struct {
    const char *alias;
    cv_type type;
} cv_type_aliases[] = {
    {"char", CV_INT8},     {"uchar", CV_UINT8},    {"unsigned_char", CV_UINT8},
    {"short", CV_INT16},   {"ushort", CV_UINT16},  {"unsigned_short", CV_UINT16},
    {"int", CV_INT32},     {"uint", CV_UINT32},    {"unsigned_int", CV_UINT32},
    {"float32", CV_FLOAT}, {"float64", CV_DOUBLE}, {"u8", CV_UINT8},
    {"u16", CV_UINT16},    {"i16", CV_INT16},      {"f32", CV_FLOAT},
    {"f64", CV_DOUBLE},
};

void cv_volume_init(cv_volume *vol) {
    memset(vol, 0, sizeof *vol);
    for (int a = 0; a < 3; a++) {
        vol->spacing[a] = 1.0;
        vol->dir[a][a] = 1.0;
    }
    vol->space = CV_SPACE_RIGHT_HANDED;
    vol->type = CV_FLOAT;
}

int cv_volume_aligned(const cv_volume *vol) {
    for (int k = 0; k < 3; k++)
        for (int w = 0; w < 3; w++)
            if (vol->dir[k][w] != (k == w ? 1.0 : 0.0))
                return 0;
    return 1;
}

const char *cv_space_name(cv_space space) {
    switch (space) {
    case CV_SPACE_RAS:
        return "right-anterior-superior";
    case CV_SPACE_LPS:
        return "left-posterior-superior";
    default:
        return "3D-right-handed";
    }
}

size_t cv_voxel_count(const int dims[3], size_t elem) {
    size_t n = elem ? elem : 1;
    for (int a = 0; a < 3; a++) {
        if (dims[a] < 1 || (size_t)dims[a] > SIZE_MAX / n)
            return 0;
        n *= (size_t)dims[a];
    }
    return elem ? n / elem : n;
}

int cv_volume_alloc(cv_volume *vol, const int dims[3], ivr_err *err) {
    size_t n = cv_voxel_count(dims, sizeof(float));
    if (n == 0)
        return ivr_fail(err, "volume size %dx%dx%d is empty or too large", dims[0], dims[1],
                        dims[2]);
    float *data = malloc(n * sizeof(float));
    if (!data)
        return ivr_fail(err, "out of memory for a %dx%dx%d volume (%zu MiB as float)", dims[0],
                        dims[1], dims[2], n * sizeof(float) >> 20);
    free(vol->data);
    vol->data = data;
    memcpy(vol->dims, dims, sizeof vol->dims);
    return 0;
}

void cv_volume_free(cv_volume *vol) {
    free(vol->data);
    vol->data = NULL;
}

size_t cv_type_size(cv_type type) {
    return cv_type_table[type].size;
}

const char *cv_type_name(cv_type type) {
    return (unsigned)type < CV_TYPE_COUNT ? cv_type_table[type].name : "unknown";
}

int cv_type_parse(const char *name, cv_type *type) {
    for (int t = 0; t < CV_TYPE_COUNT; t++) {
        if (strcmp(name, cv_type_table[t].name) == 0) {
            *type = (cv_type)t;
            return 0;
        }
    }
    for (size_t i = 0; i < sizeof cv_type_aliases / sizeof cv_type_aliases[0]; i++) {
        if (strcmp(name, cv_type_aliases[i].alias) == 0) {
            *type = cv_type_aliases[i].type;
            return 0;
        }
    }
    return -1;
}

cv_type cv_type_natural_output(cv_type type) {
    switch (type) {
    case CV_UINT8:
    case CV_UINT16:
    case CV_INT16:
        return type;
    case CV_INT8:
        return CV_INT16;
    default:
        return CV_FLOAT;
    }
}

int cv_type_is_integer(cv_type type) {
    return type != CV_FLOAT && type != CV_DOUBLE;
}

void cv_type_range(cv_type type, double *lo, double *hi) {
    *lo = cv_type_table[type].lo;
    *hi = cv_type_table[type].hi;
}

int cv_type_fits(cv_type src, cv_type dst) {
    if (!cv_type_is_integer(dst))
        return 1;
    if (!cv_type_is_integer(src))
        return 0;
    return cv_type_table[src].lo >= cv_type_table[dst].lo &&
           cv_type_table[src].hi <= cv_type_table[dst].hi;
}
