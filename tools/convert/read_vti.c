/* VTK XML image data (.vti), ParaView's own format:
 *
 *   <VTKFile type="ImageData" byte_order="LittleEndian" header_type="UInt64"
 *            compressor="vtkZLibDataCompressor">
 *     <ImageData WholeExtent="0 4 0 3 0 2" Origin="0 0 0" Spacing="1 1 1">
 *       <Piece Extent="0 4 0 3 0 2">
 *         <PointData Scalars="density">
 *           <DataArray type="Float32" Name="density" format="appended" offset="0"/>
 *     ...
 *     <AppendedData encoding="raw">_...binary...</AppendedData>
 *
 * One piece, one-component point data, a Direction (if any) of identity.
 * Arrays are ascii (numbers), binary (base64 inline) or appended (raw or
 * base64 after the '_'); binary data starts with a size header (UInt32 or
 * UInt64: the byte count, or with zlib the block count, block size, last
 * block size and each block's compressed size) and is zlib blocks when
 * compressed. The appended section is not XML, so the tags are read by a
 * small tokenizer for this subset (no DTDs, CDATA or entities in values)
 * that stops where it begins. */
#include "vti_internal.h"

/* Exactly n numbers in an attribute value. */
static int vti_numbers(const char *key, const char *value, int n, double *out, ivr_err *err) {
    const char *p = value;
    for (int i = 0; i < n; i++) {
        char *end;
        out[i] = strtod(p, &end);
        if (end == p || !isfinite(out[i]))
            return ivr_fail(err, "%s needs %d numbers, got \"%s\"", key, n, value);
        p = end;
    }
    while (vti_is_space(*p))
        p++;
    if (*p)
        return ivr_fail(err, "%s needs %d numbers, got \"%s\"", key, n, value);
    return 0;
}

/* An optional attribute with n numbers; out is left as it is when absent.
 * Returns 1 found, 0 absent, -1 malformed. */
static int vti_attr_numbers(vti_span attrs, const char *key, int n, double *out, ivr_err *err) {
    char value[VTI_VALUE];
    int found = vti_attr(attrs, key, value, sizeof value, err);
    if (found <= 0)
        return found;
    return vti_numbers(key, value, n, out, err);
}

static int vti_root(const vti_doc *d, vti_grid *g, ivr_err *err) {
    char value[VTI_VALUE];
    int found = vti_attr(d->root, "type", value, sizeof value, err);
    if (found < 0)
        return -1;
    if (!found || strcmp(value, "ImageData") != 0)
        return ivr_fail(err, "VTK XML file of type \"%s\": only ImageData (.vti) is supported",
                        found ? value : "(none)");
    if ((found = vti_attr(d->root, "byte_order", value, sizeof value, err)) < 0)
        return -1;
    if (found && strcmp(value, "BigEndian") != 0 && strcmp(value, "LittleEndian") != 0)
        return ivr_fail(err, "unknown VTK byte_order \"%s\"", value);
    g->big_endian = found && strcmp(value, "BigEndian") == 0;
    g->header_bytes = 4;
    if ((found = vti_attr(d->root, "header_type", value, sizeof value, err)) < 0)
        return -1;
    if (found && strcmp(value, "UInt64") == 0)
        g->header_bytes = 8;
    else if (found && strcmp(value, "UInt32") != 0)
        return ivr_fail(err, "unknown VTK header_type \"%s\" (need UInt32 or UInt64)", value);
    if ((found = vti_attr(d->root, "compressor", value, sizeof value, err)) < 0)
        return -1;
    g->zlib = found && value[0];
    if (g->zlib && strcmp(value, "vtkZLibDataCompressor") != 0)
        return ivr_fail(err, "VTK compressor %s is not supported (only vtkZLibDataCompressor)",
                        value);
    return 0;
}

/* "x0 x1 y0 y1 z0 z1" into sizes and first indices. */
static int vti_extent(vti_span attrs, const char *key, int dims[3], double first[3], ivr_err *err) {
    double e[6];
    char value[VTI_VALUE];
    int found = vti_attr(attrs, key, value, sizeof value, err);
    if (found <= 0)
        return found < 0 ? -1 : ivr_fail(err, "VTK ImageData has no %s", key);
    if (vti_numbers(key, value, 6, e, err) != 0)
        return -1;
    for (int k = 0; k < 3; k++) {
        double size = e[2 * k + 1] - e[2 * k] + 1;
        if (e[2 * k] != floor(e[2 * k]) || e[2 * k + 1] != floor(e[2 * k + 1]) ||
            fabs(e[2 * k]) > 1e9 || !(size >= 1 && size <= 1e9))
            return ivr_fail(err, "bad %s \"%s\"", key, value);
        dims[k] = (int)size;
        first[k] = e[2 * k];
    }
    return 0;
}

