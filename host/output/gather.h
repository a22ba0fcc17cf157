/* Convert, gather, rearrange (docs/design.md: Convert, gather, rearrange; paper
 * §3.7). Every rank turns the finished rectangle that compositing left it
 * into RGB8 over the background, rank 0 of the communicator collects all
 * tiles and places every pixel at its screen position, undoing the pixel
 * interleaving. */
#ifndef IVR_GATHER_H
#define IVR_GATHER_H

#include <mpi.h>
#include <stdint.h>

#include "composite/composite.h"
#include "base/error.h"
#include "base/geometry.h"

/* What a tile costs on the wire each frame: a header of six int32 (local ID,
 * x0 y0 x1 y1 of its rectangle in the compact image, and 1 if the rank
 * wrote its pixels into rank 0's screen itself), which an allgather shares
 * with every rank, then 3 bytes per pixel to rank 0 (sent, or written in
 * place on rank 0's node). */
#define GATHER_HEADER_BYTES 24
#define GATHER_HEADER_INTS (GATHER_HEADER_BYTES / 4)
#define GATHER_PIXEL_BYTES 3

/* One frame's seconds per step on this rank, and the bytes it sent: its
 * header (counted once) and, except on rank 0, whose tile stays in place,
 * its pixels. */
typedef struct {
    double convert_s, gather_s, rearrange_s;
    long long bytes_sent;
} gather_stats;

/* Set-up state, reused frame after frame. Read-only for callers, except that
 * rank 0 reads the finished image from `screen`, valid until its next
 * gather_run, and that a caller may set send_tiles before the first
 * gather_run. Rank 0 keeps two screens, frames alternating between them, in
 * a memory file that the ranks on its node map writable (composite_shared.h)
 * at the first gather_run: those convert their tiles straight into it at
 * the tiles' screen positions, so that neither a gather nor a rearrange is
 * needed for them; the others send their tiles. When every rank could map
 * it, the headers go through the file too (each rank writes its own and
 * waits for the others', asleep), else with an allgather. Frame f + 2
 * writes a screen and a header again only after every rank has shared its
 * header of frame f + 1, which rank 0 does only after it has used frame
 * f's screen and every rank after it has read frame f's headers. */
typedef struct {
    MPI_Comm comm; /* not owned */
    int rank, size;
    int width, height; /* the screen */
    int members;
    ivr_pixel_lattice *lattice; /* copy of the caller's, fitted to the screen, per local ID */
    int *headers;               /* every rank's GATHER_HEADER_BYTES / 4 ints, this frame */
    int *counts, *displs;       /* bytes per rank and where they land in tiles */
    unsigned char *tile;        /* ranks > 0: this rank's RGB8 tile */
    unsigned char *tiles;       /* rank 0: every rank's tile, in rank order */
    size_t capacity;            /* bytes of rank 0's tiles: all compact images */
    unsigned char *screen;      /* rank 0: the finished W x H RGB8 image, row 0 at the top */
    unsigned char *screens;     /* rank 0: both screens; ranks > 0: rank 0's, mapped, or NULL */
    int screens_fd;             /* rank 0: their memory file, -1 if plain memory */
    uint64_t screens_token;
    unsigned char *row; /* one converted row, for lattices that spread columns */
    int attached;       /* the first gather_run has tried to map rank 0's screens */
    int all_in_place;   /* every rank did: the headers go through rank 0's file too */
    int send_tiles;     /* every rank sends its tile, as between nodes (for the tests) */
    int frame;          /* frames gathered: which screen is next */
} gather_ctx;

/* Prepares gathering to rank 0 of comm onto a width x height screen, with
 * lattice[L] the pixel lattice of local ID L, L = 0 .. members - 1. The tiles
 * of the ranks that share a local ID must not overlap (binary swap's do not):
 * that bounds rank 0's buffer by the screen. Allocates once; not collective. */
int gather_init(gather_ctx *ctx, MPI_Comm comm, int width, int height,
                const ivr_pixel_lattice *lattice, int members, ivr_err *err);
void gather_free(gather_ctx *ctx);

/* What gather_init allocates on rank `rank` of `ranks` (memory model,
 * host/run/memory.h), by the same sizes: the lattices, every rank's header,
 * counts and displacements, one converted row; on rank 0 every compact
 * image's tile and its memory file (two W x H RGB8 screens and two frames'
 * header slots, one cache line a rank); elsewhere its largest tile, and an
 * allowance for the pages of rank 0's screens it writes in place (its
 * share: the screens over the groups). -1 for what gather_init refuses. */
long long gather_buffer_bytes(int rank, int ranks, int width, int height,
                              const ivr_pixel_lattice *lattice, int members);

/* What ctx holds (its own allocations, not the pages of rank 0's screens
 * written in place); 0 for a zeroed or freed context. */
size_t gather_held_bytes(const gather_ctx *ctx);

/* rgb = C + (1 - A) * bg, clamped to [0, 1] (NaN to 0), rounded to nearest
 * ((int)(x * 255 + 0.5)), for the pixels of rectangle r of a premultiplied
 * RGBA float image with `stride` pixels per row; out gets the rectangle's rows
 * packed, 3 bytes a pixel. */
void gather_convert(const float *image, int stride, ivr_rect r, const float bg[3],
                    unsigned char *out);

/* One frame: converts rectangle `region` of this rank's compact image (local
 * ID `local`, pixel (u, v) at image[4 * (v * cw + u)], cw from
 * the lattice's compact width), gathers all tiles to rank 0 with MPI_Gatherv and,
 * there, places every pixel at its screen position in ctx->screen.
 * Collective over ctx->comm. If any rank's tile does not fit its compact
 * image, or the tiles overflow the screen, every rank fails the frame with
 * the same message. */
int gather_run(gather_ctx *ctx, const float *image, int local, ivr_rect region, const float bg[3],
               gather_stats *stats, ivr_err *err);

#endif
