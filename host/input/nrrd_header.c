/* NRRD header parsing: Teem reads the header (data skipped), this file checks
 * that ivr can read the voxels in place with MPI-IO and turns the header into
 * an ivr_volume_info. Pure: neither MPI nor OpenCL. */
#include "input/volume.h"
#include "input/hdf5.h"

#include <ctype.h>
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>

#include <teem/nrrd.h>

/* A direction counts as axis-aligned when its off-axis components are this
 * small relative to its length: headers written with %g carry rounding. */
#define HEADER_AXIS_TOL 1e-6

/* What one header parse holds; header_close() releases all of it. */
typedef struct {
    const char *path;
    FILE *file;
    Nrrd *nrrd;
    NrrdIoState *nio;
} header_ctx;

size_t voxel_type_size(ivr_voxel_type type) {
    switch (type) {
    case IVR_U8:
        return 1;
    case IVR_U16:
    case IVR_I16:
        return 2;
    case IVR_F32:
        return 4;
    }
    return 0;
}

ivr_voxel_type voxel_memory_type(ivr_voxel_type type) {
    return type == IVR_I16 ? IVR_F32 : type;
}

const char *voxel_type_name(ivr_voxel_type type) {
    switch (type) {
    case IVR_U8:
        return "uint8";
    case IVR_U16:
        return "uint16";
    case IVR_I16:
        return "int16";
    case IVR_F32:
        return "float";
    }
    return "unknown";
}

size_t box_voxels(const ivr_box3i *box) {
    size_t n = 1;
    for (int a = 0; a < 3; a++) {
        if (box->hi[a] <= box->lo[a]) {
            return 0;
        }
        n *= (size_t)(box->hi[a] - box->lo[a]);
    }
    return n;
}

/* The ivr-convert command that turns `path` into a NRRD ivr reads, ready to
 * run as printed: the input as given and STEM-ivr.nrrd beside it (STEM: the
 * path less .nrrd or .nhdr), then `extra` options. ivr-convert reorients,
 * re-encodes and converts types by itself, so no other option is needed. */
static const char *header_fix_command(const char *path, const char *extra, char *out, size_t len) {
    /* Each word gets under half a message: both fit with the options. */
    char stem[IVR_PATH_LEN], output[IVR_PATH_LEN + 16], in_word[IVR_ERR_LEN / 2 - 32],
        out_word[IVR_ERR_LEN / 2 - 32];
    size_t n = strlen(path);
    int cut =
        n > 5 && (strcasecmp(path + n - 5, ".nrrd") == 0 || strcasecmp(path + n - 5, ".nhdr") == 0);
    snprintf(stem, sizeof stem, "%.*s", (int)(cut ? n - 5 : n), path);
    snprintf(output, sizeof output, "%s-ivr.nrrd", stem);
    ivr_shell_word(path, in_word, sizeof in_word);
    ivr_shell_word(output, out_word, sizeof out_word);
    snprintf(out, len, "ivr-convert %s %s%s", in_word, out_word, extra);
    return out;
}

/* Teem's biff text is a chain of "[nrrd] function: message" lines, outermost
 * first; the last line says what actually went wrong. */
static int header_fail_teem(const header_ctx *ctx, ivr_err *err) {
    char *chain = biffGetDone(NRRD);
    const char *what = ivr_teem_message(chain, "unknown Teem error");
    /* A negative byte skip that seeks before the start means too few bytes. */
    const char *hint = (ctx->nio->byteSkip < 0 && strstr(what, "fseek"))
                           ? " (data file shorter than the header says: truncated?)"
                           : "";
    ivr_fail(err, "%s: cannot parse NRRD header: %s%s", ctx->path, what, hint);
    free(chain);
    return -1;
}

/* Teem resolves a detached data file against nio->path, the header's folder
 * without the trailing slash. */
static int header_folder(const char *path, char *dir, size_t len) {
    const char *slash = strrchr(path, '/');
    if (!slash) {
        return snprintf(dir, len, ".") >= (int)len ? -1 : 0;
    }
    if (slash == path) {
        return snprintf(dir, len, "/") >= (int)len ? -1 : 0;
    }
    int n = (int)(slash - path);
    return snprintf(dir, len, "%.*s", n, path) >= (int)len ? -1 : 0;
}

