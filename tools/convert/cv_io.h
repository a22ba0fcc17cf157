/* Helpers the readers share: decoding typed bytes of either byte order into
 * float voxels and exact reads that name what was missing. (Each reader
 * states the file's geometry with cv_set_affine, cv_orient.h.) */
#ifndef CV_IO_H
#define CV_IO_H

#include <stdio.h>

#include "cv_volume.h"

int cv_host_big_endian(void);

/* Decodes n voxels of `type`, stored with the given byte order at src, into
 * dst (float). */
void cv_decode(const void *src, cv_type type, int big_endian, size_t n, float *dst);

/* Reads exactly `bytes` into dst; on a short read fails with "data ends
 * after N of M bytes" (or the I/O error). */
int cv_read_exact(FILE *f, void *dst, size_t bytes, ivr_err *err);

/* Inflates a zlib or gzip stream read from f into exactly `bytes` bytes;
 * `limit` caps the compressed bytes read (-1: to the end of the file). Fails
 * when the stream ends early, is corrupt, or the file ends mid-stream. */
int cv_inflate_exact(FILE *f, long long limit, void *dst, size_t bytes, ivr_err *err);

/* Reads n whitespace-separated numbers as float voxels. */
int cv_read_ascii_values(FILE *f, float *dst, size_t n, ivr_err *err);

/* Formats Teem's pending biff message for NRRD ("what: most specific line"),
 * clears it and returns -1. Defined in read_nrrd.c. */
int cv_nrrd_biff_fail(ivr_err *err, const char *what);

/* Bytes in the file at path, or -1 (errno set). */
long long cv_file_size(const char *path);

/* Bytes left after f's position when f is a regular file, else -1 (unknown).
 * Readers compare it with what the header promises before allocating, so a
 * small file cannot ask for gigabytes. */
long long cv_bytes_left(FILE *f);

/* Most bytes a deflate stream (zlib, gzip) can inflate to per input byte. */
#define CV_DEFLATE_MAX_RATIO 1032

typedef enum { CV_DATA_RAW, CV_DATA_ASCII, CV_DATA_DEFLATE } cv_data_kind;

/* Refuses, before anything is allocated, voxels the rest of f cannot hold:
 * `bytes` raw bytes, n ASCII numbers (a character each at least), or `bytes`
 * inflated from the rest (at most `limit` bytes when limit >= 0). Passes
 * when the size is unknown (not a regular file). */
int cv_check_data_left(FILE *f, cv_data_kind kind, size_t n, size_t bytes, long long limit,
                       ivr_err *err);

#endif
