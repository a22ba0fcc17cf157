/* Headerless raw voxels: the caller gives dims, type, byte order and the
 * bytes to skip. A file shorter than that is refused (most wrong --dims or
 * --type); a longer one is read as the block the flags describe, with a
 * note, since one field of a multi-field dump is such a block. */
#include "cv_read.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cv_io.h"

int cv_raw_check_size(const char *path, const cv_raw_params *raw, size_t bytes, ivr_err *err) {
    long long have = cv_file_size(path);
    if (have < 0)
        return ivr_fail(err, "cannot open: %s", strerror(errno));
    if (raw->skip < 0 || raw->skip > have)
        return ivr_fail(err, "cannot skip %lld bytes of a %lld-byte file", raw->skip, have);
    unsigned long long after = (unsigned long long)(have - raw->skip);
    if (after < (unsigned long long)bytes)
        return ivr_fail(err,
                        "file has %lld bytes after skipping %lld, but %dx%dx%d %s voxels need "
                        "%zu (check --dims, --type and --skip)",
                        have - raw->skip, raw->skip, raw->dims[0], raw->dims[1], raw->dims[2],
                        cv_type_name(raw->type), bytes);
    if (after > (unsigned long long)bytes)
        fprintf(stderr,
                "ivr-convert: note: %s has %lld bytes after skipping %lld; reading the first "
                "%zu (%dx%dx%d %s), ignoring the %llu after them\n",
                path, have - raw->skip, raw->skip, bytes, raw->dims[0], raw->dims[1], raw->dims[2],
                cv_type_name(raw->type), after - (unsigned long long)bytes);
    return 0;
}

int cv_read_raw(const char *path, const cv_raw_params *raw, cv_volume *vol, ivr_err *err) {
    size_t size = cv_type_size(raw->type);
    size_t n = cv_voxel_count(raw->dims, size);
    if (n == 0)
        return ivr_fail(err, "--dims %dx%dx%d are empty or too large", raw->dims[0], raw->dims[1],
                        raw->dims[2]);
    if (cv_raw_check_size(path, raw, n * size, err) != 0)
        return -1;
    FILE *f = fopen(path, "rb");
    if (!f)
        return ivr_fail(err, "cannot open: %s", strerror(errno));
    void *bytes = malloc(n * size);
    int rc = bytes ? 0 : ivr_fail(err, "out of memory for %zu bytes", n * size);
    if (rc == 0 && fseek(f, (long)raw->skip, SEEK_SET) != 0)
        rc = ivr_fail(err, "cannot skip %lld bytes: %s", raw->skip, strerror(errno));
    if (rc == 0)
        rc = cv_read_exact(f, bytes, n * size, err);
    if (rc == 0)
        rc = cv_volume_alloc(vol, raw->dims, err);
    if (rc == 0) {
        cv_decode(bytes, raw->type, raw->big_endian, n, vol->data);
        vol->type = raw->type;
    }
    free(bytes);
    fclose(f);
    return rc;
}