/* Whether a header line (leading blanks allowed) is "data file: LIST...". */
static int header_line_is_list(const char *s) {
    static const char *const keys[] = {"data file:", "datafile:"};
    while (*s == ' ' || *s == '\t') {
        s++;
    }
    for (size_t i = 0; i < sizeof keys / sizeof keys[0]; i++) {
        size_t n = strlen(keys[i]);
        if (strncasecmp(s, keys[i], n) == 0) {
            s += n;
            while (*s == ' ' || *s == '\t') {
                s++;
            }
            return strncasecmp(s, "LIST", 4) == 0;
        }
    }
    return 0;
}

/* Teem 1.12 reads past its line buffer when the last file name after
 * "data file: LIST" has no newline (found by fuzzing), so the header lines,
 * up to the blank line that ends them, are scanned for it first; ivr reads
 * one data file and refuses a list anyway. Leaves the file rewound. */
static int header_has_list(FILE *file) {
    char line[256];
    int at_start = 1, found = 0;
    while (!found && fgets(line, sizeof line, file)) {
        if (at_start && (strcmp(line, "\n") == 0 || strcmp(line, "\r\n") == 0)) {
            break; /* end of the header: attached data follows */
        }
        if (at_start) {
            found = header_line_is_list(line);
        }
        size_t len = strlen(line);
        at_start = len > 0 && line[len - 1] == '\n';
    }
    rewind(file);
    return found;
}

/* Opening ourselves and checking the magic gives a clear message for files
 * that are not NRRD at all; nrrdRead would try PNG, PNM, VTK and text too. */
static int header_open(header_ctx *ctx, ivr_err *err) {
    ctx->file = fopen(ctx->path, "rb");
    if (!ctx->file) {
        return ivr_fail(err, "%s: cannot open: %s", ctx->path, strerror(errno));
    }
    char magic[4];
    size_t got = fread(magic, 1, sizeof magic, ctx->file);
    if (ferror(ctx->file)) {
        return ivr_fail(err, "%s: cannot read: %s", ctx->path, strerror(errno));
    }
    if (got < sizeof magic || memcmp(magic, "NRRD", sizeof magic) != 0) {
        return ivr_fail(err, "%s: not a NRRD file (no \"NRRD000x\" magic on the first line)",
                        ctx->path);
    }
    rewind(ctx->file);
    if (header_has_list(ctx->file)) {
        char fix[IVR_ERR_LEN];
        return ivr_fail(err,
                        "%s: multiple data files are not supported: ivr reads one raw file; "
                        "join them with `%s`",
                        ctx->path, header_fix_command(ctx->path, "", fix, sizeof fix));
    }
    return 0;
}

/* Header only: skipData leaves the data alone, keepNrrdDataFileOpen leaves
 * the data file positioned after Teem's line and byte skips, so ftell() gives
 * the data offset for attached and detached data alike. */
static int header_parse(header_ctx *ctx, ivr_err *err) {
    char dir[IVR_PATH_LEN];
    if (header_folder(ctx->path, dir, sizeof dir) != 0) {
        return ivr_fail(err, "%s: path too long", ctx->path);
    }
    ctx->nrrd = nrrdNew();
    ctx->nio = nrrdIoStateNew();
    if (!ctx->nrrd || !ctx->nio) {
        return ivr_fail(err, "%s: out of memory for the NRRD header", ctx->path);
    }
    nrrdIoStateSet(ctx->nio, nrrdIoStateSkipData, AIR_TRUE);
    nrrdIoStateSet(ctx->nio, nrrdIoStateKeepNrrdDataFileOpen, AIR_TRUE);
    ctx->nio->path = airStrdup(dir);
    if (nrrdRead(ctx->nrrd, ctx->file, ctx->nio) != 0) {
        return header_fail_teem(ctx, err);
    }
    if (ctx->nio->format != nrrdFormatNRRD) {
        return ivr_fail(err, "%s: not a NRRD file", ctx->path);
    }
    return 0;
}

static void header_close(header_ctx *ctx) {
    NrrdIoState *nio = ctx->nio;
    if (nio && nio->dataFile && nio->dataFile != ctx->file && nio->dataFile != stdin) {
        fclose(nio->dataFile);
    }
    if (nio) {
        nio->dataFile = NULL;
        nrrdIoStateNix(nio);
    }
    if (ctx->nrrd) {
        nrrdNuke(ctx->nrrd);
    }
    if (ctx->file) {
        fclose(ctx->file);
    }
}

