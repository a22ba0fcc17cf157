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
#include "cv_read.h"

#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <zlib.h>

#include "cv_io.h"

#define VTI_MAX_ARRAYS 64
#define VTI_MAX_DEPTH 32
#define VTI_VALUE 256 /* longest attribute value kept */

typedef struct {
    const char *p;
    size_t n;
} vti_span;

typedef struct {
    vti_span name;
    vti_span attrs; /* between the name and '>' (or "/>") */
    int closing;    /* </name> */
    int empty;      /* <name ... /> */
    size_t start;   /* offset of '<' */
    size_t end;     /* offset just past '>' */
} vti_tag;

typedef struct {
    vti_span attrs;
    vti_span content; /* text before </DataArray> */
    int closed;       /* </DataArray> was seen */
} vti_array;

typedef struct {
    const char *buf; /* the whole file, NUL-terminated */
    size_t len;
    vti_span root, image, piece, point_data; /* attributes of each element */
    int pieces;
    vti_array arrays[VTI_MAX_ARRAYS]; /* in <PointData> */
    int narrays;
    int has_appended;
    vti_span appended_attrs;
    size_t appended_at; /* offset just past the '_' */
} vti_doc;

static int vti_is_space(char c) {
    return c == ' ' || c == '\t' || c == '\r' || c == '\n';
}

static int vti_span_is(vti_span s, const char *word) {
    return s.n == strlen(word) && memcmp(s.p, word, s.n) == 0;
}

/* Offset of `needle` at or after `from`, or len. */
static size_t vti_find(const char *buf, size_t len, size_t from, const char *needle) {
    size_t k = strlen(needle);
    for (size_t i = from; i + k <= len; i++)
        if (memcmp(buf + i, needle, k) == 0)
            return i;
    return len;
}

/* Past comments and <?...?>; refuses the XML this subset leaves out. */
static int vti_skip_markup(const char *buf, size_t len, size_t *pos, int *skipped, ivr_err *err) {
    *skipped = 1;
    const char *close = NULL;
    if (len - *pos >= 4 && memcmp(buf + *pos, "<!--", 4) == 0)
        close = "-->";
    else if (len - *pos >= 2 && memcmp(buf + *pos, "<?", 2) == 0)
        close = "?>";
    else if (len - *pos >= 2 && memcmp(buf + *pos, "<!", 2) == 0)
        return ivr_fail(err, "VTK XML: <! declarations and CDATA are not supported");
    if (!close) {
        *skipped = 0;
        return 0;
    }
    size_t at = vti_find(buf, len, *pos + 2, close);
    if (at == len)
        return ivr_fail(err, "VTK XML: a comment or <? ... ?> is not closed");
    *pos = at + strlen(close);
    return 0;
}

/* The next element tag at or after *pos; returns 1 when there is none. */
static int vti_next_tag(const char *buf, size_t len, size_t *pos, vti_tag *t, ivr_err *err) {
    for (;;) {
        const char *lt = *pos < len ? memchr(buf + *pos, '<', len - *pos) : NULL;
        if (!lt)
            return 1;
        *pos = (size_t)(lt - buf);
        int skipped;
        if (vti_skip_markup(buf, len, pos, &skipped, err) != 0)
            return -1;
        if (!skipped)
            break;
    }
    memset(t, 0, sizeof *t);
    t->start = *pos;
    size_t i = *pos + 1;
    if (i < len && buf[i] == '/') {
        t->closing = 1;
        i++;
    }
    size_t name = i;
    while (i < len && !vti_is_space(buf[i]) && buf[i] != '>' && buf[i] != '/')
        i++;
    t->name = (vti_span){buf + name, i - name};
    if (t->name.n == 0)
        return ivr_fail(err, "VTK XML: a tag without a name at byte %zu", t->start);
    size_t attrs = i;
    char quote = 0;
    while (i < len && (quote || buf[i] != '>')) {
        if (quote && buf[i] == quote)
            quote = 0;
        else if (!quote && (buf[i] == '"' || buf[i] == '\''))
            quote = buf[i];
        i++;
    }
    if (i == len)
        return ivr_fail(err, "VTK XML: tag <%.*s> is not closed",
                        (int)(t->name.n > 40 ? 40 : t->name.n), t->name.p);
    size_t attrs_end = i;
    if (attrs_end > attrs && buf[attrs_end - 1] == '/') {
        t->empty = 1;
        attrs_end--;
    }
    t->attrs = (vti_span){buf + attrs, attrs_end - attrs};
    t->end = i + 1;
    *pos = t->end;
    return 0;
}

