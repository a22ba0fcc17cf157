/* Convert, gather, rearrange. Converting to RGB8 before the gather sends 3
 * bytes a pixel instead of 16. The tile headers are shared with an allgather
 * rather than a gather so that every rank computes the same counts and the
 * same verdict on them: a bad tile fails the frame on all ranks alike, and no
 * rank posts a count that another does not match. (Fixing the tiles once at
 * set-up instead saved nothing measurable: a 20-byte allgather is cheap.) */
#include "gather.h"

#include <limits.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#if defined(__SSE2__) && !defined(IVR_NO_SIMD)
#include <emmintrin.h>

#include "clock.h"
#endif

#define GATHER_HEADER_INTS (GATHER_HEADER_BYTES / 4)

static int gather_lattice_valid(ivr_pixel_lattice lat, int width, int height) {
    return lat.stride[0] >= 1 && lat.stride[1] >= 1 && lat.offset[0] >= 0 &&
           lat.offset[0] < lat.stride[0] && lat.offset[1] >= 0 && lat.offset[1] < lat.stride[1] &&
           lat.offset[0] < width && lat.offset[1] < height;
}

/* Whether a header names a known local ID and a rectangle inside its compact
 * image (an empty rectangle always fits). */
static int gather_header_fits(const gather_ctx *ctx, const int *h) {
    if (h[0] < 0 || h[0] >= ctx->members)
        return 0;
    ivr_rect r = {h[1], h[2], h[3], h[4]};
    if (ivr_rect_empty(r))
        return 1;
    const int *compact = ctx->lattice[h[0]].compact;
    return r.x0 >= 0 && r.y0 >= 0 && r.x1 <= compact[0] && r.y1 <= compact[1];
}

int gather_init(gather_ctx *ctx, MPI_Comm comm, int width, int height,
                const ivr_pixel_lattice *lattice, int members, ivr_err *err) {
    memset(ctx, 0, sizeof *ctx);
    if (width <= 0 || height <= 0 || members < 1)
        return ivr_fail(err, "gather: screen %dx%d with %d members is invalid", width, height,
                        members);
    long long largest = 0, sum = 0;
    for (int l = 0; l < members; l++) {
        if (!gather_lattice_valid(lattice[l], width, height))
            return ivr_fail(err, "gather: local ID %d has an invalid lattice {%d, %d, %d, %d}", l,
                            lattice[l].stride[0], lattice[l].stride[1], lattice[l].offset[0],
                            lattice[l].offset[1]);
        ivr_pixel_lattice fitted = lattice[l];
        ivr_lattice_fit(&fitted, width, height);
        long long cw = fitted.compact[0], ch = fitted.compact[1];
        largest = (long long)cw * ch > largest ? (long long)cw * ch : largest;
        sum += (long long)cw * ch;
    }
    if (sum * GATHER_PIXEL_BYTES > INT_MAX)
        return ivr_fail(err, "gather: screen %dx%d is too large for one gather", width, height);
    if (MPI_Comm_rank(comm, &ctx->rank) != MPI_SUCCESS ||
        MPI_Comm_size(comm, &ctx->size) != MPI_SUCCESS)
        return ivr_fail(err, "gather: cannot query the communicator");
    ctx->comm = comm;
    ctx->width = width;
    ctx->height = height;
    ctx->members = members;
    ctx->lattice = malloc(members * sizeof *ctx->lattice);
    ctx->headers = malloc((size_t)ctx->size * GATHER_HEADER_INTS * sizeof *ctx->headers);
    ctx->counts = malloc((size_t)ctx->size * sizeof *ctx->counts);
    ctx->displs = malloc((size_t)ctx->size * sizeof *ctx->displs);
    /* Tiles of one local ID do not overlap: all of them fit in the compact
     * images, and one tile in the largest. */
    ctx->capacity = (size_t)sum * GATHER_PIXEL_BYTES;
    unsigned char *buffer =
        malloc(ctx->rank == 0 ? ctx->capacity : (size_t)largest * GATHER_PIXEL_BYTES);
    if (ctx->rank == 0) {
        ctx->tiles = buffer;
        ctx->screen = calloc((size_t)width * height, GATHER_PIXEL_BYTES);
    } else {
        ctx->tile = buffer;
    }
    if (!ctx->lattice || !ctx->headers || !ctx->counts || !ctx->displs || !buffer ||
        (ctx->rank == 0 && !ctx->screen)) {
        gather_free(ctx);
        return ivr_fail(err, "gather: out of memory for a %dx%d screen", width, height);
    }
    memcpy(ctx->lattice, lattice, members * sizeof *lattice);
    for (int l = 0; l < members; l++)
        ivr_lattice_fit(&ctx->lattice[l], width, height);
    return 0;
}

