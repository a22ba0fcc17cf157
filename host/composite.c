/* Radix-k compositing with bounding rectangles (docs/design.md: Compositing;
 * Peterka et al. 2009), of which Ma's binary swap is the all-2 case. Each
 * round cuts the region a rank is responsible for into k pieces, alternating
 * the split axis, sends each of its k - 1 partners the piece that partner
 * keeps and blends the k - 1 pieces it receives into its own, front to back.
 * Only the part of a given-away piece inside the rank's rectangle of
 * non-empty pixels travels, and of each of its rows only the span between
 * the first and the last non-empty pixel: the union of two footprints has
 * empty corners that a rectangle would send. Full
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

/* What a received message holds: its rectangle, the spans of its rows (NULL:
 * every row whole) and its pixels. */
struct composite_block {
    composite_rect rect;
    const int32_t *spans;
    const float *pixels;
};
typedef struct composite_block composite_block;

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

/* Round 0 cuts the longer side of the image (columns when it is at least as
 * wide as tall), then the rounds alternate, as in the paper's §3.7. */
static int composite_split_x(const composite_ctx *ctx, int round) {
    return ((round & 1) == 0) == (ctx->width >= ctx->height);
}

/* Piece j of k of region r in round `round`: [lo + floor(j * n / k), lo +
 * floor((j + 1) * n / k)) of its n columns or rows. For k = 2 the low half
 * (top or left) has the floor of the length. */
static composite_rect composite_piece(const composite_ctx *ctx, int round, composite_rect r, int k,
                                      int j) {
    if (composite_split_x(ctx, round)) {
        const long long n = r.x1 - r.x0;
        r.x1 = r.x0 + (int)((j + 1) * n / k);
        r.x0 = r.x0 + (int)(j * n / k);
    } else {
        const long long n = r.y1 - r.y0;
        r.y1 = r.y0 + (int)((j + 1) * n / k);
        r.y0 = r.y0 + (int)(j * n / k);
    }
    return r;
}

/* Each round's message slot: the largest piece of the round's region whole,
 * with a span per row. Also the largest piece this rank keeps in a round
 * of radix > 2 (what it sets aside while blending). */
static long long composite_size_slots(composite_ctx *ctx, long long *kept) {
    composite_rect region = {0, 0, ctx->width, ctx->height};
    long long most = 0;
    *kept = 0;
    for (int s = 0; s < ctx->rounds; s++) {
        long long piece = 0;
        for (int j = 0; j < ctx->radix[s]; j++) {
            long long area = composite_rect_area(composite_piece(ctx, s, region, ctx->radix[s], j));
            piece = area > piece ? area : piece;
        }
        ctx->slot_bytes[s] = COMPOSITE_HEADER_BYTES +
                             (long long)ctx->height * COMPOSITE_SPAN_BYTES +
                             piece * COMPOSITE_PIXEL_BYTES;
        most = ctx->slot_bytes[s] > most ? ctx->slot_bytes[s] : most;
        region = composite_piece(ctx, s, region, ctx->radix[s], ctx->digit[s]);
        if (ctx->radix[s] > 2 && composite_rect_area(region) > *kept)
            *kept = composite_rect_area(region);
    }
    return most;
}

/* The scratch buffers: radix - 1 message slots of the round's size for the
 * largest round (regions shrink, so this stays about one image), and the
 * requests of the round with the most partners. */
static int composite_alloc(composite_ctx *ctx, ivr_err *err) {
    long long kept = 0;
    if (composite_size_slots(ctx, &kept) > INT_MAX)
        return ivr_fail(err, "composite: image %dx%d is too large for one message", ctx->width,
                        ctx->height);
    long long bytes = 0;
    int most = 2;
    for (int s = 0; s < ctx->rounds; s++) {
        const long long round = (ctx->radix[s] - 1) * ctx->slot_bytes[s];
        bytes = round > bytes ? round : bytes;
        most = ctx->radix[s] > most ? ctx->radix[s] : most;
    }
    ctx->slots = most - 1;
    ctx->capacity = (size_t)bytes;
    ctx->send = malloc(ctx->capacity);
    ctx->recv = malloc(ctx->capacity);
    ctx->spans = malloc((size_t)ctx->height * COMPOSITE_SPAN_BYTES);
    ctx->requests = malloc(2 * (size_t)ctx->slots * sizeof *ctx->requests);
    ctx->statuses = malloc(2 * (size_t)ctx->slots * sizeof *ctx->statuses);
    ctx->blocks = malloc((size_t)ctx->slots * sizeof *ctx->blocks);
    ctx->self = malloc((size_t)kept * COMPOSITE_PIXEL_BYTES + 1);
    if (!ctx->send || !ctx->recv || !ctx->spans || !ctx->requests || !ctx->statuses ||
        !ctx->blocks || !ctx->self) {
        composite_free(ctx);
        return ivr_fail(err, "composite: out of memory for two %lld-byte message buffers", bytes);
    }
    return 0;
}