static int header_check_type(const header_ctx *ctx, ivr_volume_info *info, ivr_err *err) {
    switch (ctx->nrrd->type) {
    case nrrdTypeUChar:
        info->type = IVR_U8;
        return 0;
    case nrrdTypeUShort:
        info->type = IVR_U16;
        return 0;
    case nrrdTypeShort:
        info->type = IVR_I16;
        return 0;
    case nrrdTypeFloat:
        info->type = IVR_F32;
        return 0;
    default: {
        char fix[IVR_ERR_LEN];
        return ivr_fail(err,
                        "%s: voxel type '%s' is not supported (ivr reads uint8, uint16, int16 "
                        "and float); convert with `%s`",
                        ctx->path, airEnumStr(nrrdType, ctx->nrrd->type),
                        header_fix_command(ctx->path, "", fix, sizeof fix));
    }
    }
}

/* ivr reads the file in place with MPI-IO, so the bytes on disk must be the
 * voxels themselves. */
static int header_check_encoding(const header_ctx *ctx, ivr_volume_info *info, ivr_err *err) {
    const NrrdIoState *nio = ctx->nio;
    if (nio->encoding != nrrdEncodingRaw) {
        char name[32]; /* Teem says "ASCII"; headers say "ascii" */
        size_t i = 0;
        for (const char *c = nio->encoding->name; *c && i + 1 < sizeof name; c++) {
            name[i++] = (char)tolower((unsigned char)*c);
        }
        name[i] = '\0';
        char fix[IVR_ERR_LEN];
        return ivr_fail(err,
                        "%s: encoding '%s' is not supported (ivr reads raw data in place with "
                        "MPI-IO); convert with `%s`",
                        ctx->path, name, header_fix_command(ctx->path, "", fix, sizeof fix));
    }
    if (nio->endian == airEndianBig) {
        info->big_endian = 1;
    } else if (nio->endian == airEndianLittle || voxel_type_size(info->type) == 1) {
        info->big_endian = 0;
    } else {
        return ivr_fail(err, "%s: no 'endian:' field for %s voxels", ctx->path,
                        voxel_type_name(info->type));
    }
    return 0;
}

static int header_check_dims(const header_ctx *ctx, ivr_volume_info *info, ivr_err *err) {
    const Nrrd *nrrd = ctx->nrrd;
    if (nrrd->dim != 3) {
        return ivr_fail(err, "%s: dimension %u is not supported: ivr renders 3-D volumes",
                        ctx->path, nrrd->dim);
    }
    for (int a = 0; a < 3; a++) {
        size_t n = nrrd->axis[a].size;
        if (n == 0 || n > INT_MAX) {
            return ivr_fail(err, "%s: size %zu of axis %d is out of range (1 to %d)", ctx->path, n,
                            a, INT_MAX);
        }
        info->dims[a] = (int)n;
    }
    return 0;
}

/* Per-axis "spacings:" (or none at all): no world space, origin at zero. */
static int header_spacings(const header_ctx *ctx, ivr_volume_info *info, ivr_err *err) {
    for (int a = 0; a < 3; a++) {
        double s = ctx->nrrd->axis[a].spacing;
        if (isnan(s)) {
            s = 1.0;
        }
        if (s < 0) {
            char fix[IVR_ERR_LEN];
            return ivr_fail(err, "%s: axis %d has negative spacing %g (flipped); convert with `%s`",
                            ctx->path, a, s, header_fix_command(ctx->path, "", fix, sizeof fix));
        }
        if (!(s > 0) || isinf(s)) {
            return ivr_fail(err, "%s: axis %d has invalid spacing %g", ctx->path, a, s);
        }
        info->spacing[a] = s;
        info->origin[a] = 0.0;
    }
    return 0;
}

/* The world axis an axis' direction runs along, -1 if it is oblique, -2 if
 * it has no usable length. */
static int header_direction_axis(const double v[3], double *len) {
    int k = 0;
    for (int c = 1; c < 3; c++) {
        if (fabs(v[c]) > fabs(v[k])) {
            k = c;
        }
    }
    *len = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (!(*len > 0) || isinf(*len)) {
        return -2;
    }
    for (int c = 0; c < 3; c++) {
        if (c != k && fabs(v[c]) > HEADER_AXIS_TOL * *len) {
            return -1;
        }
    }
    return k;
}

