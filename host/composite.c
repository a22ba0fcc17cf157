/* Ma's binary swap with bounding rectangles (DESIGN.md, Compositing; seed 001
 * slides 16-21). Each stage halves the region a rank is responsible for,
 * alternating the split axis, and swaps the half it gives away with its
 * partner for the half it keeps. Only the part of the given-away half inside
 * the rank's rectangle of non-empty pixels travels, and of each of its rows
 * only the span between the first and the last non-empty pixel: the union of
 * two footprints has empty corners that a rectangle would send. Full
 * run-length coding of the empty pixels inside a span (IceT) is not done: a
 * footprint is convex, so spans hold few of them (1 to 7 % in
 * tools/bench-composite.c), and a pass over every pixel would cost about what
 * it saves. */
#include "composite.h"

#include <limits.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define COMPOSITE_TAG 7100

static composite_rect composite_rect_intersect(composite_rect a, composite_rect b) {
    composite_rect r = {a.x0 > b.x0 ? a.x0 : b.x0, a.y0 > b.y0 ? a.y0 : b.y0,
                        a.x1 < b.x1 ? a.x1 : b.x1, a.y1 < b.y1 ? a.y1 : b.y1};
    return composite_rect_empty(r) ? (composite_rect){0, 0, 0, 0} : r;
}

/* The bounding rectangle of both; an empty operand adds nothing. */
static composite_rect composite_rect_union(composite_rect a, composite_rect b) {
    if (composite_rect_empty(a))
        return composite_rect_empty(b) ? (composite_rect){0, 0, 0, 0} : b;
    if (composite_rect_empty(b))
        return a;
    return (composite_rect){a.x0 < b.x0 ? a.x0 : b.x0, a.y0 < b.y0 ? a.y0 : b.y0,
                            a.x1 > b.x1 ? a.x1 : b.x1, a.y1 > b.y1 ? a.y1 : b.y1};
}

static int composite_rect_inside(composite_rect inner, composite_rect outer) {
    return inner.x0 >= outer.x0 && inner.y0 >= outer.y0 && inner.x1 <= outer.x1 &&
           inner.y1 <= outer.y1;
}

/* Stage 0 cuts the longer side of the image (columns when it is at least as
 * wide as tall), then the stages alternate, as in the paper's §3.7. */
static int composite_split_x(const composite_ctx *ctx, int stage) {
    return ((stage & 1) == 0) == (ctx->width >= ctx->height);
}

/* Stage s cuts region r in two at the middle of its axis; the low half (top
 * or left) has the floor of the length, so an odd length gives the high half
 * one more. The lower group of the pair keeps the low half. */
static void composite_stage_halves(const composite_ctx *ctx, int stage, composite_rect r,
                                   composite_rect *keep, composite_rect *give) {
    composite_rect low = r, high = r;
    if (composite_split_x(ctx, stage))
        low.x1 = high.x0 = r.x0 + (r.x1 - r.x0) / 2;
    else
        low.y1 = high.y0 = r.y0 + (r.y1 - r.y0) / 2;
    const int upper = (ctx->group >> stage) & 1;
    *keep = upper ? high : low;
    *give = upper ? low : high;
}

/* The scratch buffers: the largest message is one of stage 0's halves whole,
 * with a span per row. */
static int composite_alloc(composite_ctx *ctx, ivr_err *err) {
    composite_rect keep, give, full = {0, 0, ctx->width, ctx->height};
    composite_stage_halves(ctx, 0, full, &keep, &give);
    long long a = composite_rect_area(keep), b = composite_rect_area(give);
    long long bytes = COMPOSITE_HEADER_BYTES + (long long)ctx->height * COMPOSITE_SPAN_BYTES +
                      (a > b ? a : b) * COMPOSITE_PIXEL_BYTES;
    if (bytes > INT_MAX)
        return ivr_fail(err, "composite: image %dx%d is too large for one message", ctx->width,
                        ctx->height);
    ctx->capacity = (size_t)bytes;
    ctx->send = malloc(ctx->capacity);
    ctx->recv = malloc(ctx->capacity);
    ctx->spans = malloc((size_t)ctx->height * COMPOSITE_SPAN_BYTES);
    if (!ctx->send || !ctx->recv || !ctx->spans) {
        composite_free(ctx);
        return ivr_fail(err, "composite: out of memory for %zu-byte buffers", (size_t)bytes);
    }
    return 0;
}