/* Up to 40 characters from p (at most n) for a message, on one line. */
static const char *vti_snippet(const char *p, size_t n, char out[48]) {
    size_t k = n < 40 ? n : 40;
    for (size_t i = 0; i < k; i++)
        out[i] = (unsigned char)p[i] < ' ' ? ' ' : p[i];
    out[k] = '\0';
    return out;
}

/* Attribute `key` of a tag into out; 1 found, 0 absent, -1 malformed. */
static int vti_attr(vti_span attrs, const char *key, char *out, size_t size, ivr_err *err) {
    size_t i = 0, n = attrs.n;
    const char *a = attrs.p;
    for (;;) {
        while (i < n && vti_is_space(a[i]))
            i++;
        if (i == n)
            return 0;
        size_t name = i;
        while (i < n && a[i] != '=' && !vti_is_space(a[i]))
            i++;
        size_t name_len = i - name;
        while (i < n && vti_is_space(a[i]))
            i++;
        char near[48];
        if (i == n || a[i] != '=' || name_len == 0)
            return ivr_fail(err, "VTK XML: malformed attribute at \"%s\"",
                            vti_snippet(a + name, n - name, near));
        i++;
        while (i < n && vti_is_space(a[i]))
            i++;
        if (i == n || (a[i] != '"' && a[i] != '\''))
            return ivr_fail(err, "VTK XML: attribute value without quotes at \"%s\"",
                            vti_snippet(a + name, n - name, near));
        char quote = a[i++];
        size_t value = i;
        while (i < n && a[i] != quote)
            i++;
        if (i == n)
            return ivr_fail(err, "VTK XML: unterminated attribute value at \"%s\"",
                            vti_snippet(a + name, n - name, near));
        size_t value_len = i++ - value;
        if (name_len == strlen(key) && memcmp(a + name, key, name_len) == 0) {
            if (value_len >= size)
                return ivr_fail(err, "VTK XML: attribute %s is longer than %zu characters", key,
                                size - 1);
            memcpy(out, a + value, value_len);
            out[value_len] = '\0';
            return 1;
        }
    }
}

/* Elements seen while walking the tags, by their path. */
static int vti_note_open(vti_doc *d, const vti_tag *t, vti_span parent, int depth, ivr_err *err) {
    if (depth == 0) {
        if (!vti_span_is(t->name, "VTKFile"))
            return ivr_fail(err, "not a VTK XML file (root element <%.*s>)",
                            (int)(t->name.n > 40 ? 40 : t->name.n), t->name.p);
        d->root = t->attrs;
    } else if (vti_span_is(t->name, "ImageData") && vti_span_is(parent, "VTKFile")) {
        d->image = t->attrs;
    } else if (vti_span_is(t->name, "Piece") && vti_span_is(parent, "ImageData")) {
        d->piece = t->attrs;
        d->pieces++;
    } else if (vti_span_is(t->name, "PointData") && vti_span_is(parent, "Piece")) {
        d->point_data = t->attrs;
    } else if (vti_span_is(t->name, "DataArray") && vti_span_is(parent, "PointData")) {
        if (d->narrays == VTI_MAX_ARRAYS)
            return ivr_fail(err, "more than %d point-data arrays", VTI_MAX_ARRAYS);
        vti_array *a = &d->arrays[d->narrays++];
        a->attrs = t->attrs;
        a->content = (vti_span){d->buf + t->end, 0};
    }
    return 0;
}

/* Whether the innermost open element is a point-data DataArray. */
static int vti_in_array(const vti_span *stack, int depth) {
    return depth >= 2 && vti_span_is(stack[depth - 1], "DataArray") &&
           vti_span_is(stack[depth - 2], "PointData");
}

/* After <AppendedData ...>: blanks, then the '_' that starts the data. */
static int vti_note_appended(vti_doc *d, const vti_tag *t, ivr_err *err) {
    size_t i = t->end;
    while (i < d->len && vti_is_space(d->buf[i]))
        i++;
    if (i == d->len || d->buf[i] != '_')
        return ivr_fail(err, "VTK XML: <AppendedData> must start with '_'");
    d->has_appended = 1;
    d->appended_attrs = t->attrs;
    d->appended_at = i + 1;
    return 0;
}

