#include "cv_write.h"

#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <teem/nrrd.h>
#include <unistd.h>

#include "cv_io.h"

#define WRITE_PATH 4096

/* Folder part ("." when none) and file part of path. */
static void write_split(const char *path, char *dir, char *base) {
    const char *slash = strrchr(path, '/');
    if (!slash) {
        snprintf(dir, WRITE_PATH, ".");
        snprintf(base, WRITE_PATH, "%s", path);
    } else {
        snprintf(dir, WRITE_PATH, "%.*s", slash == path ? 1 : (int)(slash - path), path);
        snprintf(base, WRITE_PATH, "%s", slash + 1);
    }
}

/* File name without a .nrrd or .nhdr suffix. */
static void write_stem(const char *base, char *stem) {
    size_t len = strlen(base);
    snprintf(stem, WRITE_PATH, "%s", base);
    if (len > 5 &&
        (strcasecmp(base + len - 5, ".nrrd") == 0 || strcasecmp(base + len - 5, ".nhdr") == 0))
        stem[len - 5] = '\0';
}

void cv_write_data_name(const char *path, char *out, size_t len) {
    char dir[WRITE_PATH], base[WRITE_PATH], stem[WRITE_PATH];
    write_split(path, dir, base);
    write_stem(base, stem);
    if (strrchr(path, '/'))
        snprintf(out, len, "%s/%s.raw", dir, stem);
    else
        snprintf(out, len, "%s.raw", stem);
}

static int write_nrrd_type(cv_type type) {
    switch (type) {
    case CV_UINT8:
        return nrrdTypeUChar;
    case CV_UINT16:
        return nrrdTypeUShort;
    case CV_INT16:
        return nrrdTypeShort;
    case CV_FLOAT:
        return nrrdTypeFloat;
    default:
        return nrrdTypeUnknown;
    }
}

static int write_check(const cv_volume *vol, ivr_err *err) {
    static const char xyz[] = "xyz";
    if (!cv_volume_aligned(vol))
        return ivr_fail(err, "the volume is not axis-aligned (it was not reoriented)");
    if (write_nrrd_type(vol->type) == nrrdTypeUnknown)
        return ivr_fail(err, "cannot write type %s (uint8, uint16, int16 or float)",
                        cv_type_name(vol->type));
    for (int a = 0; a < 3; a++) {
        if (!(vol->spacing[a] > 0) || !isfinite(vol->spacing[a]))
            return ivr_fail(err, "spacing along %c is %g: it must be positive", xyz[a],
                            vol->spacing[a]);
        if (!isfinite(vol->origin[a]))
            return ivr_fail(err, "origin along %c is not finite", xyz[a]);
    }
    return 0;
}

void cv_pack(const float *src, size_t n, cv_type type, void *dst) {
    for (size_t i = 0; i < n; i++) {
        float v = src[i];
        switch (type) {
        case CV_UINT8:
            ((uint8_t *)dst)[i] = (uint8_t)v;
            break;
        case CV_UINT16:
            ((uint16_t *)dst)[i] = (uint16_t)v;
            break;
        case CV_INT16:
            ((int16_t *)dst)[i] = (int16_t)v;
            break;
        default:
            ((float *)dst)[i] = v;
            break;
        }
    }
}

/* The voxels in the output type (values were already converted). */
static void *write_pack(const cv_volume *vol, size_t n) {
    void *buf = malloc(n * cv_type_size(vol->type));
    if (buf)
        cv_pack(vol->data, n, vol->type, buf);
    return buf;
}

static int write_space(cv_space space) {
    switch (space) {
    case CV_SPACE_RAS:
        return nrrdSpaceRightAnteriorSuperior;
    case CV_SPACE_LPS:
        return nrrdSpaceLeftPosteriorSuperior;
    default:
        return nrrdSpace3DRightHanded;
    }
}

