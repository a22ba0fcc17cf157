#include "cv_codes.h"

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "cv_io.h"
#include "cv_quant.h"
#include "cv_write.h"

int cv_codes_fit(cv_type type) {
    return type == CV_UINT8 || type == CV_INT8 || type == CV_UINT16 || type == CV_INT16;
}

void cv_codes_free(cv_codes *t) {
    free(t->values);
    free(t->missing);
    free(t->packed);
    free(t->counts);
    memset(t, 0, sizeof *t);
}

int cv_codes_init(cv_codes *t, cv_type type, int big_endian, int has_fill, double fill,
                  ivr_err *err) {
    memset(t, 0, sizeof *t);
    t->type = type;
    t->isize = cv_type_size(type);
    t->ncodes = (size_t)1 << (8 * t->isize);
    unsigned char *bytes = malloc(t->ncodes * t->isize);
    t->values = malloc(t->ncodes * sizeof *t->values);
    t->missing = malloc(t->ncodes);
    t->counts = calloc(t->ncodes, sizeof *t->counts);
    if (!bytes || !t->values || !t->missing || !t->counts) {
        free(bytes);
        cv_codes_free(t);
        return ivr_fail(err, "out of memory for a table of voxel codes");
    }
    for (size_t c = 0; c < t->ncodes; c++) {
        uint16_t code = (uint16_t)c;
        if (t->isize == 1)
            bytes[c] = (unsigned char)c;
        else
            memcpy(bytes + 2 * c, &code, 2);
    }
    cv_decode(bytes, type, big_endian, t->ncodes, t->values);
    free(bytes);
    for (size_t c = 0; c < t->ncodes; c++) {
        if (has_fill && t->values[c] == (float)fill)
            t->values[c] = NAN;
        t->missing[c] = isnan(t->values[c]) != 0;
    }
    return 0;
}

void cv_codes_count(cv_codes *t, const void *bytes, size_t n) {
    if (t->isize == 1) {
        const uint8_t *b = bytes;
        for (size_t i = 0; i < n; i++)
            t->counts[b[i]]++;
        return;
    }
    const unsigned char *b = bytes;
    for (size_t i = 0; i < n; i++) {
        uint16_t code;
        memcpy(&code, b + 2 * i, 2);
        t->counts[code]++;
    }
}

int cv_codes_convert(cv_codes *t, cv_type out, const double applied[2], ivr_err *err) {
    float *v = malloc(t->ncodes * sizeof *v);
    t->osize = cv_type_size(out);
    free(t->packed);
    t->packed = malloc(t->ncodes * t->osize);
    if (!v || !t->packed) {
        free(v);
        return ivr_fail(err, "out of memory for a table of voxel codes");
    }
    memcpy(v, t->values, t->ncodes * sizeof *v);
    cv_convert_values(v, t->ncodes, out, applied);
    cv_pack(v, t->ncodes, out, t->packed);
    free(v);
    return 0;
}

/* The code of voxel i. */
static inline size_t codes_at(const cv_codes *t, const unsigned char *b, size_t i) {
    if (t->isize == 1)
        return b[i];
    uint16_t code;
    memcpy(&code, b + 2 * i, 2);
    return code;
}

size_t cv_codes_apply(const cv_codes *t, const void *bytes, size_t n, void *dst) {
    const unsigned char *b = bytes;
    size_t missing = 0;
    if (t->osize == 1)
        for (size_t i = 0; i < n; i++)
            ((uint8_t *)dst)[i] = ((const uint8_t *)t->packed)[codes_at(t, b, i)];
    else if (t->osize == 2)
        for (size_t i = 0; i < n; i++)
            ((uint16_t *)dst)[i] = ((const uint16_t *)t->packed)[codes_at(t, b, i)];
    else
        for (size_t i = 0; i < n; i++)
            ((uint32_t *)dst)[i] = ((const uint32_t *)t->packed)[codes_at(t, b, i)];
    for (size_t c = 0; c < t->ncodes; c++)
        if (t->missing[c]) { /* rare: --fill on integers */
            for (size_t i = 0; i < n; i++)
                missing += t->missing[codes_at(t, b, i)];
            break;
        }
    return missing;
}