/* Rotated or mirrored grids are refused, as ivr renders axis-aligned ones. */
static int vti_check_direction(vti_span image, ivr_err *err) {
    double m[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    if (vti_attr_numbers(image, "Direction", 9, m, err) < 0)
        return -1;
    for (int i = 0; i < 9; i++)
        if (fabs(m[i] - (i % 4 == 0)) > 1e-6)
            return ivr_fail(err,
                            "VTK Direction %g %g %g %g %g %g %g %g %g is not the identity: ivr "
                            "renders axis-aligned, unmirrored grids only; resample it first",
                            m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8]);
    return 0;
}

static int vti_image(const vti_doc *d, vti_grid *g, ivr_err *err) {
    if (!d->image.p)
        return ivr_fail(err, "VTK XML file has no <ImageData> element");
    if (d->pieces != 1)
        return ivr_fail(err, "VTK ImageData has %d pieces: need exactly one", d->pieces);
    double first[3], piece_first[3];
    int piece_dims[3];
    if (vti_extent(d->image, "WholeExtent", g->dims, first, err) != 0 ||
        vti_extent(d->piece, "Extent", piece_dims, piece_first, err) != 0)
        return -1;
    if (memcmp(piece_dims, g->dims, sizeof piece_dims) != 0 ||
        memcmp(piece_first, first, sizeof first) != 0)
        return ivr_fail(err, "the VTK Piece's Extent differs from the WholeExtent");
    double origin[3] = {0, 0, 0};
    for (int k = 0; k < 3; k++)
        g->spacing[k] = 1;
    if (vti_attr_numbers(d->image, "Origin", 3, origin, err) < 0 ||
        vti_attr_numbers(d->image, "Spacing", 3, g->spacing, err) < 0 ||
        vti_check_direction(d->image, err) != 0)
        return -1;
    for (int k = 0; k < 3; k++) {
        if (!(g->spacing[k] > 0))
            return ivr_fail(err, "VTK Spacing %g along %c: need positive spacings", g->spacing[k],
                            "xyz"[k]);
        g->origin[k] = origin[k] + first[k] * g->spacing[k];
    }
    return 0;
}

static int vti_components(const vti_array *a, long *components, ivr_err *err) {
    char value[VTI_VALUE];
    int found = vti_attr(a->attrs, "NumberOfComponents", value, sizeof value, err);
    if (found < 0)
        return -1;
    char *end;
    *components = found ? strtol(value, &end, 10) : 1;
    if (found && (end == value || *end))
        return ivr_fail(err, "bad NumberOfComponents \"%s\"", value);
    return 0;
}

/* Index of the array called `name`, or -1 (-2 on a malformed tag). */
static int vti_array_named(const vti_doc *d, const char *name, ivr_err *err) {
    for (int i = 0; i < d->narrays; i++) {
        char value[VTI_VALUE];
        int found = vti_attr(d->arrays[i].attrs, "Name", value, sizeof value, err);
        if (found < 0)
            return -2;
        if (found && strcmp(value, name) == 0)
            return i;
    }
    return -1;
}

/* The names there are, for a message. */
static void vti_array_names(const vti_doc *d, char *out, size_t size) {
    size_t used = 0;
    out[0] = '\0';
    for (int i = 0; i < d->narrays && used + 1 < size; i++) {
        char value[VTI_VALUE];
        if (vti_attr(d->arrays[i].attrs, "Name", value, sizeof value, NULL) != 1)
            snprintf(value, sizeof value, "(unnamed)");
        int n = snprintf(out + used, size - used, "%s%s", i ? ", " : "", value);
        used += n > 0 ? (size_t)n : 0;
    }
}

/* Index of the first one-component array, or -1 (-2 on a malformed tag). */
static int vti_first_scalar(const vti_doc *d, ivr_err *err) {
    for (int i = 0; i < d->narrays; i++) {
        long components;
        if (vti_components(&d->arrays[i], &components, err) != 0)
            return -2;
        if (components == 1)
            return i;
    }
    return -1;
}

