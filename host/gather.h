/* Convert, gather, rearrange (DESIGN.md, Convert, gather, rearrange; paper
 * §3.7). Every rank turns the finished rectangle that compositing left it
 * into RGB8 over the background, rank 0 of the communicator collects all
 * tiles and places every pixel at its screen position, undoing the pixel
 * interleaving. */
#ifndef IVR_GATHER_H
#define IVR_GATHER_H

#include <mpi.h>

#include "composite.h"
#include "error.h"

/* A member's pixel lattice (DESIGN.md, Pixel interleaving): compact pixel
 * (u, v) is screen pixel (sx * u + ox, sy * v + oy); 0 <= ox < sx, 0 <= oy < sy. */
typedef struct {
    int sx, sy, ox, oy;
} gather_lattice;

/* What a tile costs on the wire: once, at set-up, a header of five int32
 * (local ID, x0 y0 x1 y1 of its rectangle in the compact image) that every
 * rank learns; then every frame 3 bytes per pixel. */
#define GATHER_HEADER_BYTES 20
#define GATHER_PIXEL_BYTES 3

/* One frame's seconds per step on this rank, and the bytes it sent (its
 * tile's pixels; rank 0 sends nothing, its tile stays in place). */
typedef struct {
    double convert_s, gather_s, rearrange_s;
    long long bytes_sent;
} gather_stats;

/* Set-up state, reused frame after frame. The tiles are fixed for a run
 * (binary swap's finished rectangles depend only on the image size and the
 * group count), so their layout is agreed once. Read-only for callers,
 * except that rank 0 reads the finished image from `screen`. */
typedef struct {
    MPI_Comm comm; /* not owned */
    int rank, size;
    int width, height; /* the screen */
    int members;
    gather_lattice *lattice; /* copy of the caller's, one per local ID */
    int local;               /* this rank's local ID */
    composite_rect region;   /* this rank's tile in its compact image */
    int stride;              /* pixels per row of this rank's compact image */
    int *headers;            /* every rank's GATHER_HEADER_BYTES / 4 ints */
    int *counts, *displs;    /* bytes per rank and where they land in tiles */
    unsigned char *tile;     /* ranks > 0: this rank's RGB8 tile */
    unsigned char *tiles;    /* rank 0: every rank's tile, in rank order */
    unsigned char *screen;   /* rank 0: the finished W x H RGB8 image, row 0 at the top */
} gather_ctx;

/* The size of the compact image of a lattice on a width x height screen:
 * ceil((width - ox) / sx) x ceil((height - oy) / sy). */
void gather_compact_size(gather_lattice lat, int width, int height, int *cw, int *ch);

/* Prepares gathering to rank 0 of comm onto a width x height screen, with
 * lattice[L] the pixel lattice of local ID L, L = 0 .. members - 1; this rank
 * has local ID `local` and delivers rectangle `region` of its compact image
 * (composite_ctx.region) every frame. Collective: every rank learns every
 * tile, so a bad one fails set-up on all ranks with the same message.
 * Allocates once. */
int gather_init(gather_ctx *ctx, MPI_Comm comm, int width, int height,
                const gather_lattice *lattice, int members, int local, composite_rect region,
                ivr_err *err);
void gather_free(gather_ctx *ctx);

/* rgb = C + (1 - A) * bg, clamped to [0, 1] (NaN to 0), rounded to nearest
 * ((int)(x * 255 + 0.5)), for the pixels of rectangle r of a premultiplied
 * RGBA float image with `stride` pixels per row; out gets the rectangle's rows
 * packed, 3 bytes a pixel. */
void gather_convert(const float *image, int stride, composite_rect r, const float bg[3],
                    unsigned char *out);

/* One frame: converts this rank's tile of its compact image (pixel (u, v) at
 * image[4 * (v * stride + u)]), gathers all tiles to rank 0 with MPI_Gatherv
 * and, there, places every pixel at its screen position in ctx->screen.
 * Collective over ctx->comm. */
int gather_run(gather_ctx *ctx, const float *image, const float bg[3], gather_stats *stats,
               ivr_err *err);

#endif
