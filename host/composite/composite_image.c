/* The image layer of compositing (docs/design.md: Compositing), apart from
 * the schedules of composite.c and the transports of composite_transport.c: bounding rectangles,
 * the messages of composite.h (pack, unpack and their checks) and the blending of received messages
 * into an image. Pure: no MPI.
 *
 * Sparse pieces travel run-length encoded, as IceT's sparse images do: only
 * active pixels, in runs over the piece's tight rectangle in row-major
 * order, so a run may continue from the end of one row into the start of
 * the next and a dense rectangle is one run. Unlike IceT, the partial image
 * the rank blends into stays the dense image the renderer wrote: its own
 * pixels never move, and only the received runs are blended into it, so an
 * own pixel no partner covers costs nothing in a round. The table of runs
 * follows the pixels, so that packing writes each active pixel once, in the
 * same pass that finds the runs. A block read in place from a partner's
 * image (composite_transport.c, one node) has its runs found as its rows are read,
 * and tallied as the message it stands for. */
#include "composite/composite_image.h"

#include <stdint.h>
#include <string.h>

#if defined(__SSE2__) && !defined(IVR_NO_SIMD)
#include <emmintrin.h>
#define COMPOSITE_SSE 1
#endif

static void composite_put_header(unsigned char *buf, ivr_rect r) {
    const int32_t header[4] = {r.x0, r.y0, r.x1, r.y1};
    memcpy(buf, header, sizeof header);
}

/* Writes the header and the pixels of r, row by row; returns the message
 * length in bytes. */
size_t composite_pack_block(unsigned char *buf, const float *image, int width, ivr_rect r) {
    if (ivr_rect_empty(r))
        r = (ivr_rect){0, 0, 0, 0};
    composite_put_header(buf, r);
    float *dst = (float *)(buf + COMPOSITE_HEADER_BYTES);
    const size_t row = 4 * (size_t)(r.x1 - r.x0);
    for (int y = r.y0; y < r.y1; y++, dst += row)
        memcpy(dst, image + 4 * ((size_t)y * width + r.x0), row * sizeof *dst);
    return COMPOSITE_HEADER_BYTES + (size_t)ivr_rect_area(r) * COMPOSITE_PIXEL_BYTES;
}

/* Whether a pixel has a non-zero channel; NaN counts as non-zero, -0 as
 * zero, as the scalar comparisons would have it. */
static inline int composite_active(const float *p) {
#ifdef COMPOSITE_SSE
    return _mm_movemask_ps(_mm_cmpneq_ps(_mm_loadu_ps(p), _mm_setzero_ps())) != 0;
#else
    return p[0] != 0.0f || p[1] != 0.0f || p[2] != 0.0f || p[3] != 0.0f;
#endif
}

/* One row of r: appends its runs to scan (row, x0, x1) and their pixels to
 * *out; returns the number of runs. */
static size_t composite_scan_row(const float *row, int y, int x0, int x1, int32_t *runs,
                                 float **out) {
    size_t n = 0;
    int x = x0;
    while (x < x1) {
        while (x < x1 && !composite_active(row + 4 * (size_t)x))
            x++;
        if (x == x1)
            break;
        const int a = x;
        while (x < x1 && composite_active(row + 4 * (size_t)x))
            x++;
        runs[3 * n] = y;
        runs[3 * n + 1] = a;
        runs[3 * n + 2] = x;
        n++;
        const size_t count = 4 * (size_t)(x - a);
        memcpy(*out, row + 4 * (size_t)a, count * sizeof **out);
        *out += count;
    }
    return n;
}

/* The scanned runs as runs over t's row-major order, a run that ends a row
 * of t joined to one that starts the next; writes them to out (start,
 * length pairs) when it is non-NULL. Returns their number. */
static size_t composite_linear_runs(const int32_t *scan, size_t n, ivr_rect t, unsigned char *out) {
    const long long w = t.x1 - t.x0;
    long long end = -1;
    size_t count = 0;
    int32_t pair[2] = {0, 0};
    for (size_t i = 0; i < n; i++) {
        const long long start = (scan[3 * i] - t.y0) * w + (scan[3 * i + 1] - t.x0);
        const int32_t len = scan[3 * i + 2] - scan[3 * i + 1];
        if (start == end) {
            pair[1] += len;
        } else {
            if (out && count > 0)
                memcpy(out + 8 * (count - 1), pair, sizeof pair);
            pair[0] = (int32_t)start;
            pair[1] = len;
            count++;
        }
        end = start + len;
    }
    if (out && count > 0)
        memcpy(out + 8 * (count - 1), pair, sizeof pair);
    return count;
}