int composite_init(composite_ctx *ctx, MPI_Comm comm, int width, int height, ivr_err *err) {
    memset(ctx, 0, sizeof *ctx);
    if (width <= 0 || height <= 0)
        return ivr_fail(err, "composite: image size %dx%d is not positive", width, height);
    int size = 0;
    if (MPI_Comm_size(comm, &size) != MPI_SUCCESS ||
        MPI_Comm_rank(comm, &ctx->group) != MPI_SUCCESS)
        return ivr_fail(err, "composite: cannot query the communicator");
    if (size & (size - 1))
        return ivr_fail(err, "composite: %d groups is not a power of two", size);
    ctx->comm = comm;
    ctx->width = width;
    ctx->height = height;
    ctx->region = (composite_rect){0, 0, width, height};
    while ((1 << ctx->stages) < size) {
        composite_rect give;
        composite_stage_halves(ctx, ctx->stages, ctx->region, &ctx->region, &give);
        ctx->stages++;
    }
    return ctx->stages > 0 ? composite_alloc(ctx, err) : 0;
}

void composite_free(composite_ctx *ctx) {
    free(ctx->send);
    free(ctx->recv);
    free(ctx->spans);
    ctx->send = ctx->recv = NULL;
    ctx->spans = NULL;
    ctx->capacity = 0;
}

/* Writes the header and the pixels of r, row by row (use_bbox = 0); returns
 * the message length in bytes. */
static size_t composite_pack_block(unsigned char *buf, const float *image, int width,
                                   composite_rect r) {
    const int32_t header[4] = {r.x0, r.y0, r.x1, r.y1};
    memcpy(buf, header, sizeof header);
    if (composite_rect_empty(r))
        return COMPOSITE_HEADER_BYTES;
    float *dst = (float *)(buf + COMPOSITE_HEADER_BYTES);
    const size_t row = 4 * (size_t)(r.x1 - r.x0);
    for (int y = r.y0; y < r.y1; y++, dst += row)
        memcpy(dst, image + 4 * ((size_t)y * width + r.x0), row * sizeof *dst);
    return COMPOSITE_HEADER_BYTES + (size_t)composite_rect_area(r) * COMPOSITE_PIXEL_BYTES;
}

static int composite_pixel_empty(const float *p) {
    return p[3] == 0.0f && p[0] == 0.0f && p[1] == 0.0f && p[2] == 0.0f;
}

/* The span [*a, *b) of row y between the first and the last non-empty pixel
 * within [r.x0, r.x1); empty (a == b) if the row is. A dense row costs two
 * reads; only empty pixels at the ends are scanned. */
