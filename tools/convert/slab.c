#include "cv_slab.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>

#include "cv_io.h"

size_t cv_slab_plane_bytes(const cv_slab_source *src) {
    return (size_t)src->geom.dims[0] * (size_t)src->geom.dims[1] * cv_type_size(src->type);
}

/* IVR_CONVERT_SLAB_PLANES as a count, or -1 when unset or not a number. */
static int slab_forced(void) {
    const char *s = getenv("IVR_CONVERT_SLAB_PLANES");
    char *end;
    if (!s || !*s)
        return -1;
    long v = strtol(s, &end, 10);
    return *end || v < 0 || v > 1 << 20 ? -1 : (int)v;
}

int cv_slab_disabled(void) {
    return slab_forced() == 0;
}

int cv_slab_planes(const cv_slab_source *src) {
    int forced = slab_forced();
    size_t plane = (size_t)src->geom.dims[0] * (size_t)src->geom.dims[1] * sizeof(float);
    size_t n = forced > 0 ? (size_t)forced : CV_SLAB_BYTES / (plane ? plane : 1);
    if (n < 1)
        n = 1;
    return n > (size_t)src->geom.dims[2] ? src->geom.dims[2] : (int)n;
}

int cv_slab_read_bytes(FILE *f, const cv_slab_source *src, int z0, int nz, void *dst,
                       ivr_err *err) {
    size_t plane = cv_slab_plane_bytes(src);
    long long at = src->offset + (long long)z0 * (long long)plane;
    if (fseeko(f, (off_t)at, SEEK_SET) != 0)
        return ivr_fail(err, "cannot seek to byte %lld: %s", at, strerror(errno));
    return cv_read_exact(f, dst, plane * (size_t)nz, err);
}

int cv_slab_source_raw(const char *path, const cv_raw_params *raw, cv_slab_source *src,
                       ivr_err *err) {
    memset(src, 0, sizeof *src);
    size_t size = cv_type_size(raw->type);
    size_t n = cv_voxel_count(raw->dims, size);
    if (n == 0)
        return ivr_fail(err, "%s: --dims %dx%dx%d are empty or too large", path, raw->dims[0],
                        raw->dims[1], raw->dims[2]);
    if (cv_raw_check_size(path, raw, n * size, err) != 0)
        return ivr_fail_prefix(err, "%s", path);
    int len = snprintf(src->path, sizeof src->path, "%s", path);
    if (len < 0 || len >= (int)sizeof src->path)
        return ivr_fail(err, "%s: path is too long", path);
    src->offset = raw->skip;
    src->type = raw->type;
    src->big_endian = raw->big_endian;
    cv_volume_init(&src->geom);
    memcpy(src->geom.dims, raw->dims, sizeof src->geom.dims);
    src->geom.type = raw->type;
    return 0;
}

int cv_slab_source_find(const char *path, const cv_raw_params *raw, const cv_read_choice *choice,
                        cv_slab_source *src, ivr_err *err) {
    memset(src, 0, sizeof *src);
    if (raw)
        return cv_slab_source_raw(path, raw, src, err) == 0 ? 1 : -1;
    cv_format format;
    ivr_err quiet = {0};
    if (cv_detect_format(path, &format, &quiet) != 0 || choice->array)
        return 0;
    if (format == CV_FORMAT_HDF5)
        return cv_hdf5_source(path, choice->volume, src, err);
    if (format == CV_FORMAT_NIFTI)
        return cv_nifti_source(path, choice->volume, src);
    if (choice->volume >= 0)
        return 0; /* refused by the whole-volume reader */
    switch (format) {
    case CV_FORMAT_NRRD:
        return cv_nrrd_source(path, src);
    case CV_FORMAT_META:
        return cv_meta_source(path, src);
    case CV_FORMAT_VTK:
        return cv_vtk_source(path, src);
    case CV_FORMAT_MRC:
        return cv_mrc_source(path, src);
    default:
        return 0;
    }
}