/* Walks the tags up to <AppendedData> (or the end). A DataArray's text is
 * what follows its last child (newer VTK writes <InformationKey> children
 * before the values). */
static int vti_walk(vti_doc *d, ivr_err *err) {
    vti_span stack[VTI_MAX_DEPTH];
    int depth = 0;
    size_t pos = 0;
    vti_tag t;
    int rc;
    while ((rc = vti_next_tag(d->buf, d->len, &pos, &t, err)) == 0) {
        if (t.closing) {
            if (depth == 0 || stack[depth - 1].n != t.name.n ||
                memcmp(stack[depth - 1].p, t.name.p, t.name.n) != 0)
                return ivr_fail(err, "VTK XML: </%.*s> closes no open element",
                                (int)(t.name.n > 40 ? 40 : t.name.n), t.name.p);
            if (vti_in_array(stack, depth)) {
                vti_array *a = &d->arrays[d->narrays - 1];
                a->content.n = (size_t)(d->buf + t.start - a->content.p);
                a->closed = 1;
            }
            depth--;
        } else {
            if (depth > 0 && vti_span_is(t.name, "AppendedData"))
                return vti_note_appended(d, &t, err);
            if (vti_note_open(d, &t, depth ? stack[depth - 1] : (vti_span){"", 0}, depth, err) != 0)
                return -1;
            if (!t.empty) {
                if (depth == VTI_MAX_DEPTH)
                    return ivr_fail(err, "VTK XML nests deeper than %d elements", VTI_MAX_DEPTH);
                stack[depth++] = t.name;
            }
        }
        if (vti_in_array(stack, depth))
            d->arrays[d->narrays - 1].content = (vti_span){d->buf + t.end, 0};
    }
    if (rc < 0)
        return -1;
    if (!d->root.p)
        return ivr_fail(err, "not a VTK XML file (no <VTKFile> element)");
    return 0;
}

/* ---- the header's meaning ---- */

typedef struct {
    int big_endian;
    int header_bytes; /* 4 (UInt32) or 8 (UInt64) */
    int zlib;
    int dims[3];
    double origin[3]; /* of voxel (0,0,0): Origin + extent start x Spacing */
    double spacing[3];
} vti_grid;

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

/* ---- choosing the array ---- */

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

/* ---- decoding ---- */

static int vti_base64_digit(unsigned char c) {
    if (c >= 'A' && c <= 'Z')
        return c - 'A';
    if (c >= 'a' && c <= 'z')
        return c - 'a' + 26;
    if (c >= '0' && c <= '9')
        return c - '0' + 52;
    if (c == '+')
        return 62;
    if (c == '/')
        return 63;
    return -1;
}

/* Decodes base64 text up to the first character that is neither base64
 * nor blank. VTK may encode the size header and the data as separate
 * padded runs, so decoding goes on after padding. *out is malloc'd. */
static int vti_base64(const char *text, size_t n, unsigned char **out, size_t *out_len,
                      ivr_err *err) {
    unsigned char *dst = malloc(n / 4 * 3 + 3);
    if (!dst)
        return ivr_fail(err, "out of memory for %zu bytes of base64", n);
    size_t used = 0;
    int group[4], have = 0, pad = 0;
    for (size_t i = 0; i < n; i++) {
        unsigned char c = (unsigned char)text[i];
        if (vti_is_space((char)c))
            continue;
        int v = c == '=' ? 0 : vti_base64_digit(c);
        if (v < 0)
            break;
        if (c == '=')
            pad++;
        else if (pad)
            break; /* a digit after '=' in the same group */
        group[have++] = v;
        if (have < 4)
            continue;
        if (pad > 2) {
            free(dst);
            return ivr_fail(err, "bad base64 data (a group of padding)");
        }
        uint32_t bits = (uint32_t)group[0] << 18 | (uint32_t)group[1] << 12 |
                        (uint32_t)group[2] << 6 | (uint32_t)group[3];
        const unsigned char bytes[3] = {bits >> 16, (bits >> 8) & 0xff, bits & 0xff};
        memcpy(dst + used, bytes, (size_t)(3 - pad));
        used += (size_t)(3 - pad);
        have = pad = 0;
    }
    if (have != 0) {
        free(dst);
        return ivr_fail(err, "base64 data ends in the middle of a group (truncated?)");
    }
    *out = dst;
    *out_len = used;
    return 0;
}