/* --array NAME, which must exist and have one component. */
static int vti_choose_named(const vti_doc *d, const char *wanted, const vti_array **chosen,
                            ivr_err *err) {
    int index = vti_array_named(d, wanted, err);
    if (index == -2)
        return -1;
    if (index < 0) {
        char names[512];
        vti_array_names(d, names, sizeof names);
        return ivr_fail(err, "--array %s: no such point-data array (there are: %s)", wanted,
                        d->narrays ? names : "none");
    }
    long components;
    if (vti_components(&d->arrays[index], &components, err) != 0)
        return -1;
    if (components != 1)
        return ivr_fail(err, "point-data array %s has %ld components: need one", wanted,
                        components);
    *chosen = &d->arrays[index];
    return 0;
}

/* --array NAME, else the PointData's active Scalars when they have one
 * component, else the first one-component array. */
static int vti_choose(const vti_doc *d, const char *wanted, const vti_array **chosen,
                      ivr_err *err) {
    if (wanted)
        return vti_choose_named(d, wanted, chosen, err);
    char active[VTI_VALUE];
    int found = vti_attr(d->point_data, "Scalars", active, sizeof active, err);
    if (found < 0)
        return -1;
    int index = found ? vti_array_named(d, active, err) : -1;
    long components = 0;
    if (index == -2 || (index >= 0 && vti_components(&d->arrays[index], &components, err) != 0))
        return -1;
    if (index < 0 || components != 1)
        index = vti_first_scalar(d, err);
    if (index == -2)
        return -1;
    if (index < 0)
        return ivr_fail(err, "VTK file has no one-component point-data array (cell data is not "
                             "read)");
    *chosen = &d->arrays[index];
    return 0;
}

static int vti_type(const vti_array *a, cv_type *type, ivr_err *err) {
    static const struct {
        const char *name;
        cv_type type;
    } map[] = {
        {"Int8", CV_INT8},     {"UInt8", CV_UINT8},    {"Int16", CV_INT16}, {"UInt16", CV_UINT16},
        {"Int32", CV_INT32},   {"UInt32", CV_UINT32},  {"Int64", CV_INT64}, {"UInt64", CV_UINT64},
        {"Float32", CV_FLOAT}, {"Float64", CV_DOUBLE},
    };
    char value[VTI_VALUE];
    int found = vti_attr(a->attrs, "type", value, sizeof value, err);
    if (found < 0)
        return -1;
    for (size_t i = 0; found && i < sizeof map / sizeof map[0]; i++) {
        if (strcmp(value, map[i].name) == 0) {
            *type = map[i].type;
            return 0;
        }
    }
    return ivr_fail(err, "unsupported VTK DataArray type \"%s\"", found ? value : "(none)");
}

/* The whole file, NUL-terminated (the tags are text; the NUL stops strtod
 * at the end of a truncated file). */
static int vti_load(const char *path, char **buf, size_t *len, ivr_err *err) {
    FILE *f = fopen(path, "rb");
    if (!f)
        return ivr_fail(err, "cannot open: %s", strerror(errno));
    long long size = cv_bytes_left(f);
    int rc = 0;
    if (size < 0)
        rc = ivr_fail(err, "not a regular file");
    else if (!(*buf = malloc((size_t)size + 1)))
        rc = ivr_fail(err, "out of memory for a %lld-byte file", size);
    else if (cv_read_exact(f, *buf, (size_t)size, err) != 0)
        rc = -1;
    fclose(f);
    if (rc != 0)
        return -1;
    (*buf)[size] = '\0';
    *len = (size_t)size;
    return 0;
}

int cv_read_vti(const char *path, const char *array, cv_volume *vol, ivr_err *err) {
    char *buf = NULL;
    size_t len = 0;
    if (vti_load(path, &buf, &len, err) != 0)
        return -1;
    vti_doc *d = calloc(1, sizeof *d);
    vti_grid g;
    memset(&g, 0, sizeof g);
    const vti_array *chosen = NULL;
    cv_type type = CV_FLOAT;
    int rc = d ? 0 : ivr_fail(err, "out of memory");
    if (rc == 0) {
        d->buf = buf;
        d->len = len;
        rc = vti_walk(d, err);
    }
    if (rc == 0)
        rc = vti_root(d, &g, err);
    if (rc == 0)
        rc = vti_image(d, &g, err);
    if (rc == 0)
        rc = vti_choose(d, array, &chosen, err);
    if (rc == 0)
        rc = vti_type(chosen, &type, err);
    if (rc == 0)
        rc = vti_read_array(d, chosen, &g, type, vol, err);
    free(d);
    free(buf);
    if (rc != 0) {
        cv_volume_free(vol);
        return -1;
    }
    vol->type = type;
    memcpy(vol->spacing, g.spacing, sizeof vol->spacing);
    memcpy(vol->origin, g.origin, sizeof vol->origin);
    return 0;
}