/* Wraps buf (not copied) with the geometry ivr reads. */
static int write_wrap(Nrrd *nrrd, void *buf, const cv_volume *vol, ivr_err *err) {
    size_t sizes[3] = {(size_t)vol->dims[0], (size_t)vol->dims[1], (size_t)vol->dims[2]};
    double dirs[NRRD_DIM_MAX][NRRD_SPACE_DIM_MAX];
    memset(dirs, 0, sizeof dirs);
    for (int a = 0; a < 3; a++)
        dirs[a][a] = vol->spacing[a];
    if (nrrdWrap_nva(nrrd, buf, write_nrrd_type(vol->type), 3, sizes) != 0 ||
        nrrdSpaceSet(nrrd, write_space(vol->space)) != 0 ||
        nrrdSpaceOriginSet(nrrd, vol->origin) != 0)
        return cv_nrrd_biff_fail(err, "cannot describe the NRRD");
    nrrdAxisInfoSet_nva(nrrd, nrrdAxisInfoSpaceDirection, dirs);
    return 0;
}

/* dir/name into out (WRITE_PATH bytes); fails when it does not fit. */
static int write_join(char *out, const char *dir, const char *name, ivr_err *err) {
    int len = snprintf(out, WRITE_PATH, "%s/%s", dir, name);
    if (len < 0 || len >= WRITE_PATH)
        return ivr_fail(err, "path %s/%s is too long", dir, name);
    return 0;
}

/* What goes into the files: the whole volume through Teem, or Teem's header
 * alone (skipData) followed by voxels a writer streams, or a header patched
 * to name an existing data file (write_in_place). */
typedef struct {
    cv_write_data_fn data; /* NULL: Teem writes the voxels */
    void *ctx;
    const cv_write_in_place *in_place;
} write_content;

/* Opens tmpdir/name for the streamed voxels and writes them. */
static int write_stream_file(const char *tmpdir, const char *name, const write_content *c,
                             ivr_err *err) {
    char path[WRITE_PATH];
    if (write_join(path, tmpdir, name, err) != 0)
        return -1;
    FILE *f = fopen(path, "wb");
    if (!f)
        return ivr_fail(err, "cannot create %s: %s", path, strerror(errno));
    int rc = c->data(f, c->ctx, err);
    if (fclose(f) != 0 && rc == 0)
        rc = ivr_fail(err, "cannot write %s: %s", path, strerror(errno));
    return rc;
}

/* Writes header (and detached data) into tmpdir under the final names. */
static int write_files(const char *tmpdir, const char *base, const char *stem, const Nrrd *nrrd,
                       int detached, const write_content *c, ivr_err *err) {
    char header[WRITE_PATH];
    if (write_join(header, tmpdir, base, err) != 0)
        return -1;
    NrrdIoState *nio = nrrdIoStateNew();
    if (!nio)
        return ivr_fail(err, "out of memory");
    nio->encoding = nrrdEncodingRaw;
    nio->detachedHeader = detached;
    nio->skipData = c->data || c->in_place;
    /* Teem names the data file base + ".raw" in path, header-relative. */
    nio->path = airStrdup(tmpdir);
    nio->base = airStrdup(stem);
    FILE *f = fopen(header, "wb");
    int rc = 0;
    if (!f)
        rc = ivr_fail(err, "cannot create %s: %s", header, strerror(errno));
    else if (nrrdWrite(f, nrrd, nio) != 0)
        rc = cv_nrrd_biff_fail(err, "cannot write NRRD");
    if (rc == 0 && c->data && !detached)
        rc = c->data(f, c->ctx, err);
    if (f && fclose(f) != 0 && rc == 0)
        rc = ivr_fail(err, "cannot write %s: %s", header, strerror(errno));
    nrrdIoStateNix(nio);
    if (rc == 0 && c->data && detached) {
        char raw[WRITE_PATH];
        int len = snprintf(raw, sizeof raw, "%s.raw", stem);
        rc = len < 0 || len >= WRITE_PATH ? ivr_fail(err, "path is too long")
                                          : write_stream_file(tmpdir, raw, c, err);
    }
    if (rc == 0 && c->in_place)
        rc = cv_write_patch_in_place(header, c->in_place, err);
    return rc;
}

/* Moves tmpdir/name to dir/name. */
static int write_move(const char *tmpdir, const char *dir, const char *name, ivr_err *err) {
    char from[WRITE_PATH], to[WRITE_PATH];
    if (write_join(from, tmpdir, name, err) != 0 || write_join(to, dir, name, err) != 0)
        return -1;
    if (rename(from, to) != 0)
        return ivr_fail(err, "cannot rename %s to %s: %s", from, to, strerror(errno));
    return 0;
}