/* "space directions:" must be the identity up to positive scales: ivr's
 * World space convention has index axis a along world axis a. Oblique ones
 * cannot be fixed by reordering; flipped or permuted ones can. */
static int header_directions(const header_ctx *ctx, ivr_volume_info *info, ivr_err *err) {
    const Nrrd *nrrd = ctx->nrrd;
    const char *p = ctx->path;
    if (nrrd->spaceDim != 3) {
        return ivr_fail(err, "%s: space dimension %u is not supported: ivr needs a 3-D space", p,
                        nrrd->spaceDim);
    }
    int world[3];
    char fix[IVR_ERR_LEN];
    if (nrrd->space == nrrdSpaceLeftAnteriorSuperior || nrrd->space == nrrdSpace3DLeftHanded) {
        return ivr_fail(err,
                        "%s: left-handed space '%s': ivr renders a right-handed world, where "
                        "this volume would appear mirrored; convert with `%s`",
                        p, airEnumStr(nrrdSpace, nrrd->space),
                        header_fix_command(p, "", fix, sizeof fix));
    }
    for (int a = 0; a < 3; a++) {
        const double *v = nrrd->axis[a].spaceDirection;
        if (isnan(v[0]) || isnan(v[1]) || isnan(v[2])) {
            return ivr_fail(err, "%s: axis %d has no space direction ('none')", p, a);
        }
        world[a] = header_direction_axis(v, &info->spacing[a]);
        if (world[a] == -2) {
            return ivr_fail(err, "%s: axis %d has a zero or infinite space direction (%g,%g,%g)", p,
                            a, v[0], v[1], v[2]);
        }
        if (world[a] < 0) {
            return ivr_fail(err,
                            "%s: oblique space direction (%g,%g,%g) on axis %d: ivr renders "
                            "axis-aligned volumes only; resample with `%s`",
                            p, v[0], v[1], v[2], a,
                            header_fix_command(p, " --oblique resample", fix, sizeof fix));
        }
        for (int b = 0; b < a; b++) {
            if (world[b] == world[a]) {
                return ivr_fail(err,
                                "%s: oblique space directions: axes %d and %d both run along "
                                "world axis %d",
                                p, b, a, world[a]);
            }
        }
    }
    for (int a = 0; a < 3; a++) {
        if (world[a] != a) {
            return ivr_fail(err,
                            "%s: permuted axes: axis %d runs along world axis %d (ivr needs "
                            "axes in x, y, z order); convert with `%s`",
                            p, a, world[a], header_fix_command(p, "", fix, sizeof fix));
        }
        if (nrrd->axis[a].spaceDirection[a] < 0) {
            return ivr_fail(err,
                            "%s: flipped axis %d: its space direction points along -%c; convert "
                            "with `%s`",
                            p, a, "xyz"[a], header_fix_command(p, "", fix, sizeof fix));
        }
        double o = nrrd->spaceOrigin[a];
        info->origin[a] = isnan(o) ? 0.0 : o;
    }
    return 0;
}

/* Which way the anatomical axes run, for spaces that name them. */
static void header_anatomy(const Nrrd *nrrd, ivr_volume_info *info) {
    memset(info->anterior, 0, sizeof info->anterior);
    memset(info->superior, 0, sizeof info->superior);
    int space = nrrd->space;
    if (space == nrrdSpaceRightAnteriorSuperior || space == nrrdSpaceLeftAnteriorSuperior)
        info->anterior[1] = 1, info->superior[2] = 1;
    else if (space == nrrdSpaceLeftPosteriorSuperior)
        info->anterior[1] = -1, info->superior[2] = 1;
}

static int header_geometry(const header_ctx *ctx, ivr_volume_info *info, ivr_err *err) {
    header_anatomy(ctx->nrrd, info);
    if (ctx->nrrd->spaceDim == 0) {
        return header_spacings(ctx, info, err);
    }
    return header_directions(ctx, info, err);
}

/* Teem's own rule for header-relative data file names (_NEED_PATH). */
static int header_name_is_absolute(const char *name) {
    return name[0] == '/' || (name[0] != '\0' && name[1] == ':');
}