/* One size-header entry (UInt32 or UInt64, the file's byte order). */
static uint64_t vti_header_word(const unsigned char *p, const vti_grid *g) {
    uint64_t v = 0;
    for (int i = 0; i < g->header_bytes; i++) {
        int b = g->big_endian ? i : g->header_bytes - 1 - i;
        v = v << 8 | p[b];
    }
    return v;
}

/* Uncompressed: the byte count, then the bytes. */
static int vti_check_plain(const unsigned char *p, size_t n, const vti_grid *g, size_t want,
                           ivr_err *err) {
    size_t hb = (size_t)g->header_bytes;
    if (n < hb)
        return ivr_fail(err, "VTK array data ends inside its size header (truncated file?)");
    uint64_t size = vti_header_word(p, g);
    if (size != want)
        return ivr_fail(err, "VTK array holds %llu bytes, its extent needs %zu",
                        (unsigned long long)size, want);
    if (n - hb < want)
        return ivr_fail(err, "VTK array data ends after %zu of %zu bytes (truncated file?)", n - hb,
                        want);
    return 0;
}

/* zlib: block count, block size, last block's size (0: a full one), each
 * block's compressed size, then the blocks. */
static int vti_unpack_zlib(const unsigned char *p, size_t n, const vti_grid *g, size_t want,
                           unsigned char *out, ivr_err *err) {
    size_t hb = (size_t)g->header_bytes;
    if (n < 3 * hb)
        return ivr_fail(err, "VTK compressed data ends inside its header (truncated file?)");
    uint64_t blocks = vti_header_word(p, g), block = vti_header_word(p + hb, g),
             last = vti_header_word(p + 2 * hb, g);
    if (blocks == 0 || block == 0 || last > block || blocks > (n - 3 * hb) / hb)
        return ivr_fail(err, "bad VTK compression header (%llu blocks of %llu bytes)",
                        (unsigned long long)blocks, (unsigned long long)block);
    /* The last block is partial when `last` is set: VTK's own writer makes
     * one 32768-byte block of which only `last` bytes are data. */
    uint64_t last_size = last ? last : block;
    if (last_size > want || blocks - 1 > (want - last_size) / block ||
        (blocks - 1) * block + last_size != want)
        return ivr_fail(err,
                        "VTK compressed array holds %llu blocks of %llu bytes (the last of "
                        "%llu), its extent needs %zu bytes",
                        (unsigned long long)blocks, (unsigned long long)block,
                        (unsigned long long)last_size, want);
    const unsigned char *sizes = p + 3 * hb, *src = sizes + blocks * hb;
    size_t left = n - (size_t)(3 + blocks) * hb, done = 0;
    for (uint64_t b = 0; b < blocks; b++) {
        uint64_t csize = vti_header_word(sizes + b * hb, g);
        if (csize > left)
            return ivr_fail(err, "VTK compressed block %llu ends past the data (truncated file?)",
                            (unsigned long long)b);
        uLongf got = (uLongf)(b + 1 == blocks ? last_size : block);
        uLongf expect = got;
        int zrc = uncompress(out + done, &got, src, (uLong)csize);
        if (zrc != Z_OK || got != expect)
            return ivr_fail(err, "VTK compressed block %llu is corrupt (%s)", (unsigned long long)b,
                            zrc == Z_OK ? "short" : zError(zrc));
        src += csize;
        left -= (size_t)csize;
        done += (size_t)expect;
    }
    return 0;
}

/* Binary bytes (the size header and the data) into `want` voxel bytes,
 * allocated once the header promises no more than the bytes can hold. */
static int vti_unpack(const unsigned char *p, size_t n, const vti_grid *g, size_t want,
                      unsigned char **out, ivr_err *err) {
    if (!g->zlib ? vti_check_plain(p, n, g, want, err) != 0 : want / CV_DEFLATE_MAX_RATIO > n)
        return g->zlib ? ivr_fail(err,
                                  "VTK compressed data ends early: %zu bytes cannot inflate "
                                  "to %zu",
                                  n, want)
                       : -1;
    *out = malloc(want);
    if (!*out)
        return ivr_fail(err, "out of memory for %zu bytes of voxels", want);
    if (!g->zlib) {
        memcpy(*out, p + g->header_bytes, want);
        return 0;
    }
    int rc = vti_unpack_zlib(p, n, g, want, *out, err);
    if (rc != 0) {
        free(*out);
        *out = NULL;
    }
    return rc;
}