static void write_remove(const char *dir, const char *name) {
    char p[WRITE_PATH];
    if (write_join(p, dir, name, NULL) == 0)
        unlink(p);
}

/* Writes into a fresh temporary folder beside the output, then renames the
 * data file (if detached) and the header into place. */
static int write_atomic(const char *path, const Nrrd *nrrd, int detached, const write_content *c,
                        ivr_err *err) {
    char dir[WRITE_PATH], base[WRITE_PATH], stem[WRITE_PATH], raw[WRITE_PATH], tmpdir[WRITE_PATH];
    write_split(path, dir, base);
    write_stem(base, stem);
    detached = cv_write_is_detached(path, detached);
    int len = snprintf(raw, sizeof raw, "%s.raw", stem);
    int tlen = snprintf(tmpdir, sizeof tmpdir, "%s/.%s.XXXXXX", dir, base);
    if (len < 0 || len >= WRITE_PATH || tlen < 0 || tlen >= WRITE_PATH)
        return ivr_fail(err, "path is too long");
    if (!mkdtemp(tmpdir))
        return ivr_fail(err, "cannot create a temporary folder in %s: %s", dir, strerror(errno));
    int rc = write_files(tmpdir, base, stem, nrrd, detached, c, err);
    /* Data first: the header never names a file that is not there yet. */
    if (rc == 0 && detached && !c->in_place)
        rc = write_move(tmpdir, dir, raw, err);
    if (rc == 0 && write_move(tmpdir, dir, base, err) != 0) {
        rc = -1;
        if (detached && !c->in_place)
            write_remove(dir, raw);
    }
    write_remove(tmpdir, base);
    write_remove(tmpdir, raw);
    rmdir(tmpdir);
    return rc;
}

int cv_write_is_detached(const char *path, int detached) {
    size_t len = strlen(path);
    return detached || (len >= 5 && strcasecmp(path + len - 5, ".nhdr") == 0);
}

int cv_write_nrrd(const char *path, const cv_volume *vol, int detached, ivr_err *err) {
    if (write_check(vol, err) != 0)
        return ivr_fail_prefix(err, "writing %s", path);
    size_t n = cv_voxel_count(vol->dims, 1);
    void *buf = write_pack(vol, n);
    Nrrd *nrrd = nrrdNew();
    int rc = buf && nrrd ? 0 : ivr_fail(err, "out of memory");
    if (rc == 0)
        rc = write_wrap(nrrd, buf, vol, err);
    if (rc == 0)
        rc = write_atomic(path, nrrd, detached, &(write_content){0}, err);
    if (nrrd)
        nrrdNix(nrrd);
    free(buf);
    return rc == 0 ? 0 : ivr_fail_prefix(err, "writing %s", path);
}

/* The header of geometry geom (its data never read: skipData), with what
 * streams the voxels or names them in place. */
static int write_header_of(const char *path, const cv_volume *geom, int detached,
                           const write_content *c, ivr_err *err) {
    static unsigned char unused; /* Teem wants a data pointer it will not read */
    if (write_check(geom, err) != 0)
        return ivr_fail_prefix(err, "writing %s", path);
    Nrrd *nrrd = nrrdNew();
    int rc = nrrd ? write_wrap(nrrd, &unused, geom, err) : ivr_fail(err, "out of memory");
    if (rc == 0)
        rc = write_atomic(path, nrrd, detached, c, err);
    if (nrrd)
        nrrdNix(nrrd);
    return rc == 0 ? 0 : ivr_fail_prefix(err, "writing %s", path);
}

int cv_write_nrrd_stream(const char *path, const cv_volume *geom, int detached,
                         cv_write_data_fn data, void *ctx, ivr_err *err) {
    return write_header_of(path, geom, detached, &(write_content){data, ctx, NULL}, err);
}

int cv_write_nrrd_in_place(const char *path, const cv_volume *geom, const cv_write_in_place *place,
                           ivr_err *err) {
    char dir[WRITE_PATH], base[WRITE_PATH], name[WRITE_PATH];
    write_split(path, dir, base);
    if (cv_write_relative(dir, place->data_path, name, sizeof name, err) != 0)
        return ivr_fail_prefix(err, "writing %s", path);
    cv_write_in_place named = *place;
    named.data_path = name; /* as the header names it */
    return write_header_of(path, geom, 1, &(write_content){NULL, NULL, &named}, err);
}
