/* Convert, gather, rearrange. Converting to RGB8 before the gather sends 3
 * bytes a pixel instead of 16. The tile headers are shared with an allgather
 * rather than a gather so that every rank computes the same counts and the
 * same verdict on them: a bad tile fails the frame on all ranks alike, and no
 * rank posts a count that another does not match. (Fixing the tiles once at
 * set-up instead saved nothing measurable: a 24-byte allgather is cheap.)
 * On rank 0's node the ranks write their converted pixels into rank 0's
 * screen themselves, and their headers beside it, then wait for each
 * other's headers asleep (futex): nothing is gathered or rearranged, and no
 * rank spins. With 8 to 12 ranks on 2 cores the spinning MPI steps (the
 * allgather, then the gather while rank 0 copied the tiles one by one) had
 * taken 13-28 ms, more than the conversion many times over. */
#include "output/gather.h"
#include "base/clock.h"
#include "base/composite_shared.h"

#include <limits.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#if defined(__SSE2__) && !defined(IVR_NO_SIMD)
#include <emmintrin.h>
#endif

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

/* One rank's header for one frame in rank 0's file: written by that rank,
 * then its frame count raised, for every rank to wait on. */
typedef struct {
    int32_t header[GATHER_HEADER_INTS];
    _Atomic uint32_t frame;
    uint32_t pad[16 - GATHER_HEADER_INTS - 1]; /* a cache line each */
} gather_slot;

static size_t gather_screen_bytes(const gather_ctx *ctx) {
    return (size_t)ctx->width * ctx->height * GATHER_PIXEL_BYTES;
}

/* Rank 0's file: two screens, then two frames' worth of header slots, one
 * per rank (frames alternate between them as between the screens). */
static size_t gather_slots_offset(const gather_ctx *ctx) {
    return (2 * gather_screen_bytes(ctx) + 63) / 64 * 64;
}

static size_t gather_screens_bytes(const gather_ctx *ctx) {
    return gather_slots_offset(ctx) + 2 * (size_t)ctx->size * sizeof(gather_slot);
}

static gather_slot *gather_slot_of(const gather_ctx *ctx, int frame, int rank) {
    gather_slot *slots = (gather_slot *)(ctx->screens + gather_slots_offset(ctx));
    return slots + (size_t)(frame & 1) * ctx->size + rank;
}

/* Rank 0's two screens: in a memory file the ranks of its node can map, or
 * in plain memory where there is none. */
static unsigned char *gather_make_screens(gather_ctx *ctx) {
    unsigned char *s = composite_shared_file_create(gather_screens_bytes(ctx), &ctx->screens_fd,
                                                    &ctx->screens_token);
    return s ? s : calloc(1, gather_screens_bytes(ctx)); /* a new memory file is all zero */
}

/* Whether this rank shares rank 0's node (MPI_COMM_TYPE_SHARED; collective):
 * only there can rank 0's PID and file descriptor name its file. */
static int gather_near_root(gather_ctx *ctx) {
    MPI_Comm node;
    int root_here = 0, is_root = ctx->rank == 0;
    if (MPI_Comm_split_type(ctx->comm, MPI_COMM_TYPE_SHARED, 0, MPI_INFO_NULL, &node) !=
        MPI_SUCCESS)
        return 0;
    MPI_Allreduce(&is_root, &root_here, 1, MPI_INT, MPI_MAX, node);
    MPI_Comm_free(&node);
    return root_here;
}

/* At the first gather_run (collective): rank 0 announces its screens' file,
 * and the other ranks map it writable where they can (on its node; the
 * token tells them whether the file they opened is rank 0's). */
static void gather_attach(gather_ctx *ctx) {
    long long file[3] = {(long long)getpid(), ctx->screens_fd, (long long)ctx->screens_token};
    MPI_Bcast(file, 3, MPI_LONG_LONG, 0, ctx->comm);
    ctx->attached = 1;
    const int near = gather_near_root(ctx); /* collective: every rank asks */
    if (ctx->rank != 0 && file[1] >= 0 && !ctx->send_tiles && near)
        ctx->screens = composite_shared_file_map(file[0], file[1], (uint64_t)file[2],
                                                 gather_screens_bytes(ctx), 1);
    int mapped = ctx->screens != NULL && file[1] >= 0 && !ctx->send_tiles;
    MPI_Allreduce(&mapped, &ctx->all_in_place, 1, MPI_INT, MPI_MIN, ctx->comm);
}

/* The headers of every rank, through rank 0's file when every rank writes
 * there: each writes its own slot and raises its frame count, then waits,
 * asleep, for everyone's; otherwise with an allgather. */