static int header_data_path(const header_ctx *ctx, ivr_volume_info *info, ivr_err *err) {
    const NrrdIoState *nio = ctx->nio;
    const char *p = ctx->path;
    if (nio->dataFNFormat || nio->dataFNArr->len > 1) {
        char fix[IVR_ERR_LEN];
        return ivr_fail(err,
                        "%s: multiple data files are not supported: ivr reads one raw file; "
                        "join them with `%s`",
                        p, header_fix_command(p, "", fix, sizeof fix));
    }
    int n;
    if (nio->dataFNArr->len == 0) {
        n = snprintf(info->data_path, sizeof info->data_path, "%s", p);
    } else if (strcmp(nio->dataFN[0], "-") == 0) {
        return ivr_fail(err, "%s: data file '-' (standard input) is not supported", p);
    } else if (header_name_is_absolute(nio->dataFN[0])) {
        n = snprintf(info->data_path, sizeof info->data_path, "%s", nio->dataFN[0]);
    } else {
        n = snprintf(info->data_path, sizeof info->data_path, "%s/%s", nio->path, nio->dataFN[0]);
    }
    if (n < 0 || (size_t)n >= sizeof info->data_path) {
        return ivr_fail(err, "%s: data file path too long", p);
    }
    return 0;
}

static int header_data_offset(const header_ctx *ctx, ivr_volume_info *info, ivr_err *err) {
    FILE *data = ctx->nio->dataFile;
    long off = data ? ftell(data) : -1;
    if (off < 0) {
        return ivr_fail(err, "%s: cannot find where the data starts in %s", ctx->path,
                        info->data_path);
    }
    info->data_offset = off;
    return 0;
}

/* MPI-IO reads past the end silently (short reads), so a short file must be
 * refused here, where the message can still name it. */
static int header_check_size(const header_ctx *ctx, const ivr_volume_info *info, ivr_err *err) {
    const char *p = ctx->path;
    size_t type_size = voxel_type_size(info->type);
    unsigned long long voxels = 1;
    for (int a = 0; a < 3; a++) {
        voxels *= (unsigned long long)info->dims[a]; /* Teem checked it fits size_t */
    }
    if (voxels > (unsigned long long)LLONG_MAX / type_size) {
        return ivr_fail(err, "%s: sizes too large: %llu voxels overflow a file offset", p, voxels);
    }
    long long need = (long long)(voxels * type_size);
    struct stat st;
    if (stat(info->data_path, &st) != 0) {
        return ivr_fail(err, "%s: cannot stat data file %s: %s", p, info->data_path,
                        strerror(errno));
    }
    if (!S_ISREG(st.st_mode)) {
        return ivr_fail(err, "%s: data file %s is not a regular file", p, info->data_path);
    }
    long long have = (long long)st.st_size - info->data_offset;
    if (have < need) {
        return ivr_fail(err,
                        "%s: truncated: header says %lld bytes, file %s has %lld after offset "
                        "%lld",
                        p, need, info->data_path, have < 0 ? 0 : have, info->data_offset);
    }
    return 0;
}

static int header_check(const header_ctx *ctx, ivr_volume_info *info, ivr_err *err) {
    if (header_check_dims(ctx, info, err) != 0 || header_check_type(ctx, info, err) != 0 ||
        header_check_encoding(ctx, info, err) != 0 || header_geometry(ctx, info, err) != 0 ||
        header_data_path(ctx, info, err) != 0 || header_data_offset(ctx, info, err) != 0) {
        return -1;
    }
    return header_check_size(ctx, info, err);
}

int volume_read_header(const char *path, ivr_volume_info *info, ivr_err *err) {
    if (hdf5_is_name(path))
        return hdf5_read_header(path, -1, info, err);
    header_ctx ctx = {.path = path};
    ivr_volume_info out;
    memset(&out, 0, sizeof out);
    int rc = header_open(&ctx, err);
    if (rc == 0) {
        rc = header_parse(&ctx, err);
    }
    if (rc == 0) {
        rc = header_check(&ctx, &out, err);
    }
    header_close(&ctx);
    if (rc == 0) {
        snprintf(out.source_note, sizeof out.source_note,
                 "NRRD: raw data at byte %lld of its data file, x fastest", out.data_offset);
        out.volume_index = -1;
        *info = out;
    }
    return rc;
}