size_t composite_pack_runs(composite_scan *scan, unsigned char *buf, const float *image, int width,
                           ivr_rect r) {
    if (ivr_rect_empty(r))
        return composite_pack_block(buf, image, width, r);
    float *out = (float *)(buf + COMPOSITE_HEADER_BYTES);
    ivr_rect t = {r.x1, r.y1, r.x0, r.y0};
    size_t n = 0;
    for (int y = r.y0; y < r.y1; y++) {
        const size_t got = composite_scan_row(image + 4 * (size_t)y * width, y, r.x0, r.x1,
                                              scan->runs + 3 * n, &out);
        if (got == 0)
            continue;
        const int32_t *first = scan->runs + 3 * n, *last = first + 3 * (got - 1);
        t.x0 = first[1] < t.x0 ? first[1] : t.x0;
        t.x1 = last[2] > t.x1 ? last[2] : t.x1;
        t.y0 = y < t.y0 ? y : t.y0;
        t.y1 = y + 1;
        n += got;
    }
    if (n == 0)
        return composite_pack_block(buf, image, width, (ivr_rect){0, 0, 0, 0});
    const size_t active = (size_t)(out - (float *)(buf + COMPOSITE_HEADER_BYTES)) / 4;
    const size_t inactive = (size_t)ivr_rect_area(t) - active;
    const size_t runs = composite_linear_runs(scan->runs, n, t, NULL);
    /* The whole rectangle when it is no longer than the runs (at most one
     * empty pixel in it); then the length alone tells the receiver. */
    if (COMPOSITE_PIXEL_BYTES * inactive <= COMPOSITE_RUN_BYTES * runs + COMPOSITE_COUNT_BYTES) {
        if (inactive > 0)
            return composite_pack_block(buf, image, width, t);
        composite_put_header(buf, t);
        return COMPOSITE_HEADER_BYTES + COMPOSITE_PIXEL_BYTES * active;
    }
    composite_put_header(buf, t);
    unsigned char *table = (unsigned char *)out;
    composite_linear_runs(scan->runs, n, t, table);
    const int32_t count = (int32_t)runs;
    memcpy(table + COMPOSITE_RUN_BYTES * runs, &count, sizeof count);
    return (size_t)(table - buf) + COMPOSITE_RUN_BYTES * runs + COMPOSITE_COUNT_BYTES;
}

/* Checks a run table: increasing, disjoint, non-empty runs inside `area`
 * pixels; returns their pixels, or -1. */
static long long composite_check_runs(const int32_t *runs, long long nruns, long long area) {
    long long end = 0, pixels = 0;
    for (long long i = 0; i < nruns; i++) {
        const long long start = runs[2 * i], len = runs[2 * i + 1];
        if (start < end || len < 1 || start + len > area)
            return -1;
        end = start + len;
        pixels += len;
    }
    return pixels;
}

/* A run-length message: the table and count that end it must describe
 * exactly the bytes between the header and the table. */
static int composite_unpack_runs(const unsigned char *buf, long long bytes, long long area,
                                 composite_block *in) {
    int32_t count = 0;
    if (bytes < COMPOSITE_HEADER_BYTES + COMPOSITE_COUNT_BYTES)
        return -1;
    memcpy(&count, buf + bytes - COMPOSITE_COUNT_BYTES, sizeof count);
    const long long table = bytes - COMPOSITE_COUNT_BYTES - (long long)count * COMPOSITE_RUN_BYTES;
    if (count < 1 || table < COMPOSITE_HEADER_BYTES ||
        (table - COMPOSITE_HEADER_BYTES) % COMPOSITE_PIXEL_BYTES != 0)
        return -1;
    in->runs = (const int32_t *)(buf + table);
    in->nruns = count;
    const long long pixels = composite_check_runs(in->runs, count, area);
    return pixels >= 0 && COMPOSITE_HEADER_BYTES + pixels * COMPOSITE_PIXEL_BYTES == table ? 0 : -1;
}