/* format="ascii": the numbers in the element's text. */
static int vti_ascii(vti_span text, size_t n, float *dst, ivr_err *err) {
    const char *p = text.p, *end = text.p + text.n;
    for (size_t i = 0; i < n; i++) {
        while (p < end && vti_is_space(*p))
            p++;
        char *next;
        double v = p < end ? strtod(p, &next) : 0;
        if (p == end || next == p || next > end)
            return ivr_fail(err, "VTK ASCII data %s after %zu of %zu values",
                            p == end ? "ends" : "has a bad number", i, n);
        dst[i] = (float)v;
        p = next;
    }
    return 0;
}

/* The binary bytes of a base64 or appended array; *owned is what to free. */
static int vti_binary_bytes(const vti_doc *d, const vti_array *a, const char *format,
                            const unsigned char **bytes, size_t *n, unsigned char **owned,
                            ivr_err *err) {
    *owned = NULL;
    if (strcmp(format, "binary") == 0) {
        if (vti_base64(a->content.p, a->content.n, owned, n, err) != 0)
            return -1;
        *bytes = *owned;
        return 0;
    }
    if (!d->has_appended)
        return ivr_fail(err, "VTK array is appended but the file has no <AppendedData>");
    char value[VTI_VALUE];
    long long offset = -1;
    int found = vti_attr(a->attrs, "offset", value, sizeof value, err);
    if (found < 0)
        return -1;
    char *end;
    if (found)
        offset = strtoll(value, &end, 10);
    if (!found || end == value || *end || offset < 0 ||
        (unsigned long long)offset > d->len - d->appended_at)
        return ivr_fail(err,
                        "VTK appended array needs an offset inside the appended data, got "
                        "\"%s\"",
                        found ? value : "(none)");
    const char *at = d->buf + d->appended_at + offset;
    size_t left = d->len - d->appended_at - (size_t)offset;
    found = vti_attr(d->appended_attrs, "encoding", value, sizeof value, err);
    if (found < 0)
        return -1;
    if (found && strcmp(value, "base64") == 0) {
        if (vti_base64(at, left, owned, n, err) != 0)
            return -1;
        *bytes = *owned;
        return 0;
    }
    if (found && strcmp(value, "raw") != 0)
        return ivr_fail(err, "unknown AppendedData encoding \"%s\" (need raw or base64)", value);
    *bytes = (const unsigned char *)at;
    *n = left;
    return 0;
}

static int vti_read_array(const vti_doc *d, const vti_array *a, const vti_grid *g, cv_type type,
                          cv_volume *vol, ivr_err *err) {
    char format[VTI_VALUE];
    int found = vti_attr(a->attrs, "format", format, sizeof format, err);
    if (found < 0)
        return -1;
    if (!found || (strcmp(format, "ascii") != 0 && strcmp(format, "binary") != 0 &&
                   strcmp(format, "appended") != 0))
        return ivr_fail(err, "VTK DataArray format \"%s\": need ascii, binary or appended",
                        found ? format : "(none)");
    if (strcmp(format, "appended") != 0 && !a->closed)
        return ivr_fail(err,
                        "VTK DataArray has no </DataArray> after its values (truncated file?)");
    size_t n = cv_voxel_count(g->dims, 1), size = cv_type_size(type);
    if (cv_voxel_count(g->dims, size) == 0 || cv_voxel_count(g->dims, sizeof(float)) == 0)
        return ivr_fail(err, "VTK extent %dx%dx%d is too large", g->dims[0], g->dims[1],
                        g->dims[2]);
    if (strcmp(format, "ascii") == 0) {
        if (a->content.n < n)
            return ivr_fail(err, "VTK ASCII data of %zu characters is too short for %zu values",
                            a->content.n, n);
        return cv_volume_alloc(vol, g->dims, err) != 0 ? -1
                                                       : vti_ascii(a->content, n, vol->data, err);
    }
    const unsigned char *bytes = NULL;
    size_t len = 0;
    unsigned char *owned = NULL, *voxels = NULL;
    int rc = vti_binary_bytes(d, a, format, &bytes, &len, &owned, err);
    if (rc == 0)
        rc = vti_unpack(bytes, len, g, n * size, &voxels, err);
    if (rc == 0)
        rc = cv_volume_alloc(vol, g->dims, err);
    if (rc == 0)
        cv_decode(voxels, type, g->big_endian, n, vol->data);
    free(voxels);
    free(owned);
    return rc;
}

/* ---- the file ---- */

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
