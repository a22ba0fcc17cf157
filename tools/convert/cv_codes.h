/* 8- and 16-bit integer voxels converted through a table of their codes:
 * each of the 256 or 65536 stored codes is decoded, --fill marked and
 * converted once, exactly as the whole-volume path treats a voxel, so a
 * slab needs one lookup per voxel; a histogram of the codes gives the
 * percentile window in one pass (cv_stream.h). */
#ifndef CV_CODES_H
#define CV_CODES_H

#include <stddef.h>

#include "cv_volume.h"

typedef struct {
    cv_type type;
    size_t ncodes, isize, osize;
    float *values;              /* each code decoded, --fill NaN */
    unsigned char *missing;     /* 1 where values is NaN */
    void *packed;               /* each code's output (cv_codes_convert) */
    unsigned long long *counts; /* voxels per code (cv_codes_count) */
} cv_codes;

/* Whether voxels of `type` go through a table. */
int cv_codes_fit(cv_type type);

/* Codes index the stored bytes as read in host order (a 16-bit code is the
 * two bytes as the host reads them), whatever the file's byte order. */
int cv_codes_init(cv_codes *t, cv_type type, int big_endian, int has_fill, double fill,
                  ivr_err *err);
void cv_codes_free(cv_codes *t);
void cv_codes_count(cv_codes *t, const void *bytes, size_t n);
/* Every code's output value in type `out` under the applied window. */
int cv_codes_convert(cv_codes *t, cv_type out, const double applied[2], ivr_err *err);
/* n stored voxels to their packed output in dst; returns the missing ones. */
size_t cv_codes_apply(const cv_codes *t, const void *bytes, size_t n, void *dst);

#endif