void gather_free(gather_ctx *ctx) {
    free(ctx->lattice);
    free(ctx->headers);
    free(ctx->counts);
    free(ctx->displs);
    free(ctx->tile);
    free(ctx->tiles);
    free(ctx->screen);
    memset(ctx, 0, sizeof *ctx);
}

#if defined(__SSE2__) && !defined(IVR_NO_SIMD)
/* One row, in SSE2 (-DIVR_NO_SIMD selects the plain C below, 2x slower):
 * each pixel is one vector, its alpha broadcast; MAXPS and MINPS clamp
 * exactly as the scalar comparisons (NaN to 0) and CVTTPS2DQ truncates, so
 * both versions give the same bytes. */
static void gather_convert_row(const float *p, size_t n, const float bg[3], unsigned char *out) {
    const __m128 back = _mm_setr_ps(bg[0], bg[1], bg[2], 0.0f), zero = _mm_setzero_ps();
    const __m128 one = _mm_set1_ps(1.0f), scale = _mm_set1_ps(255.0f), half = _mm_set1_ps(0.5f);
    for (size_t i = 0; i < n; i++, p += 4, out += 3) {
        const __m128 c = _mm_loadu_ps(p);
        const __m128 t = _mm_sub_ps(one, _mm_shuffle_ps(c, c, _MM_SHUFFLE(3, 3, 3, 3)));
        __m128 v = _mm_add_ps(c, _mm_mul_ps(t, back));
        v = _mm_min_ps(_mm_max_ps(v, zero), one);
        __m128i q = _mm_cvttps_epi32(_mm_add_ps(_mm_mul_ps(v, scale), half));
        q = _mm_packus_epi16(_mm_packs_epi32(q, q), q);
        const uint32_t bytes = (uint32_t)_mm_cvtsi128_si32(q);
        /* Four bytes at a time; the fourth is the next pixel's, written next. */
        memcpy(out, &bytes, i + 1 < n ? 4 : 3);
    }
}
#else
/* Clamps to [0, 1] (NaN to 0) and rounds to the nearest of 256 levels. */
static unsigned char gather_to_byte(float x) {
    x = x > 0.0f ? x : 0.0f;
    x = x < 1.0f ? x : 1.0f;
    return (unsigned char)(x * 255.0f + 0.5f);
}

static void gather_convert_row(const float *p, size_t n, const float bg[3], unsigned char *out) {
    for (size_t i = 0; i < n; i++, p += 4, out += 3) {
        const float t = 1.0f - p[3];
        for (int c = 0; c < 3; c++)
            out[c] = gather_to_byte(p[c] + t * bg[c]);
    }
}
#endif

void gather_convert(const float *image, int stride, ivr_rect r, const float bg[3],
                    unsigned char *out) {
    if (ivr_rect_empty(r))
        return;
    const size_t n = (size_t)(r.x1 - r.x0);
    for (int y = r.y0; y < r.y1; y++, out += 3 * n)
        gather_convert_row(image + 4 * ((size_t)y * stride + r.x0), n, bg, out);
}