/* Checks the radices against the number of groups and records the digits. */
static int composite_set_rounds(composite_ctx *ctx, int size, const int *radix, int rounds,
                                ivr_err *err) {
    if (rounds < 0 || rounds > COMPOSITE_MAX_ROUNDS || (rounds > 0 && !radix))
        return ivr_fail(err, "composite: %d rounds is not in [0, %d]", rounds,
                        COMPOSITE_MAX_ROUNDS);
    long long product = 1;
    for (int s = 0; s < rounds; s++) {
        if (radix[s] < 2)
            return ivr_fail(err, "composite: round %d has radix %d", s, radix[s]);
        ctx->radix[s] = radix[s];
        ctx->place[s] = (int)product;
        ctx->digit[s] = (int)(ctx->group / product % radix[s]);
        product *= radix[s];
        if (product > size)
            break;
    }
    if (product != size)
        return ivr_fail(err, "composite: the rounds' radices multiply to %lld, not the %d groups",
                        product, size);
    ctx->rounds = rounds;
    return 0;
}

int composite_init(composite_ctx *ctx, MPI_Comm comm, int width, int height, const int *radix,
                   int rounds, ivr_err *err) {
    memset(ctx, 0, sizeof *ctx);
    if (width <= 0 || height <= 0)
        return ivr_fail(err, "composite: image size %dx%d is not positive", width, height);
    int size = 0;
    if (MPI_Comm_size(comm, &size) != MPI_SUCCESS ||
        MPI_Comm_rank(comm, &ctx->group) != MPI_SUCCESS)
        return ivr_fail(err, "composite: cannot query the communicator");
    if (composite_set_rounds(ctx, size, radix, rounds, err))
        return -1;
    ctx->comm = comm;
    ctx->width = width;
    ctx->height = height;
    ctx->region = (composite_rect){0, 0, width, height};
    for (int s = 0; s < ctx->rounds; s++)
        ctx->region = composite_piece(ctx, s, ctx->region, ctx->radix[s], ctx->digit[s]);
    return ctx->rounds > 0 ? composite_alloc(ctx, err) : 0;
}

void composite_free(composite_ctx *ctx) {
    free(ctx->send);
    free(ctx->recv);
    free(ctx->spans);
    free(ctx->self);
    free(ctx->requests);
    free(ctx->statuses);
    free(ctx->blocks);
    ctx->statuses = NULL;
    ctx->blocks = NULL;
    ctx->send = ctx->recv = NULL;
    ctx->spans = NULL;
    ctx->self = NULL;
    ctx->requests = NULL;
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
static size_t composite_pack_spans(composite_ctx *ctx, unsigned char *buf, const float *image,
                                   composite_rect r) {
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
        return composite_pack_block(buf, image, ctx->width, (composite_rect){0, 0, 0, 0});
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
        memcpy(dst, image + 4 * ((size_t)y * ctx->width + ab[0]), bytes);
        dst += bytes;
    }
    return (size_t)(dst - buf);
}

/* Reads a received message and checks that it describes pixels inside the
 * piece this rank keeps, and exactly as many bytes as arrived. */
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

/* The partner that holds piece j in round s. */
static int composite_partner(const composite_ctx *ctx, int s, int j) {
    return ctx->group + (j - ctx->digit[s]) * ctx->place[s];
}

/* The message slot of the partner with digit j (j != own digit). */
static int composite_slot(const composite_ctx *ctx, int s, int j) {
    return j < ctx->digit[s] ? j : j - 1;
}

/* One round's exchange: sends every partner the pixels of `filled` in the
 * piece it keeps, and receives each partner's block for the piece `keep`
 * this rank keeps, in[slot]. */
