/* Convert, gather, rearrange. Converting to RGB8 before the gather sends 3
 * bytes a pixel instead of 16. The tile headers are shared with an allgather
 * rather than a gather so that every rank computes the same counts and the
 * same verdict on them: a bad tile fails the frame on all ranks alike, and no
 * rank posts a count that another does not match. */
#include "gather.h"

#include <limits.h>
#include <stdlib.h>
#include <string.h>

#define GATHER_HEADER_INTS (GATHER_HEADER_BYTES / 4)

void gather_compact_size(gather_lattice lat, int width, int height, int *cw, int *ch) {
    *cw = (width - lat.ox + lat.sx - 1) / lat.sx;
    *ch = (height - lat.oy + lat.sy - 1) / lat.sy;
}

static long long gather_compact_area(gather_lattice lat, int width, int height) {
    int cw, ch;
    gather_compact_size(lat, width, height, &cw, &ch);
    return (long long)cw * ch;
}

static int gather_check_lattice(const gather_lattice *lat, int local, int width, int height,
                                ivr_err *err) {
    if (lat->sx < 1 || lat->sy < 1 || lat->ox < 0 || lat->ox >= lat->sx || lat->oy < 0 ||
        lat->oy >= lat->sy || lat->ox >= width || lat->oy >= height)
        return ivr_fail(err, "gather: local ID %d has an invalid lattice {%d, %d, %d, %d}", local,
                        lat->sx, lat->sy, lat->ox, lat->oy);
    return 0;
}

