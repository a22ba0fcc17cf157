/* NRRD in any encoding Teem knows (raw, gzip, bzip2, ascii, hex, detached)
 * through nrrdLoad. Geometry: `space directions` and `space origin` in the
 * header's space; without a space, per-axis `spacings` and `axis mins`. */
#include "cv_read.h"

#include <limits.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <teem/nrrd.h>

#include "cv_io.h"
#include "cv_orient.h"
#include "cv_slab.h"

/* Teem's biff message is a stack of "[nrrd] function: text" lines; the last
 * one is the most specific. */
int cv_nrrd_biff_fail(ivr_err *err, const char *what) {
    char *msg = biffGetDone(NRRD);
    ivr_fail(err, "%s: %s", what, ivr_teem_message(msg, "(no details)"));
    free(msg);
    return -1;
}

static int nrrd_voxel_type(int type, cv_type *out) {
    static const struct {
        int nrrd;
        cv_type cv;
    } map[] = {
        {nrrdTypeChar, CV_INT8},     {nrrdTypeUChar, CV_UINT8},   {nrrdTypeShort, CV_INT16},
        {nrrdTypeUShort, CV_UINT16}, {nrrdTypeInt, CV_INT32},     {nrrdTypeUInt, CV_UINT32},
        {nrrdTypeLLong, CV_INT64},   {nrrdTypeULLong, CV_UINT64}, {nrrdTypeFloat, CV_FLOAT},
        {nrrdTypeDouble, CV_DOUBLE},
    };
    for (size_t i = 0; i < sizeof map / sizeof map[0]; i++) {
        if (map[i].nrrd == type) {
            *out = map[i].cv;
            return 0;
        }
    }
    return -1;
}

/* The space the output is written in, and the world axes whose sign must
 * change to get there: a left-handed space is made right-handed by
 * negating one axis (x for LAS, which becomes RAS; z for 3D-left-handed). */
static cv_space nrrd_space(int space, double sign[3]) {
    sign[0] = sign[1] = sign[2] = 1;
    switch (space) {
    case nrrdSpaceRightAnteriorSuperior:
        return CV_SPACE_RAS;
    case nrrdSpaceLeftAnteriorSuperior:
        sign[0] = -1;
        return CV_SPACE_RAS;
    case nrrdSpaceLeftPosteriorSuperior:
        return CV_SPACE_LPS;
    case nrrdSpace3DLeftHanded:
        sign[2] = -1;
        return CV_SPACE_RIGHT_HANDED;
    default:
        return CV_SPACE_RIGHT_HANDED;
    }
}

/* With a world space: space directions and space origin are the affine. */
static int nrrd_space_geometry(const Nrrd *nin, cv_volume *vol, ivr_err *err) {
    if (nin->spaceDim != 3)
        return ivr_fail(err, "NRRD space has %u dimensions, need 3", nin->spaceDim);
    double sign[3], step[3][3], origin[3];
    cv_space space = nrrd_space(nin->space, sign);
    for (int w = 0; w < 3; w++) {
        for (int k = 0; k < 3; k++)
            step[k][w] = sign[w] * nin->axis[k].spaceDirection[w];
        origin[w] = sign[w] * nin->spaceOrigin[w];
    }
    if (cv_set_affine(vol, step, origin, err) != 0)
        return ivr_fail_prefix(err, "NRRD space directions");
    vol->space = space;
    return 0;
}

/* Without one: per-axis spacings (a negative one walks towards -axis) and
 * axis mins (a cell-centred min is the cell's edge). */
static int nrrd_plain_geometry(const Nrrd *nin, cv_volume *vol, ivr_err *err) {
    double step[3][3] = {{0}}, origin[3];
    for (int k = 0; k < 3; k++) {
        const NrrdAxisInfo *ax = &nin->axis[k];
        double s = isfinite(ax->spacing) && ax->spacing != 0 ? ax->spacing : 1.0;
        step[k][k] = s;
        origin[k] = 0.0;
        if (isfinite(ax->min))
            origin[k] = ax->min + (ax->center == nrrdCenterCell ? s / 2 : 0);
    }
    return cv_set_affine(vol, step, origin, err);
}