static int composite_exchange(composite_ctx *ctx, const float *image, int s, composite_rect region,
                              composite_rect filled, int use_bbox, composite_rect keep,
                              composite_block *in, long long *bytes_sent, ivr_err *err) {
    const int k = ctx->radix[s];
    MPI_Request *req = ctx->requests;
    for (int j = 0; j < k; j++) {
        if (j == ctx->digit[s])
            continue;
        const int slot = composite_slot(ctx, s, j), partner = composite_partner(ctx, s, j);
        MPI_Irecv(ctx->recv + slot * ctx->slot_bytes[s], (int)ctx->slot_bytes[s], MPI_BYTE, partner,
                  COMPOSITE_TAG + s, ctx->comm, &req[slot]);
    }
    for (int t = 1; t < k; t++) { /* the next digits first: partners' sends interleave */
        const int j = (ctx->digit[s] + t) % k, slot = composite_slot(ctx, s, j);
        const composite_rect give = composite_piece(ctx, s, region, k, j);
        const composite_rect out = use_bbox ? composite_rect_intersect(filled, give) : give;
        unsigned char *buf = ctx->send + slot * ctx->slot_bytes[s];
        const size_t len = use_bbox ? composite_pack_spans(ctx, buf, image, out)
                                    : composite_pack_block(buf, image, ctx->width, out);
        MPI_Isend(buf, (int)len, MPI_BYTE, composite_partner(ctx, s, j), COMPOSITE_TAG + s,
                  ctx->comm, &req[k - 1 + slot]);
        *bytes_sent += (long long)len;
    }
    MPI_Status *st = ctx->statuses;
    if (MPI_Waitall(2 * (k - 1), req, st) != MPI_SUCCESS)
        return ivr_fail(err, "composite: round %d exchange among %d groups failed", s, k);
    for (int slot = 0; slot < k - 1; slot++) {
        int got = 0;
        if (MPI_Get_count(&st[slot], MPI_BYTE, &got) != MPI_SUCCESS)
            return ivr_fail(err, "composite: round %d exchange among %d groups failed", s, k);
        if (composite_unpack(ctx->recv + slot * ctx->slot_bytes[s], got, use_bbox, keep, &in[slot],
                             err))
            return -1;
    }
    return 0;
}
/* Copies the pixels of r (packed rows) to dst and clears them in image. */
static void composite_take(float *image, int width, composite_rect r, float *dst) {
    if (composite_rect_empty(r))
        return;
    const size_t row = 4 * (size_t)(r.x1 - r.x0);
    for (int y = r.y0; y < r.y1; y++, dst += row) {
        float *src = image + 4 * ((size_t)y * width + r.x0);
        memcpy(dst, src, row * sizeof *dst);
        memset(src, 0, row * sizeof *src);
    }
}

/* Where piece j comes in the front-to-back order that starts at `front`
 * (the inverse of layout_view_slab). */
static int composite_position(int front, int j) {
    return j <= front ? front - j : j;
}

/* Blends the round's pieces into the kept one. Two pieces: one `over` in
 * place. More: this rank's own pixels are set aside and every piece, its own
 * included, is blended behind the accumulated front in view order, so each
 * pixel is acc = 0, acc = acc + (1 - acc.a) * p front to back. */
static void composite_blend_round(composite_ctx *ctx, float *image, int s, composite_rect mine,
                                  const composite_block *in, int front) {
    const int k = ctx->radix[s], digit = ctx->digit[s];
    if (k == 2) {
        composite_blend(image, ctx->width, &in[0],
                        composite_position(front, 1 - digit) < composite_position(front, digit));
        return;
    }
    composite_take(image, ctx->width, mine, ctx->self);
    const composite_block own = {mine, NULL, ctx->self};
    for (int pos = 0; pos < k; pos++) {
        const int j = pos <= front ? front - pos : pos;
        composite_blend(image, ctx->width, j == digit ? &own : &in[composite_slot(ctx, s, j)], 0);
    }
}

int composite_run(composite_ctx *ctx, float *image, composite_rect bounds, const int *front,
                  int use_bbox, composite_result *res, ivr_err *err) {
    const double t0 = MPI_Wtime();
    if (ctx->rounds > 0 && !front)
        return ivr_fail(err, "composite: no front-to-back order for %d rounds", ctx->rounds);
    composite_rect region = {0, 0, ctx->width, ctx->height};
    composite_rect filled = use_bbox ? composite_rect_intersect(bounds, region) : region;
    long long bytes = 0;
    composite_block *in = ctx->blocks;
    for (int s = 0; s < ctx->rounds; s++) {
        const int k = ctx->radix[s];
        if (front[s] < 0 || front[s] >= k)
            return ivr_fail(err, "composite: round %d front %d is not in [0, %d)", s, front[s], k);
        const composite_rect keep = composite_piece(ctx, s, region, k, ctx->digit[s]);
        if (composite_exchange(ctx, image, s, region, filled, use_bbox, keep, in, &bytes, err))
            return -1;
        composite_rect mine = composite_rect_intersect(filled, keep);
        composite_blend_round(ctx, image, s, mine, in, front[s]);
        for (int slot = 0; slot < k - 1; slot++)
            mine = composite_rect_union(mine, in[slot].rect);
        filled = use_bbox ? mine : keep;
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