static int gather_share_headers(gather_ctx *ctx, const int *header, int frame) {
    if (!ctx->all_in_place) {
        atomic_thread_fence(memory_order_seq_cst); /* the pixels are there before the header */
        int rc = MPI_Allgather(header, GATHER_HEADER_INTS, MPI_INT, ctx->headers,
                               GATHER_HEADER_INTS, MPI_INT, ctx->comm);
        atomic_thread_fence(memory_order_seq_cst);
        return rc == MPI_SUCCESS ? 0 : -1;
    }
    gather_slot *own = gather_slot_of(ctx, frame, ctx->rank);
    memcpy(own->header, header, sizeof own->header);
    composite_shared_raise(&own->frame, (uint32_t)frame + 1);
    for (int q = 0; q < ctx->size; q++) {
        gather_slot *slot = gather_slot_of(ctx, frame, q);
        composite_shared_wait(&slot->frame, (uint32_t)frame + 1);
        memcpy(ctx->headers + GATHER_HEADER_INTS * q, slot->header, sizeof slot->header);
    }
    return 0;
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
    ctx->screens_fd = -1;
    if (ctx->rank == 0) {
        ctx->tiles = buffer;
        ctx->screens = gather_make_screens(ctx);
        ctx->screen = ctx->screens;
    } else {
        ctx->tile = buffer;
    }
    ctx->row = malloc(3 * (size_t)width);
    if (!ctx->lattice || !ctx->headers || !ctx->counts || !ctx->displs || !buffer || !ctx->row ||
        (ctx->rank == 0 && !ctx->screens)) {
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
    free(ctx->row);
    if (ctx->rank == 0 && ctx->screens_fd < 0)
        free(ctx->screens);
    else
        composite_shared_file_unmap(ctx->screens, gather_screens_bytes(ctx));
    if (ctx->screens_fd >= 0)
        close(ctx->screens_fd);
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

/* The RGB8 bytes of the tile a header announces. */
static long long gather_tile_bytes(const int *h) {
    const ivr_rect r = {h[1], h[2], h[3], h[4]};
    return ivr_rect_area(r) * GATHER_PIXEL_BYTES;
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
    long long total = 0, sent = 0;
    for (int q = 0; q < ctx->size; q++) {
        const int *h = ctx->headers + GATHER_HEADER_INTS * q;
        if (!gather_header_fits(ctx, h))
            return ivr_fail(err, "gather: rank %d has no valid tile", q);
        const long long bytes = gather_tile_bytes(h);
        ctx->counts[q] = h[5] ? 0 : (int)bytes; /* written in place: nothing to gather */
        ctx->displs[q] = (int)sent;
        sent += ctx->counts[q];
        total += bytes;
    }
    /* Every rank checks rank 0's capacity, so all agree. */
    if (total > (long long)ctx->capacity)
        return ivr_fail(err, "gather: tiles overflow the screen (tiles of a local ID overlap)");
    return 0;
}

/* Converts this rank's tile straight into a screen at its screen positions;
 * with columns spread by the lattice through one row of scratch, since the
 * pixels between belong to other ranks. */
static void gather_convert_place(gather_ctx *ctx, const float *image, int stride, int local,
                                 ivr_rect r, const float bg[3], unsigned char *screen) {
    const ivr_pixel_lattice lat = ctx->lattice[local];
    const size_t n = (size_t)(r.x1 - r.x0);
    for (int v = r.y0; v < r.y1; v++) {
        const float *src = image + 4 * ((size_t)v * stride + r.x0);
        unsigned char *row = screen + 3 * (size_t)(lat.stride[1] * v + lat.offset[1]) * ctx->width;
        if (lat.stride[0] == 1) {
            gather_convert_row(src, n, bg, row + 3 * (size_t)(r.x0 + lat.offset[0]));
            continue;
        }
        gather_convert_row(src, n, bg, ctx->row);
        for (size_t i = 0; i < n; i++)
            memcpy(row + 3 * ((size_t)lat.stride[0] * (r.x0 + i) + lat.offset[0]), ctx->row + 3 * i,
                   3);
    }
}

/* Writes this rank's header and converts its tile: into `screen` when there
 * is one (rank 0's, or a mapping of it), else into the tile to send; a tile
 * that does not fit is announced as local ID -1 and not converted. */
static void gather_convert_own(gather_ctx *ctx, const float *image, int local, ivr_rect region,
                               const float bg[3], unsigned char *screen, int header[]) {
    const int mine[GATHER_HEADER_INTS] = {local,     region.x0, region.y0,
                                          region.x1, region.y1, screen != NULL};
    memcpy(header, mine, sizeof mine);
    if (!gather_header_fits(ctx, header)) {
        memset(header, 0, sizeof mine);
        header[0] = -1;
        return;
    }
    const int cw = ctx->lattice[local].compact[0];
    if (screen)
        gather_convert_place(ctx, image, cw, local, region, bg, screen);
    else
        gather_convert(image, cw, region, bg, ctx->tile);
}

/* Whether any rank sends its pixels rather than writing them in place. */
static int gather_any_sent(const gather_ctx *ctx) {
    for (int q = 0; q < ctx->size; q++)
        if (ctx->counts[q] > 0)
            return 1;
    return 0;
}

int gather_run(gather_ctx *ctx, const float *image, int local, ivr_rect region, const float bg[3],
               gather_stats *stats, ivr_err *err) {
    memset(stats, 0, sizeof *stats);
    if (!ctx->attached)
        gather_attach(ctx);
    const int frame = ctx->frame++;
    unsigned char *screen =
        ctx->screens ? ctx->screens + (size_t)(frame & 1) * gather_screen_bytes(ctx) : NULL;
    int header[GATHER_HEADER_INTS];
    const double t0 = ivr_now();
    gather_convert_own(ctx, image, local, region, bg, screen, header);
    const double t1 = ivr_now();
    stats->convert_s = t1 - t0;

    if (gather_share_headers(ctx, header, frame))
        return ivr_fail(err, "gather: sharing the tile headers failed");
    stats->bytes_sent = GATHER_HEADER_BYTES;
    if (gather_layout(ctx, err))
        return -1;
    stats->bytes_sent +=
        ctx->rank == 0 ? 0 : gather_tile_bytes(ctx->headers + GATHER_HEADER_INTS * ctx->rank);
    if (ctx->rank == 0)
        ctx->screen = screen;
    if (gather_any_sent(ctx)) {
        const int own = ctx->counts[ctx->rank];
        int rc = ctx->rank == 0 ? MPI_Gatherv(MPI_IN_PLACE, 0, MPI_BYTE, ctx->tiles, ctx->counts,
                                              ctx->displs, MPI_BYTE, 0, ctx->comm)
                                : MPI_Gatherv(ctx->tile, own, MPI_BYTE, NULL, NULL, NULL, MPI_BYTE,
                                              0, ctx->comm);
        if (rc != MPI_SUCCESS)
            return ivr_fail(err, "gather: collecting the tiles failed");
    }
    const double t2 = ivr_now();
    stats->gather_s = t2 - t1;

    if (ctx->rank == 0)
        for (int q = 0; q < ctx->size; q++)
            if (ctx->counts[q] > 0)
                gather_place(ctx, ctx->headers + GATHER_HEADER_INTS * q,
                             ctx->tiles + ctx->displs[q]);
    stats->rearrange_s = ivr_now() - t2;
    return 0;
}

/* Rank 0's file for a width x height screen and `ranks` header slots. */
static size_t gather_file_bytes(int width, int height, int ranks) {
    gather_ctx c = {.width = width, .height = height, .size = ranks};
    return composite_shared_file_bytes(gather_screens_bytes(&c));
}

long long gather_buffer_bytes(int rank, int ranks, int width, int height,
                              const ivr_pixel_lattice *lattice, int members) {
    if (width <= 0 || height <= 0 || members < 1 || ranks < members || rank < 0 || rank >= ranks)
        return -1;
    long long largest = 0, sum = 0;
    for (int l = 0; l < members; l++) {
        if (!gather_lattice_valid(lattice[l], width, height))
            return -1;
        ivr_pixel_lattice fitted = lattice[l];
        ivr_lattice_fit(&fitted, width, height);
        const long long area = (long long)fitted.compact[0] * fitted.compact[1];
        largest = area > largest ? area : largest;
        sum += area;
    }
    size_t bytes = (size_t)members * sizeof(ivr_pixel_lattice) +
                   (size_t)ranks * (GATHER_HEADER_BYTES + 2 * sizeof(int)) + 3 * (size_t)width;
    if (rank == 0)
        return (long long)(bytes + (size_t)sum * GATHER_PIXEL_BYTES +
                           gather_file_bytes(width, height, ranks));
    /* A rank on rank 0's node writes its tile into both screens in place:
     * its share of them, the screen over the groups (ranks / members), is
     * resident in it too. */
    const size_t screens = 2 * (size_t)width * height * GATHER_PIXEL_BYTES;
    return (long long)(bytes + (size_t)largest * GATHER_PIXEL_BYTES +
                       screens * (size_t)members / (size_t)ranks);
}

size_t gather_held_bytes(const gather_ctx *ctx) {
    if (!ctx->lattice)
        return 0;
    size_t bytes = (size_t)ctx->members * sizeof(ivr_pixel_lattice) +
                   (size_t)ctx->size * (GATHER_HEADER_BYTES + 2 * sizeof(int)) +
                   3 * (size_t)ctx->width;
    if (ctx->rank == 0)
        return bytes + ctx->capacity + gather_file_bytes(ctx->width, ctx->height, ctx->size);
    long long largest = 0;
    for (int l = 0; l < ctx->members; l++) {
        const long long area = (long long)ctx->lattice[l].compact[0] * ctx->lattice[l].compact[1];
        largest = area > largest ? area : largest;
    }
    return bytes + (size_t)largest * GATHER_PIXEL_BYTES;
}