/* Dims and type of a 3-D scalar NRRD. */
static int nrrd_shape(const Nrrd *nin, int dims[3], cv_type *type, ivr_err *err) {
    if (nin->dim != 3)
        return ivr_fail(err, "NRRD has %u dimensions, need a 3-D scalar volume", nin->dim);
    if (nrrd_voxel_type(nin->type, type) != 0)
        return ivr_fail(err, "unsupported NRRD type %s", airEnumStr(nrrdType, nin->type));
    for (int k = 0; k < 3; k++) {
        if (nin->axis[k].size > INT_MAX)
            return ivr_fail(err, "NRRD axis %d is too long (%zu)", k, nin->axis[k].size);
        dims[k] = (int)nin->axis[k].size;
    }
    return 0;
}

static int nrrd_geometry(const Nrrd *nin, cv_volume *vol, ivr_err *err) {
    if (nin->spaceDim > 0)
        return nrrd_space_geometry(nin, vol, err);
    return nrrd_plain_geometry(nin, vol, err);
}

static int nrrd_copy(const Nrrd *nin, cv_volume *vol, ivr_err *err) {
    int dims[3];
    if (nrrd_shape(nin, dims, &vol->type, err) != 0)
        return -1;
    if (cv_volume_alloc(vol, dims, err) != 0)
        return -1;
    size_t n = cv_voxel_count(dims, 1);
    double (*lookup)(const void *, size_t) = nrrdDLookup[nin->type];
    for (size_t i = 0; i < n; i++)
        vol->data[i] = (float)lookup(nin->data, i);
    return nrrd_geometry(nin, vol, err);
}

/* Whether a header line (leading blanks allowed) is "data file: LIST...". */
static int nrrd_line_is_list(const char *s) {
    static const char *const keys[] = {"data file:", "datafile:"};
    while (*s == ' ' || *s == '\t')
        s++;
    for (size_t i = 0; i < sizeof keys / sizeof keys[0]; i++) {
        size_t n = strlen(keys[i]);
        if (strncasecmp(s, keys[i], n) == 0) {
            s += n;
            while (*s == ' ' || *s == '\t')
                s++;
            return strncasecmp(s, "LIST", 4) == 0;
        }
    }
    return 0;
}

/* Teem 1.12 reads past its line buffer when the last file name after
 * "data file: LIST" has no newline (found by fuzzing). Such a header is
 * refused before Teem reads it: scans the header lines up to the blank line
 * that ends them and, for a list, checks that the file ends with '\n'. */
static int nrrd_check_list(const char *path, ivr_err *err) {
    FILE *f = fopen(path, "rb");
    if (!f)
        return 0; /* nrrdLoad says why */
    char line[256];
    int at_start = 1, list = 0;
    while (!list && fgets(line, sizeof line, f)) {
        if (at_start && (strcmp(line, "\n") == 0 || strcmp(line, "\r\n") == 0))
            break; /* end of the header: attached data follows */
        if (at_start)
            list = nrrd_line_is_list(line);
        size_t len = strlen(line);
        at_start = len > 0 && line[len - 1] == '\n';
    }
    int last = list && fseek(f, -1, SEEK_END) == 0 ? fgetc(f) : '\n';
    fclose(f);
    if (last != '\n')
        return ivr_fail(err, "NRRD \"data file: LIST\" header does not end with a newline "
                             "after the last file name");
    return 0;
}

int cv_read_nrrd(const char *path, cv_volume *vol, ivr_err *err) {
    if (nrrd_check_list(path, err) != 0)
        return -1;
    Nrrd *nin = nrrdNew();
    NrrdIoState *nio = nrrdIoStateNew();
    int rc;
    if (!nin || !nio) {
        rc = ivr_fail(err, "out of memory");
    } else if (nrrdLoad(nin, path, nio) != 0) {
        /* Name the encoding: "data read error" alone does not say gzip. */
        char what[256] = "cannot read NRRD";
        if (nio->encoding && nio->encoding != nrrdEncodingUnknown)
            snprintf(what, sizeof what, "cannot read NRRD %s data", nio->encoding->name);
        rc = cv_nrrd_biff_fail(err, what);
    } else {
        rc = nrrd_copy(nin, vol, err);
    }
    nrrdIoStateNix(nio);
    nrrdNuke(nin);
    return rc;
}

