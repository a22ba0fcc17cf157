/* The image layer of compositing (docs/design.md: Compositing), apart from
 * the schedules of composite.c: bounding rectangles, the span messages of
 * composite.h (pack, unpack and their checks) and the blending of a
 * received block into an image. Pure: no MPI. */
#include "composite_image.h"

#include <stdint.h>
#include <string.h>

/* Writes the header and the pixels of r, row by row (use_bbox = 0); returns
 * the message length in bytes. */
size_t composite_pack_block(unsigned char *buf, const float *image, int width, ivr_rect r) {
    const int32_t header[4] = {r.x0, r.y0, r.x1, r.y1};
    memcpy(buf, header, sizeof header);
    if (ivr_rect_empty(r))
        return COMPOSITE_HEADER_BYTES;
    float *dst = (float *)(buf + COMPOSITE_HEADER_BYTES);
    const size_t row = 4 * (size_t)(r.x1 - r.x0);
    for (int y = r.y0; y < r.y1; y++, dst += row)
        memcpy(dst, image + 4 * ((size_t)y * width + r.x0), row * sizeof *dst);
    return COMPOSITE_HEADER_BYTES + (size_t)ivr_rect_area(r) * COMPOSITE_PIXEL_BYTES;
}

static int composite_pixel_empty(const float *p) {
    return p[3] == 0.0f && p[0] == 0.0f && p[1] == 0.0f && p[2] == 0.0f;
}

/* The span [*a, *b) of row y between the first and the last non-empty pixel
 * within [r.x0, r.x1); empty (a == b) if the row is. A dense row costs two
 * reads; only empty pixels at the ends are scanned. */
static void composite_row_span(const float *image, int width, ivr_rect r, int y, int32_t *a,
                               int32_t *b) {
    const float *row = image + 4 * (size_t)y * width;
    int x0 = r.x0, x1 = r.x1;
    while (x0 < x1 && composite_pixel_empty(row + 4 * x0))
        x0++;
    while (x1 > x0 && composite_pixel_empty(row + 4 * (x1 - 1)))
        x1--;
    *a = x0;
    *b = x0 < x1 ? x1 : x0;
}

/* Writes a span message (use_bbox = 1) for the pixels of r: the header holds
 * the tight rectangle t of the non-empty pixels, then one span per row of t,
 * then the spans' pixels row by row. Returns the message length in bytes. */
size_t composite_pack_spans(int32_t *span, int width, unsigned char *buf, const float *image,
                            ivr_rect r) {
    ivr_rect t = {r.x1, r.y1, r.x0, r.y0};
    for (int y = r.y0; y < r.y1; y++) {
        int32_t *ab = span + 2 * (y - r.y0);
        composite_row_span(image, width, r, y, &ab[0], &ab[1]);
        if (ab[0] == ab[1])
            continue;
        t.x0 = ab[0] < t.x0 ? ab[0] : t.x0;
        t.x1 = ab[1] > t.x1 ? ab[1] : t.x1;
        t.y0 = y < t.y0 ? y : t.y0;
        t.y1 = y + 1;
    }
    if (ivr_rect_empty(t))
        return composite_pack_block(buf, image, width, (ivr_rect){0, 0, 0, 0});
    const int32_t header[4] = {t.x0, t.y0, t.x1, t.y1};
    const size_t rows = (size_t)(t.y1 - t.y0);
    memcpy(buf, header, sizeof header);
    unsigned char *table = buf + COMPOSITE_HEADER_BYTES;
    unsigned char *dst = table + rows * COMPOSITE_SPAN_BYTES;
    for (int y = t.y0; y < t.y1; y++, table += COMPOSITE_SPAN_BYTES) {
        int32_t *ab = span + 2 * (y - r.y0);
        if (ab[0] == ab[1])
            ab[0] = ab[1] = t.x0; /* an empty row inside t: keep it inside */
        memcpy(table, ab, COMPOSITE_SPAN_BYTES);
        const size_t bytes = (size_t)(ab[1] - ab[0]) * COMPOSITE_PIXEL_BYTES;
        memcpy(dst, image + 4 * ((size_t)y * width + ab[0]), bytes);
        dst += bytes;
    }
    return (size_t)(dst - buf);
}

/* Reads a received message and checks that it describes pixels inside the
 * piece this rank keeps, and exactly as many bytes as arrived. */
