#include "cv_io.h"

#include <errno.h>
#include <stdint.h>
#include <string.h>
#include <sys/stat.h>
#include <zlib.h>

int cv_host_big_endian(void) {
    const uint16_t probe = 1;
    unsigned char first;
    memcpy(&first, &probe, 1);
    return first == 0;
}

/* One voxel at p (already in host order) as double. */
static double cv_load_host(const unsigned char *p, cv_type type) {
    switch (type) {
    case CV_INT8: {
        int8_t v;
        memcpy(&v, p, sizeof v);
        return v;
    }
    case CV_UINT8:
        return *p;
    case CV_INT16: {
        int16_t v;
        memcpy(&v, p, sizeof v);
        return v;
    }
    case CV_UINT16: {
        uint16_t v;
        memcpy(&v, p, sizeof v);
        return v;
    }
    case CV_INT32: {
        int32_t v;
        memcpy(&v, p, sizeof v);
        return v;
    }
    case CV_UINT32: {
        uint32_t v;
        memcpy(&v, p, sizeof v);
        return v;
    }
    case CV_INT64: {
        int64_t v;
        memcpy(&v, p, sizeof v);
        return (double)v;
    }
    case CV_UINT64: {
        uint64_t v;
        memcpy(&v, p, sizeof v);
        return (double)v;
    }
    case CV_FLOAT: {
        float v;
        memcpy(&v, p, sizeof v);
        return v;
    }
    case CV_DOUBLE:
    default: {
        double v;
        memcpy(&v, p, sizeof v);
        return v;
    }
    }
}

/* Floats, the common simulation output, without a switch per voxel: the
 * same conversion as cv_load_host (through double). */
static void cv_decode_float(const unsigned char *p, int swap, size_t n, float *dst) {
    for (size_t i = 0; i < n; i++) {
        uint32_t u;
        float f;
        memcpy(&u, p + 4 * i, 4);
        if (swap)
            u = (u >> 24) | ((u >> 8) & 0xff00u) | ((u << 8) & 0xff0000u) | (u << 24);
        memcpy(&f, &u, 4);
        dst[i] = (float)(double)f;
    }
}

void cv_decode(const void *src, cv_type type, int big_endian, size_t n, float *dst) {
    const unsigned char *p = src;
    size_t size = cv_type_size(type);
    int swap = size > 1 && big_endian != cv_host_big_endian();
    if (type == CV_FLOAT) {
        cv_decode_float(p, swap, n, dst);
        return;
    }
    unsigned char tmp[8];
    for (size_t i = 0; i < n; i++, p += size) {
        const unsigned char *q = p;
        if (swap) {
            for (size_t b = 0; b < size; b++)
                tmp[b] = p[size - 1 - b];
            q = tmp;
        }
        dst[i] = (float)cv_load_host(q, type);
    }
}

int cv_read_exact(FILE *f, void *dst, size_t bytes, ivr_err *err) {
    size_t got = fread(dst, 1, bytes, f);
    if (got == bytes)
        return 0;
    if (ferror(f))
        return ivr_fail(err, "read error: %s", strerror(errno));
    return ivr_fail(err, "data ends after %zu of %zu bytes (truncated file?)", got, bytes);
}

long long cv_file_size(const char *path) {
    struct stat st;
    if (stat(path, &st) != 0)
        return -1;
    return (long long)st.st_size;
}

long long cv_bytes_left(FILE *f) {
    struct stat st;
    if (fstat(fileno(f), &st) != 0 || !S_ISREG(st.st_mode))
        return -1;
    off_t pos = ftello(f);
    if (pos < 0)
        return -1;
    return pos < st.st_size ? (long long)(st.st_size - pos) : 0;
}

int cv_check_data_left(FILE *f, cv_data_kind kind, size_t n, size_t bytes, long long limit,
                       ivr_err *err) {
    long long left = cv_bytes_left(f);
    if (left < 0)
        return 0;
    if (limit >= 0 && limit < left)
        left = limit;
    unsigned long long have = (unsigned long long)left;
    if (kind == CV_DATA_ASCII && have < n)
        return ivr_fail(err, "ASCII data ends after %lld bytes, too few for %zu values", left, n);
    if (kind == CV_DATA_DEFLATE && have < bytes / CV_DEFLATE_MAX_RATIO)
        return ivr_fail(err, "compressed data ends early: %lld bytes cannot inflate to %zu", left,
                        bytes);
    if (kind == CV_DATA_RAW && have < bytes)
        return ivr_fail(err, "data ends after %lld of %zu bytes (truncated file?)", left, bytes);
    return 0;
}

/* Feeds the next chunk of compressed input; returns bytes read (0 at EOF). */
static size_t cv_inflate_refill(FILE *f, unsigned char *buf, size_t cap, long long *left) {
    size_t want = cap;
    if (*left >= 0 && (long long)want > *left)
        want = (size_t)*left;
    size_t got = want ? fread(buf, 1, want, f) : 0;
    if (*left >= 0)
        *left -= (long long)got;
    return got;
}

int cv_inflate_exact(FILE *f, long long limit, void *dst, size_t bytes, ivr_err *err) {
    enum { CHUNK = 1 << 16 };
    unsigned char in[CHUNK];
    z_stream zs;
    memset(&zs, 0, sizeof zs);
    if (inflateInit2(&zs, 15 + 32) != Z_OK) /* +32: zlib or gzip header */
        return ivr_fail(err, "cannot start zlib");
    unsigned char *out = dst;
    size_t done = 0;
    int zrc = Z_OK, rc = 0;
    long long left = limit;
    while (done < bytes && zrc != Z_STREAM_END) {
        if (zs.avail_in == 0) {
            zs.avail_in = (uInt)cv_inflate_refill(f, in, CHUNK, &left);
            zs.next_in = in;
            if (zs.avail_in == 0) {
                rc = ivr_fail(err, "compressed data ends early: got %zu of %zu bytes", done, bytes);
                break;
            }
        }
        size_t room = bytes - done;
        zs.next_out = out + done;
        zs.avail_out = room > (1u << 30) ? (1u << 30) : (uInt)room;
        uInt before = zs.avail_out;
        zrc = inflate(&zs, Z_NO_FLUSH);
        done += before - zs.avail_out;
        if (zrc != Z_OK && zrc != Z_STREAM_END && zrc != Z_BUF_ERROR) {
            rc = ivr_fail(err, "corrupt compressed data: %s", zs.msg ? zs.msg : "zlib error");
            break;
        }
    }
    if (rc == 0 && done < bytes)
        rc = ivr_fail(err, "compressed data holds only %zu of %zu bytes", done, bytes);
    inflateEnd(&zs);
    return rc;
}

int cv_read_ascii_values(FILE *f, float *dst, size_t n, ivr_err *err) {
    for (size_t i = 0; i < n; i++) {
        double v;
        int got = fscanf(f, "%lf", &v);
        if (got != 1)
            return ivr_fail(err, "ASCII data %s after %zu of %zu values",
                            got == EOF ? "ends" : "has a bad number", i, n);
        dst[i] = (float)v;
    }
    return 0;
}