static void composite_row_span(const float *image, int width, composite_rect r, int y, int32_t *a,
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
static size_t composite_pack_spans(composite_ctx *ctx, const float *image, composite_rect r) {
    int32_t *span = ctx->spans;
    composite_rect t = {r.x1, r.y1, r.x0, r.y0};
    for (int y = r.y0; y < r.y1; y++) {
        int32_t *ab = span + 2 * (y - r.y0);
        composite_row_span(image, ctx->width, r, y, &ab[0], &ab[1]);
        if (ab[0] == ab[1])
            continue;
        t.x0 = ab[0] < t.x0 ? ab[0] : t.x0;
        t.x1 = ab[1] > t.x1 ? ab[1] : t.x1;
        t.y0 = y < t.y0 ? y : t.y0;
        t.y1 = y + 1;
    }
    if (composite_rect_empty(t))
        return composite_pack_block(ctx->send, image, ctx->width, (composite_rect){0, 0, 0, 0});
    const int32_t header[4] = {t.x0, t.y0, t.x1, t.y1};
    const size_t rows = (size_t)(t.y1 - t.y0);
    memcpy(ctx->send, header, sizeof header);
    unsigned char *table = ctx->send + COMPOSITE_HEADER_BYTES;
    unsigned char *dst = table + rows * COMPOSITE_SPAN_BYTES;
    for (int y = t.y0; y < t.y1; y++, table += COMPOSITE_SPAN_BYTES) {
        int32_t *ab = span + 2 * (y - r.y0);
        if (ab[0] == ab[1])
            ab[0] = ab[1] = t.x0; /* an empty row inside t: keep it inside */
        memcpy(table, ab, COMPOSITE_SPAN_BYTES);
        const size_t bytes = (size_t)(ab[1] - ab[0]) * COMPOSITE_PIXEL_BYTES;
        memcpy(dst, image + 4 * ((size_t)y * ctx->width + ab[0]), bytes);
        dst += bytes;
    }
    return (size_t)(dst - ctx->send);
}

/* What a received message holds: its rectangle, the spans of its rows (NULL:
 * every row whole) and its pixels. */
typedef struct {
    composite_rect rect;
    const int32_t *spans;
    const float *pixels;
} composite_block;

/* Reads a received message and checks that it describes pixels inside the
 * half this rank keeps, and exactly as many bytes as arrived. */
static int composite_unpack(const unsigned char *buf, int bytes, int with_spans,
                            composite_rect keep, composite_block *in, ivr_err *err) {
    int32_t header[4] = {0, 0, 0, 0};
    if (bytes < COMPOSITE_HEADER_BYTES)
        return ivr_fail(err, "composite: message of %d bytes has no header", bytes);
    memcpy(header, buf, sizeof header);
    composite_rect r = {header[0], header[1], header[2], header[3]};
    long long expect = COMPOSITE_HEADER_BYTES, pixels = composite_rect_area(r);
    *in = (composite_block){r, NULL, NULL};
    if (!composite_rect_empty(r) && !composite_rect_inside(r, keep))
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
static void composite_blend(float *image, int width, const composite_block *in,
                            int incoming_front) {
    const composite_rect r = in->rect;
    if (composite_rect_empty(r))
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

/* One stage's swap: sends the pixels of `out` to the partner and receives
 * the partner's block for the half this rank keeps. */
static int composite_exchange(composite_ctx *ctx, const float *image, composite_rect out,
                              int use_bbox, composite_rect keep, int stage, composite_block *in,
                              long long *bytes_sent, ivr_err *err) {
    const int partner = ctx->group ^ (1 << stage);
    const size_t len = use_bbox ? composite_pack_spans(ctx, image, out)
                                : composite_pack_block(ctx->send, image, ctx->width, out);
    MPI_Status status;
    int got = 0;
    if (MPI_Sendrecv(ctx->send, (int)len, MPI_BYTE, partner, COMPOSITE_TAG + stage, ctx->recv,
                     (int)ctx->capacity, MPI_BYTE, partner, COMPOSITE_TAG + stage, ctx->comm,
                     &status) != MPI_SUCCESS ||
        MPI_Get_count(&status, MPI_BYTE, &got) != MPI_SUCCESS)
        return ivr_fail(err, "composite: stage %d exchange with group %d failed", stage, partner);
    *bytes_sent += (long long)len;
    return composite_unpack(ctx->recv, got, use_bbox, keep, in, err);
}

int composite_run(composite_ctx *ctx, float *image, composite_rect bounds, const int *front_low,
                  int use_bbox, composite_result *res, ivr_err *err) {
    const double t0 = MPI_Wtime();
    if (ctx->stages > 0 && !front_low)
        return ivr_fail(err, "composite: no front/back order for %d stages", ctx->stages);
    composite_rect region = {0, 0, ctx->width, ctx->height};
    composite_rect filled = use_bbox ? composite_rect_intersect(bounds, region) : region;
    long long bytes = 0;
    for (int s = 0; s < ctx->stages; s++) {
        const int upper = (ctx->group >> s) & 1;
        composite_rect keep, give;
        composite_stage_halves(ctx, s, region, &keep, &give);
        const composite_rect out = use_bbox ? composite_rect_intersect(filled, give) : give;
        composite_block in = {{0, 0, 0, 0}, NULL, NULL};
        if (composite_exchange(ctx, image, out, use_bbox, keep, s, &in, &bytes, err))
            return -1;
        /* The partner is in front when it is lower and the low half is in
         * front, or upper and it is not. */
        composite_blend(image, ctx->width, &in, upper == (front_low[s] != 0));
        filled =
            use_bbox ? composite_rect_union(composite_rect_intersect(filled, keep), in.rect) : keep;
        region = keep;
    }
    res->region = region;
    res->bounds = filled;
    res->bytes_sent = bytes;
    res->seconds = MPI_Wtime() - t0;
    return 0;
}

composite_rect composite_bounds(const float *image, int width, int height) {
    composite_rect r = {width, height, 0, 0};
    for (int y = 0; y < height; y++) {
        int32_t a, b;
        composite_row_span(image, width, (composite_rect){0, y, width, y + 1}, y, &a, &b);
        if (a == b)
            continue;
        r.x0 = a < r.x0 ? a : r.x0;
        r.x1 = b > r.x1 ? b : r.x1;
        r.y0 = y < r.y0 ? y : r.y0;
        r.y1 = y + 1;
    }
    return composite_rect_empty(r) ? (composite_rect){0, 0, 0, 0} : r;
}

void composite_reference(float *out, const float *const *images, const int *order, int count,
                         size_t pixels) {
    memset(out, 0, 4 * pixels * sizeof *out);
    for (int k = 0; k < count; k++)
        composite_row_dst_front(out, images[order[k]], pixels);
}