int composite_unpack(const unsigned char *buf, int bytes, int with_spans, ivr_rect keep,
                     composite_block *in, ivr_err *err) {
    int32_t header[4] = {0, 0, 0, 0};
    if (bytes < COMPOSITE_HEADER_BYTES)
        return ivr_fail(err, "composite: message of %d bytes has no header", bytes);
    memcpy(header, buf, sizeof header);
    ivr_rect r = {header[0], header[1], header[2], header[3]};
    long long expect = COMPOSITE_HEADER_BYTES, pixels = ivr_rect_area(r);
    *in = (composite_block){r, NULL, NULL};
    if (!ivr_rect_empty(r) && !ivr_rect_inside(r, keep))
        pixels = -1;
    else if (with_spans && pixels > 0) {
        const long long rows = r.y1 - r.y0;
        expect += rows * COMPOSITE_SPAN_BYTES;
        in->spans = bytes >= expect ? (const int32_t *)(buf + COMPOSITE_HEADER_BYTES) : NULL;
        pixels = in->spans ? 0 : -1;
        for (long long i = 0; in->spans && i < rows && pixels >= 0; i++) {
            const int32_t a = in->spans[2 * i], b = in->spans[2 * i + 1];
            pixels = a >= r.x0 && a <= b && b <= r.x1 ? pixels + (b - a) : -1;
        }
    }
    expect += pixels * COMPOSITE_PIXEL_BYTES;
    if (pixels < 0 || bytes != expect)
        return ivr_fail(err, "composite: message [%d,%d)x[%d,%d) of %d bytes does not fit", r.x0,
                        r.x1, r.y0, r.y1, bytes);
    in->pixels = (const float *)(buf + expect - pixels * COMPOSITE_PIXEL_BYTES);
    return 0;
}

/* The incoming pixels are in front: dst = src over dst. */
static void composite_row_src_front(float *restrict dst, const float *restrict src, size_t n) {
    for (size_t i = 0; i < 4 * n; i += 4) {
        const float t = 1.0f - src[i + 3];
        for (int c = 0; c < 4; c++)
            dst[i + c] = src[i + c] + t * dst[i + c];
    }
}

/* The pixels already here are in front: dst = dst over src. The pixel is read
 * whole before it is written, which lets the compiler keep it in one vector. */
static void composite_row_dst_front(float *restrict dst, const float *restrict src, size_t n) {
    for (size_t i = 0; i < 4 * n; i += 4) {
        float f[4];
        for (int c = 0; c < 4; c++)
            f[c] = dst[i + c];
        const float t = 1.0f - f[3];
        for (int c = 0; c < 4; c++)
            dst[i + c] = f[c] + t * src[i + c];
    }
}

/* Composites a received block into the image, span by span. */
void composite_blend(float *image, int width, const composite_block *in, int incoming_front) {
    const ivr_rect r = in->rect;
    if (ivr_rect_empty(r))
        return;
    const float *src = in->pixels;
    for (int y = r.y0; y < r.y1; y++) {
        const int32_t *ab = in->spans ? in->spans + 2 * (y - r.y0) : NULL;
        const int x0 = ab ? ab[0] : r.x0, x1 = ab ? ab[1] : r.x1;
        const size_t n = (size_t)(x1 - x0);
        float *dst = image + 4 * ((size_t)y * width + x0);
        if (incoming_front)
            composite_row_src_front(dst, src, n);
        else
            composite_row_dst_front(dst, src, n);
        src += 4 * n;
    }
}

/* Copies the pixels of r (packed rows) to dst and clears them in image. */
void composite_take(float *image, int width, ivr_rect r, float *dst) {
    if (ivr_rect_empty(r))
        return;
    const size_t row = 4 * (size_t)(r.x1 - r.x0);
    for (int y = r.y0; y < r.y1; y++, dst += row) {
        float *src = image + 4 * ((size_t)y * width + r.x0);
        memcpy(dst, src, row * sizeof *dst);
        memset(src, 0, row * sizeof *src);
    }
}

ivr_rect composite_bounds(const float *image, int width, int height) {
    ivr_rect r = {width, height, 0, 0};
    for (int y = 0; y < height; y++) {
        int32_t a, b;
        composite_row_span(image, width, (ivr_rect){0, y, width, y + 1}, y, &a, &b);
        if (a == b)
            continue;
        r.x0 = a < r.x0 ? a : r.x0;
        r.x1 = b > r.x1 ? b : r.x1;
        r.y0 = y < r.y0 ? y : r.y0;
        r.y1 = y + 1;
    }
    return ivr_rect_empty(r) ? (ivr_rect){0, 0, 0, 0} : r;
}

void composite_reference(float *out, const float *const *images, const int *order, int count,
                         size_t pixels) {
    memset(out, 0, 4 * pixels * sizeof *out);
    for (int k = 0; k < count; k++)
        composite_row_dst_front(out, images[order[k]], pixels);
}
