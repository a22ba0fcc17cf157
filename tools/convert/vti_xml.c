/* The .vti tags (vti_internal.h): a small tokenizer for the subset VTK
 * writes (no DTDs, CDATA or entities in values) that stops where the
 * appended data begins, and the walk that notes the elements read_vti.c
 * needs. */
#include "vti_internal.h"

int vti_is_space(char c) {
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
int vti_attr(vti_span attrs, const char *key, char *out, size_t size, ivr_err *err) {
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
int vti_walk(vti_doc *d, ivr_err *err) {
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
