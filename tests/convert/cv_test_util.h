/* Shared by the ivr-convert tests: a scratch folder, small files written
 * byte by byte, and volumes with known voxels. Header-only (static). */
#ifndef CV_TEST_UTIL_H
#define CV_TEST_UTIL_H

#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "cv_volume.h"
#include "cv_read.h"

/* A fresh folder under $IVR_TMP (or /tmp) for this test program. */
static inline const char *cvt_dir(void) {
    static char dir[4096];
    if (!dir[0]) {
        const char *base = getenv("IVR_TMP");
        snprintf(dir, sizeof dir, "%s/convert-XXXXXX", base && *base ? base : "/tmp");
        mkdir(base && *base ? base : "/tmp", 0755);
        if (!mkdtemp(dir)) {
            perror("mkdtemp");
            exit(1);
        }
    }
    return dir;
}

/* Path of `name` in the scratch folder (a rotating set of buffers). */
static inline const char *cvt_path(const char *name) {
    static char buf[8][4200];
    static int next;
    char *p = buf[next++ % 8];
    snprintf(p, sizeof buf[0], "%s/%s", cvt_dir(), name);
    return p;
}

static inline void cvt_write(const char *path, const void *data, size_t len, const char *mode) {
    FILE *f = fopen(path, mode);
    if (!f || fwrite(data, 1, len, f) != len || fclose(f) != 0) {
        perror(path);
        exit(1);
    }
}

static inline void cvt_write_text(const char *path, const char *text) {
    cvt_write(path, text, strlen(text), "wb");
}

static inline void cvt_append(const char *path, const void *data, size_t len) {
    cvt_write(path, data, len, "ab");
}

static inline int cvt_exists(const char *path) {
    struct stat st;
    return stat(path, &st) == 0;
}

/* Number of entries in the scratch folder whose name starts with prefix. */
static inline int cvt_count_prefix(const char *prefix) {
    DIR *d = opendir(cvt_dir());
    int n = 0;
    struct dirent *e;
    while (d && (e = readdir(d)))
        n += strncmp(e->d_name, prefix, strlen(prefix)) == 0;
    if (d)
        closedir(d);
    return n;
}

/* The value the test volumes hold at (x,y,z): distinct, exact in every type. */
static inline int cvt_value(int x, int y, int z) {
    return (x + 3 * y + 7 * z) % 200;
}

static inline void cvt_check_values(const cv_volume *vol, const int dims[3]) {
    for (int a = 0; a < 3; a++)
        assert_int_equal(vol->dims[a], dims[a]);
    assert_non_null(vol->data);
    size_t i = 0;
    for (int z = 0; z < dims[2]; z++)
        for (int y = 0; y < dims[1]; y++)
            for (int x = 0; x < dims[0]; x++, i++)
                if (vol->data[i] != (float)cvt_value(x, y, z))
                    fail_msg("voxel (%d,%d,%d) = %g, want %d", x, y, z, vol->data[i],
                             cvt_value(x, y, z));
}

/* Reads path with ivr-convert's reader, or fails the test with its message. */
static inline void cvt_read_ok(const char *path, cv_volume *vol) {
    ivr_err err = {0};
    if (cv_read(path, NULL, vol, &err) != 0)
        fail_msg("%s", err.msg);
}

/* An axis-aligned volume (identity frame) with this spacing and origin,
 * within tol. */
static inline void cvt_check_aligned(const cv_volume *vol, const double spacing[3],
                                     const double origin[3], double tol) {
    for (int k = 0; k < 3; k++) {
        for (int w = 0; w < 3; w++)
            assert_float_equal(vol->dir[k][w], w == k, 0);
        assert_float_equal(vol->spacing[k], spacing[k], tol);
        assert_float_equal(vol->origin[k], origin[k], tol);
    }
}

static inline int cvt_host_big(void) {
    const uint16_t probe = 1;
    unsigned char first;
    memcpy(&first, &probe, 1);
    return first == 0;
}

/* The test values of dims as `type` (int16, uint16, uint8, float or double)
 * in the given byte order; returns a malloc'd buffer of *bytes. */
static inline void *cvt_encode(const int dims[3], cv_type type, int big_endian, size_t *bytes) {
    size_t n = (size_t)dims[0] * dims[1] * dims[2], size = cv_type_size(type);
    unsigned char *buf = malloc(n * size), *p = buf;
    int host_big = cvt_host_big();
    assert_non_null(buf);
    for (int z = 0; z < dims[2]; z++)
        for (int y = 0; y < dims[1]; y++)
            for (int x = 0; x < dims[0]; x++, p += size) {
                int v = cvt_value(x, y, z);
                int16_t i16 = (int16_t)v;
                uint16_t u16 = (uint16_t)v;
                uint8_t u8 = (uint8_t)v;
                float f = (float)v;
                double d = v;
                const void *src = type == CV_INT16    ? (const void *)&i16
                                  : type == CV_UINT16 ? (const void *)&u16
                                  : type == CV_UINT8  ? (const void *)&u8
                                  : type == CV_FLOAT  ? (const void *)&f
                                                      : (const void *)&d;
                memcpy(p, src, size);
                if (big_endian != host_big)
                    for (size_t b = 0; b < size / 2; b++) {
                        unsigned char t = p[b];
                        p[b] = p[size - 1 - b];
                        p[size - 1 - b] = t;
                    }
            }
    *bytes = n * size;
    return buf;
}

/* A float volume with f(x,y,z) = ax + by + cz + d. */
static inline void cvt_ramp(cv_volume *vol, const int dims[3], double a, double b, double c,
                            double d) {
    cv_volume_init(vol);
    assert_int_equal(cv_volume_alloc(vol, dims, NULL), 0);
    size_t i = 0;
    for (int z = 0; z < dims[2]; z++)
        for (int y = 0; y < dims[1]; y++)
            for (int x = 0; x < dims[0]; x++)
                vol->data[i++] = (float)(a * x + b * y + c * z + d);
}

#endif