/* Where the voxels of a raw-encoded NRRD whose header nio read lie: the
 * header itself or its one detached data file (header-relative unless
 * absolute, Teem's rule). */
static int nrrd_data_path(const char *path, const NrrdIoState *nio, char *out, size_t len) {
    int n;
    if (nio->dataFNFormat || nio->dataFNArr->len > 1)
        return -1;
    if (nio->dataFNArr->len == 0)
        n = snprintf(out, len, "%s", path);
    else if (strcmp(nio->dataFN[0], "-") == 0)
        return -1;
    else if (nio->dataFN[0][0] == '/')
        n = snprintf(out, len, "%s", nio->dataFN[0]);
    else
        n = snprintf(out, len, "%s/%s", nio->path, nio->dataFN[0]);
    return n < 0 || (size_t)n >= len ? -1 : 0;
}

/* The source of a header Teem has read (skipData, data file kept open). */
static int nrrd_fill_source(const char *path, const Nrrd *nin, const NrrdIoState *nio,
                            cv_slab_source *src) {
    ivr_err quiet = {0};
    cv_volume_init(&src->geom);
    if (nio->encoding != nrrdEncodingRaw || !nio->dataFile ||
        nrrd_shape(nin, src->geom.dims, &src->type, &quiet) != 0 ||
        nrrd_geometry(nin, &src->geom, &quiet) != 0 ||
        nrrd_data_path(path, nio, src->path, sizeof src->path) != 0)
        return 0;
    off_t at = ftello(nio->dataFile);
    size_t bytes = cv_voxel_count(src->geom.dims, cv_type_size(src->type));
    long long have = cv_bytes_left(nio->dataFile);
    if (at < 0 || bytes == 0 || have < 0 || (unsigned long long)have < bytes)
        return 0; /* the whole-volume reader says what is wrong */
    src->offset = (long long)at;
    src->big_endian = cv_type_size(src->type) > 1 && nio->endian == airEndianBig;
    if (cv_type_size(src->type) > 1 && nio->endian != airEndianBig &&
        nio->endian != airEndianLittle)
        return 0;
    src->geom.type = src->type;
    return 1;
}

int cv_nrrd_source(const char *path, cv_slab_source *src) {
    char dir[CV_SLAB_PATH];
    const char *slash = strrchr(path, '/');
    int n = snprintf(dir, sizeof dir, "%.*s", slash ? (int)(slash == path ? 1 : slash - path) : 1,
                     slash ? path : ".");
    ivr_err quiet = {0};
    if (n < 0 || (size_t)n >= sizeof dir || nrrd_check_list(path, &quiet) != 0)
        return 0;
    FILE *f = fopen(path, "rb");
    Nrrd *nin = nrrdNew();
    NrrdIoState *nio = nrrdIoStateNew();
    int ok = 0;
    if (f && nin && nio) {
        nrrdIoStateSet(nio, nrrdIoStateSkipData, AIR_TRUE);
        nrrdIoStateSet(nio, nrrdIoStateKeepNrrdDataFileOpen, AIR_TRUE);
        nio->path = airStrdup(dir);
        if (nrrdRead(nin, f, nio) == 0 && nio->format == nrrdFormatNRRD)
            ok = nrrd_fill_source(path, nin, nio, src);
        else
            free(biffGetDone(NRRD));
    }
    if (nio && nio->dataFile && nio->dataFile != f && nio->dataFile != stdin)
        fclose(nio->dataFile);
    if (nio) {
        nio->dataFile = NULL;
        nrrdIoStateNix(nio);
    }
    if (nin)
        nrrdNuke(nin);
    if (f)
        fclose(f);
    return ok;
}