int gather_init(gather_ctx *ctx, MPI_Comm comm, int width, int height,
                const gather_lattice *lattice, int members, ivr_err *err) {
    memset(ctx, 0, sizeof *ctx);
    if (width <= 0 || height <= 0 || members < 1)
        return ivr_fail(err, "gather: screen %dx%d with %d members is invalid", width, height,
                        members);
    long long largest = 0, sum = 0;
    for (int l = 0; l < members; l++) {
        if (gather_check_lattice(&lattice[l], l, width, height, err))
            return -1;
        long long area = gather_compact_area(lattice[l], width, height);
        largest = area > largest ? area : largest;
        sum += area;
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
    int ok = ctx->lattice && ctx->headers && ctx->counts && ctx->displs;
    if (ok && ctx->rank == 0) {
        /* Tiles of one local ID do not overlap: all of them fit in the screen. */
        ctx->tile_capacity = (size_t)sum * GATHER_PIXEL_BYTES;
        ctx->tiles = malloc(ctx->tile_capacity);
        ctx->screen = calloc((size_t)width * height, GATHER_PIXEL_BYTES);
        ok = ctx->tiles && ctx->screen;
    } else if (ok) {
        ctx->tile_capacity = (size_t)largest * GATHER_PIXEL_BYTES;
        ctx->tile = malloc(ctx->tile_capacity);
        ok = ctx->tile != NULL;
    }
    if (!ok) {
        gather_free(ctx);
        return ivr_fail(err, "gather: out of memory for a %dx%d screen", width, height);
    }
    memcpy(ctx->lattice, lattice, members * sizeof *lattice);
    return 0;
}

void gather_free(gather_ctx *ctx) {
    free(ctx->lattice);
    free(ctx->tile);
    free(ctx->headers);
    free(ctx->counts);
    free(ctx->displs);
    free(ctx->tiles);
    free(ctx->screen);
    memset(ctx, 0, sizeof *ctx);
}

/* Clamps to [0, 1] (NaN to 0) and rounds to the nearest of 256 levels. */
static inline unsigned char gather_to_byte(float x) {
    x = x > 0.0f ? x : 0.0f;
    x = x < 1.0f ? x : 1.0f;
    return (unsigned char)(x * 255.0f + 0.5f);
}

void gather_convert(const float *image, int stride, composite_rect r, const float bg[3],
                    unsigned char *out) {
    if (composite_rect_empty(r))
        return;
    const float b0 = bg[0], b1 = bg[1], b2 = bg[2];
    for (int y = r.y0; y < r.y1; y++) {
        const float *p = image + 4 * ((size_t)y * stride + r.x0);
        for (int x = r.x0; x < r.x1; x++, p += 4, out += 3) {
            const float t = 1.0f - p[3];
            out[0] = gather_to_byte(p[0] + t * b0);
            out[1] = gather_to_byte(p[1] + t * b1);
            out[2] = gather_to_byte(p[2] + t * b2);
        }
    }
}

/* Whether a header names a known local ID and a rectangle inside its compact
 * image (an empty rectangle always fits). */
static int gather_header_fits(const gather_ctx *ctx, const int *h) {
    if (h[0] < 0 || h[0] >= ctx->members)
        return 0;
    composite_rect r = {h[1], h[2], h[3], h[4]};
    if (composite_rect_empty(r))
        return 1;
    int cw, ch;
    gather_compact_size(ctx->lattice[h[0]], ctx->width, ctx->height, &cw, &ch);
    return r.x0 >= 0 && r.y0 >= 0 && r.x1 <= cw && r.y1 <= ch;
}

/* From the shared headers: every rank's byte count and place in rank 0's
 * buffer. Fails, identically on every rank, if a tile is bad or they overflow. */
static int gather_layout(gather_ctx *ctx, ivr_err *err) {
    long long total = 0;
    for (int q = 0; q < ctx->size; q++) {
        const int *h = ctx->headers + GATHER_HEADER_INTS * q;
        if (!gather_header_fits(ctx, h))
            return ivr_fail(err, "gather: rank %d has no valid tile", q);
        composite_rect r = {h[1], h[2], h[3], h[4]};
        ctx->counts[q] = (int)(composite_rect_area(r) * GATHER_PIXEL_BYTES);
        ctx->displs[q] = (int)total;
        total += ctx->counts[q];
        if (total > (long long)(ctx->rank == 0 ? ctx->tile_capacity : INT_MAX))
            return ivr_fail(err, "gather: tiles overflow the screen (tiles of a local ID overlap)");
    }
    return 0;
}

/* Places each pixel of one tile at its screen position. */
static void gather_place(gather_ctx *ctx, const int *h, const unsigned char *tile) {
    const gather_lattice lat = ctx->lattice[h[0]];
    const composite_rect r = {h[1], h[2], h[3], h[4]};
    if (composite_rect_empty(r))
        return;
    const size_t n = (size_t)(r.x1 - r.x0);
    for (int v = r.y0; v < r.y1; v++, tile += 3 * n) {
        unsigned char *row = ctx->screen + 3 * (size_t)(lat.sy * v + lat.oy) * ctx->width;
        if (lat.sx == 1) {
            memcpy(row + 3 * (size_t)(r.x0 + lat.ox), tile, 3 * n);
            continue;
        }
        for (size_t i = 0; i < n; i++) {
            unsigned char *dst = row + 3 * ((size_t)lat.sx * (r.x0 + i) + lat.ox);
            dst[0] = tile[3 * i];
            dst[1] = tile[3 * i + 1];
            dst[2] = tile[3 * i + 2];
        }
    }
}

static void gather_rearrange(gather_ctx *ctx) {
    for (int q = 0; q < ctx->size; q++)
        gather_place(ctx, ctx->headers + GATHER_HEADER_INTS * q, ctx->tiles + ctx->displs[q]);
}

/* Converts this rank's tile (rank 0: straight into its place in tiles) and
 * writes its header; a tile that does not fit is sent as local ID -1. */
static void gather_convert_own(gather_ctx *ctx, const float *image, int local,
                               composite_rect region, const float bg[3], int header[]) {
    header[0] = local;
    header[1] = region.x0;
    header[2] = region.y0;
    header[3] = region.x1;
    header[4] = region.y1;
    if (!gather_header_fits(ctx, header)) {
        memset(header, 0, GATHER_HEADER_BYTES);
        header[0] = -1;
        return;
    }
    int cw, ch;
    gather_compact_size(ctx->lattice[local], ctx->width, ctx->height, &cw, &ch);
    gather_convert(image, cw, region, bg, ctx->rank == 0 ? ctx->tiles : ctx->tile);
}

int gather_run(gather_ctx *ctx, const float *image, int local, composite_rect region,
               const float bg[3], gather_stats *stats, ivr_err *err) {
    memset(stats, 0, sizeof *stats);
    int header[GATHER_HEADER_INTS];
    double t0 = MPI_Wtime();
    gather_convert_own(ctx, image, local, region, bg, header);
    double t1 = MPI_Wtime();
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
    if (ctx->rank != 0)
        stats->bytes_sent += own;
    double t2 = MPI_Wtime();
    stats->gather_s = t2 - t1;

    if (ctx->rank == 0)
        gather_rearrange(ctx);
    stats->rearrange_s = MPI_Wtime() - t2;
    return 0;
}