int composite_unpack(const unsigned char *buf, int bytes, ivr_rect keep, composite_block *in,
                     ivr_err *err) {
    int32_t header[4] = {0, 0, 0, 0};
    if (bytes < COMPOSITE_HEADER_BYTES)
        return ivr_fail(err, "composite: message of %d bytes has no header", bytes);
    memcpy(header, buf, sizeof header);
    const ivr_rect r = {header[0], header[1], header[2], header[3]};
    const long long area = ivr_rect_area(r);
    *in = (composite_block){r, NULL, 0, (const float *)(buf + COMPOSITE_HEADER_BYTES), 0, NULL};
    int ok = ivr_rect_empty(r) || ivr_rect_inside(r, keep);
    if (ok && bytes != COMPOSITE_HEADER_BYTES + area * COMPOSITE_PIXEL_BYTES)
        ok = area > 0 && composite_unpack_runs(buf, bytes, area, in) == 0;
    if (!ok)
        return ivr_fail(err, "composite: message [%d,%d)x[%d,%d) of %d bytes does not fit", r.x0,
                        r.x1, r.y0, r.y1, bytes);
    if (ivr_rect_empty(r))
        in->rect = (ivr_rect){0, 0, 0, 0};
    return 0;
}

/* The incoming pixels are in front: dst = src over dst. */
static void composite_row_src_front(float *restrict dst, const float *restrict src, size_t n) {
#ifdef COMPOSITE_SSE
    const __m128 one = _mm_set1_ps(1.0f);
    for (size_t i = 0; i < 4 * n; i += 4) {
        const __m128 s = _mm_loadu_ps(src + i);
        const __m128 t = _mm_sub_ps(one, _mm_shuffle_ps(s, s, _MM_SHUFFLE(3, 3, 3, 3)));
        _mm_storeu_ps(dst + i, _mm_add_ps(s, _mm_mul_ps(t, _mm_loadu_ps(dst + i))));
    }
#else
    for (size_t i = 0; i < 4 * n; i += 4) {
        const float t = 1.0f - src[i + 3];
        for (int c = 0; c < 4; c++)
            dst[i + c] = src[i + c] + t * dst[i + c];
    }
#endif
}

/* The pixels already here are in front: dst = dst over src. */
static void composite_row_dst_front(float *restrict dst, const float *restrict src, size_t n) {
#ifdef COMPOSITE_SSE
    const __m128 one = _mm_set1_ps(1.0f);
    for (size_t i = 0; i < 4 * n; i += 4) {
        const __m128 d = _mm_loadu_ps(dst + i);
        const __m128 t = _mm_sub_ps(one, _mm_shuffle_ps(d, d, _MM_SHUFFLE(3, 3, 3, 3)));
        _mm_storeu_ps(dst + i, _mm_add_ps(d, _mm_mul_ps(t, _mm_loadu_ps(src + i))));
    }
#else
    for (size_t i = 0; i < 4 * n; i += 4) {
        float f[4];
        for (int c = 0; c < 4; c++)
            f[c] = dst[i + c];
        const float t = 1.0f - f[3];
        for (int c = 0; c < 4; c++)
            dst[i + c] = f[c] + t * src[i + c];
    }
#endif
}

/* One stretch of n pixels: copied into dst (op 0), blended behind what dst
 * holds (1) or in front of it (2). */
static void composite_apply(float *dst, const float *src, size_t n, int op) {
    if (op == 0)
        memcpy(dst, src, 4 * n * sizeof *dst);
    else if (op == 1)
        composite_row_dst_front(dst, src, n);
    else
        composite_row_src_front(dst, src, n);
}

/* Row y of a block whose pixels lie in place in another image: its runs,
 * found as the row is read, and what they would cost as a message. */
static void composite_inplace_row(const composite_block *b, int y, float *dst, int x0, int op) {
    const float *src = b->pixels + 4 * (size_t)y * b->stride;
    composite_tally *t = b->tally;
    int x = b->rect.x0, first = -1, end = -1;
    while (x < b->rect.x1) {
        while (x < b->rect.x1 && !composite_active(src + 4 * (size_t)x))
            x++;
        if (x == b->rect.x1)
            break;
        const int a = x;
        while (x < b->rect.x1 && composite_active(src + 4 * (size_t)x))
            x++;
        composite_apply(dst + 4 * (size_t)(a - x0), src + 4 * (size_t)a, (size_t)(x - a), op);
        if (t) {
            t->active += x - a;
            t->row_runs++;
        }
        first = first < 0 ? a : first;
        end = x;
    }
    if (!t)
        return;
    t->first[y - b->rect.y0] = first;
    t->end[y - b->rect.y0] = end;
    if (first >= 0)
        t->tight = ivr_rect_union(t->tight, (ivr_rect){first, y, end, y + 1});
}

