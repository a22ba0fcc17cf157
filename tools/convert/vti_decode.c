/* The .vti arrays' bytes (vti_internal.h): ascii numbers, base64, the
 * size header and zlib blocks (the last one may be partial). */
#include "vti_internal.h"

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

int vti_read_array(const vti_doc *d, const vti_array *a, const vti_grid *g, cv_type type,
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