/* Places each pixel of one tile at its screen position. */
static void gather_place(gather_ctx *ctx, const int *h, const unsigned char *tile) {
    const ivr_pixel_lattice lat = ctx->lattice[h[0]];
    const ivr_rect r = {h[1], h[2], h[3], h[4]};
    if (ivr_rect_empty(r))
        return;
    const size_t n = (size_t)(r.x1 - r.x0);
    for (int v = r.y0; v < r.y1; v++, tile += 3 * n) {
        unsigned char *row =
            ctx->screen + 3 * (size_t)(lat.stride[1] * v + lat.offset[1]) * ctx->width;
        if (lat.stride[0] == 1) {
            memcpy(row + 3 * (size_t)(r.x0 + lat.offset[0]), tile, 3 * n);
            continue;
        }
        for (size_t i = 0; i < n; i++) {
            unsigned char *dst = row + 3 * ((size_t)lat.stride[0] * (r.x0 + i) + lat.offset[0]);
            dst[0] = tile[3 * i];
            dst[1] = tile[3 * i + 1];
            dst[2] = tile[3 * i + 2];
        }
    }
}

/* From the shared headers: every rank's byte count and place in rank 0's
 * buffer. Fails, identically on every rank, if a tile is bad or they
 * overflow. */
static int gather_layout(gather_ctx *ctx, ivr_err *err) {
    long long total = 0;
    for (int q = 0; q < ctx->size; q++) {
        const int *h = ctx->headers + GATHER_HEADER_INTS * q;
        if (!gather_header_fits(ctx, h))
            return ivr_fail(err, "gather: rank %d has no valid tile", q);
        ivr_rect r = {h[1], h[2], h[3], h[4]};
        ctx->counts[q] = (int)(ivr_rect_area(r) * GATHER_PIXEL_BYTES);
        ctx->displs[q] = (int)total;
        total += ctx->counts[q];
    }
    /* Every rank checks rank 0's capacity, so all agree. */
    if (total > (long long)ctx->capacity)
        return ivr_fail(err, "gather: tiles overflow the screen (tiles of a local ID overlap)");
    return 0;
}

/* Writes this rank's header and converts its tile (rank 0: straight into its
 * place in tiles, displacement 0); a tile that does not fit is announced as
 * local ID -1 and not converted. */
static void gather_convert_own(gather_ctx *ctx, const float *image, int local, ivr_rect region,
                               const float bg[3], int header[]) {
    const int mine[GATHER_HEADER_INTS] = {local, region.x0, region.y0, region.x1, region.y1};
    memcpy(header, mine, sizeof mine);
    if (!gather_header_fits(ctx, header)) {
        memset(header, 0, sizeof mine);
        header[0] = -1;
        return;
    }
    gather_convert(image, ctx->lattice[local].compact[0], region, bg,
                   ctx->rank == 0 ? ctx->tiles : ctx->tile);
}

int gather_run(gather_ctx *ctx, const float *image, int local, ivr_rect region, const float bg[3],
               gather_stats *stats, ivr_err *err) {
    memset(stats, 0, sizeof *stats);
    int header[GATHER_HEADER_INTS];
    const double t0 = ivr_now();
    gather_convert_own(ctx, image, local, region, bg, header);
    const double t1 = ivr_now();
    stats->convert_s = t1 - t0;

    if (MPI_Allgather(header, GATHER_HEADER_INTS, MPI_INT, ctx->headers, GATHER_HEADER_INTS,
                      MPI_INT, ctx->comm) != MPI_SUCCESS)
        return ivr_fail(err, "gather: sharing the tile headers failed");
    stats->bytes_sent = GATHER_HEADER_BYTES;
    if (gather_layout(ctx, err))
        return -1;
    const int own = ctx->counts[ctx->rank];
    int rc = ctx->rank == 0
                 ? MPI_Gatherv(MPI_IN_PLACE, 0, MPI_BYTE, ctx->tiles, ctx->counts, ctx->displs,
                               MPI_BYTE, 0, ctx->comm)
                 : MPI_Gatherv(ctx->tile, own, MPI_BYTE, NULL, NULL, NULL, MPI_BYTE, 0, ctx->comm);
    if (rc != MPI_SUCCESS)
        return ivr_fail(err, "gather: collecting the tiles failed");
    stats->bytes_sent += ctx->rank == 0 ? 0 : own;
    const double t2 = ivr_now();
    stats->gather_s = t2 - t1;

    if (ctx->rank == 0)
        for (int q = 0; q < ctx->size; q++)
            gather_place(ctx, ctx->headers + GATHER_HEADER_INTS * q, ctx->tiles + ctx->displs[q]);
    stats->rearrange_s = ivr_now() - t2;
    return 0;
}