/* Row y of a received block: its pixels in row y, whole or run by run. The
 * rows of a block must be visited in increasing order. */
static void composite_cursor_row(composite_cursor *c, int y, float *dst, int x0, int op) {
    const composite_block *b = c->b;
    const ivr_rect r = b->rect;
    if (y < r.y0 || y >= r.y1)
        return;
    if (b->stride > 0) {
        composite_inplace_row(b, y, dst, x0, op);
        return;
    }
    const long long w = r.x1 - r.x0, lo = (y - r.y0) * w, hi = lo + w;
    if (!b->runs) {
        composite_apply(dst + 4 * (size_t)(r.x0 - x0), b->pixels + 4 * lo, (size_t)w, op);
        return;
    }
    while (c->run < b->nruns) {
        const long long first = b->runs[2 * c->run], len = b->runs[2 * c->run + 1];
        const long long start = first + c->used;
        if (start >= hi)
            return;
        const long long n = (first + len < hi ? first + len : hi) - start;
        composite_apply(dst + 4 * (size_t)(r.x0 - x0 + (start - lo)), c->pixels, (size_t)n, op);
        c->pixels += 4 * n;
        c->used += n;
        if (c->used == len) {
            c->run++;
            c->used = 0;
        }
    }
}

void composite_blend_inputs(float *image, int width, const composite_block *const *in, int count,
                            int own, composite_cursor *cur, float *acc_row) {
    ivr_rect all = {0, 0, 0, 0}, front = {0, 0, 0, 0};
    for (int i = 0; i < count; i++) {
        cur[i] = (composite_cursor){in[i], 0, 0, in[i]->pixels};
        all = ivr_rect_union(all, in[i]->rect);
        if (i < own)
            front = ivr_rect_union(front, in[i]->rect);
        if (in[i]->tally)
            *in[i]->tally =
                (composite_tally){0, 0, {0, 0, 0, 0}, in[i]->tally->first, in[i]->tally->end};
    }
    for (int y = all.y0; y < all.y1; y++) {
        float *row = image + 4 * (size_t)y * width;
        if (own == 1) {
            composite_cursor_row(&cur[0], y, row, 0, 2);
        } else if (own > 1 && y >= front.y0 && y < front.y1) {
            const size_t n = (size_t)(front.x1 - front.x0);
            memset(acc_row, 0, 4 * n * sizeof *acc_row);
            composite_cursor_row(&cur[0], y, acc_row, front.x0, 0);
            for (int i = 1; i < own; i++)
                composite_cursor_row(&cur[i], y, acc_row, front.x0, 1);
            composite_row_src_front(row + 4 * (size_t)front.x0, acc_row, n);
        }
        for (int i = own; i < count; i++)
            composite_cursor_row(&cur[i], y, row, 0, 1);
    }
}

long long composite_tally_bytes(const composite_tally *t, ivr_rect rect, ivr_rect *tight) {
    *tight = t->active > 0 ? t->tight : (ivr_rect){0, 0, 0, 0};
    if (t->active == 0)
        return COMPOSITE_HEADER_BYTES;
    long long runs = t->row_runs;
    for (int y = tight->y0; y + 1 < tight->y1; y++) {
        const int i = y - rect.y0;
        runs -= t->first[i + 1] >= 0 && t->end[i] == tight->x1 && t->first[i + 1] == tight->x0;
    }
    const long long whole = COMPOSITE_HEADER_BYTES + COMPOSITE_PIXEL_BYTES * ivr_rect_area(*tight);
    const long long coded = COMPOSITE_HEADER_BYTES + COMPOSITE_PIXEL_BYTES * t->active +
                            COMPOSITE_RUN_BYTES * runs + COMPOSITE_COUNT_BYTES;
    return whole <= coded ? whole : coded;
}

ivr_rect composite_bounds(const float *image, int width, int height) {
    ivr_rect r = {width, height, 0, 0};
    for (int y = 0; y < height; y++) {
        const float *row = image + 4 * (size_t)y * width;
        int a = 0, b = width;
        while (a < b && !composite_active(row + 4 * (size_t)a))
            a++;
        while (b > a && !composite_active(row + 4 * (size_t)(b - 1)))
            b--;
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
