/* Compositing (docs/design.md: Compositing): radix-k rounds (Peterka et al.
 * 2009) with bounding rectangles, over the ranks that share a local ID; with
 * every radix 2 it is Ma's binary swap. Plain data in, plain data out: the
 * renderer hands over a compact partial image and the front-to-back order of
 * each round; the rank gets back the finished rectangle it owns.
 * composite.c implements it, but for the two pixel helpers at its end
 * (composite_bounds, composite_reference), which are composite_image.c's. */
#ifndef IVR_COMPOSITE_H
#define IVR_COMPOSITE_H

#include <mpi.h>
#include <stddef.h>
#include <stdint.h>

#include "base/composite_shared.h"
#include "base/error.h"
#include "base/geometry.h"
#include "plan/layout.h"

/* Round s of radix k = radix[s] cuts the rank's current region into k
 * bands of whole rows (piece j: rows [lo + floor(j * n / k), lo + floor((j +
 * 1) * n / k)) of the region's n rows; columns instead where the region has
 * fewer than k rows), keeps the piece of its own digit and sends each of
 * the k - 1 partners the piece that partner keeps.
 * A message starts with a header of four int32, a rectangle x0 y0 x1 y1
 * (all zero when nothing follows); its length tells which of two forms the
 * rest has:
 *   whole: HEADER + PIXEL * |rectangle|: every pixel of the rectangle, row
 *     by row, 4 floats each;
 *   runs: HEADER + PIXEL * pixels + RUN * runs + COUNT: the pixels of the
 *     runs one after another, then the runs, an int32 pair each (the
 *     position of the run's first pixel in the rectangle's row-major order,
 *     and its length; a run that reaches the end of a row goes on at the
 *     start of the next), then the number of runs, int32.
 * use_bbox = 0 sends each piece given away whole, so a rank sends exactly
 *   sum over rounds s, pieces p given away at s of (HEADER + PIXEL * |p|),
 * which for binary swap is Ma's sum over s of (HEADER + PIXEL * |half given
 * at s|) and for radix-k and direct send the count of Peterka et al. 2009;
 * composite_result.bytes_bound is that sum for the rank.
 * use_bbox = 1 sends the non-empty pixels of (own rectangle) ∩ (piece given
 * away) as runs, the rectangle being the tight one around them, or that
 * rectangle whole where that is no longer (it is then full but for at most
 * one pixel). No message is longer than the whole piece, so a rank sends at
 * most bytes_bound. A pixel is empty when all four channels are zero. */
#define COMPOSITE_HEADER_BYTES 16
#define COMPOSITE_PIXEL_BYTES 16
#define COMPOSITE_RUN_BYTES 8
#define COMPOSITE_COUNT_BYTES 4

/* Most rounds: the prime factors of fewer than 2^31 groups. */
#define COMPOSITE_MAX_ROUNDS 30

/* Set-up state, reused frame after frame: the communicator (not owned), this
 * rank's group ID (its rank in comm), the rounds and their radices, the
 * compact image size, the rectangle this rank finishes (fixed by the size,
 * the radices and the group), the image partners may read in place, and
 * the scratch buffers for one round's outgoing and incoming pieces.
 * Read-only for callers. */
typedef struct {
    MPI_Comm comm;
    int group;
    int rounds;                      /* with all radices 2, log2(groups) */
    int radix[COMPOSITE_MAX_ROUNDS]; /* round 0 first */
    /* Partner j of round s is group + (j - digit[s]) * place[s]; digit[s] is
     * this group's piece in round s. */
    int place[COMPOSITE_MAX_ROUNDS], digit[COMPOSITE_MAX_ROUNDS];
    int width, height;
    ivr_rect region; /* what composite_run leaves finished */
    /* Messages: round s uses radix[s] - 1 slots of slot_bytes[s] each in
     * send and recv (capacity bytes each, made at the first run by
     * messages); slots = the largest radix - 1. */
    unsigned char *send, *recv;
    size_t capacity;
    long long slot_bytes[COMPOSITE_MAX_ROUNDS];
    int slots;
    int partners;                            /* over all rounds: sum of radix[s] - 1 */
    int first_partner[COMPOSITE_MAX_ROUNDS]; /* partners in the rounds before s */
    uint32_t sequence;     /* in place: rounds done over all frames (composite.c) */
    long long bytes_bound; /* what use_bbox = 0 sends: the bound on what this rank sends */
    int32_t *scan;         /* the runs of the piece being packed: scan_runs triples */
    size_t scan_runs;
    float *acc_row;                 /* a row of the image: inputs in front of this rank's pixels */
    MPI_Request *requests;          /* receives, then sends: 2 * slots */
    MPI_Status *statuses;           /* the same */
    struct composite_block *blocks; /* a round's pieces from the partners, one per slot */
    const struct composite_block **inputs; /* the blocks of a round in blending order */
    struct composite_cursor_s *cursors;    /* one per slot, for blending */
    struct composite_tally *tallies;       /* one per slot: in place, what a piece costs */
    int32_t *tally_rows;                   /* their rows: 2 * height per slot */
    unsigned char *seen;                   /* radix bytes: checks an order is a permutation */
    composite_shared shared;               /* composite_image's memory, the partners' images */
} composite_ctx;

/* One frame's outcome on this rank. */
typedef struct {
    ivr_rect region;       /* the finished part of the compact image this rank holds */
    ivr_rect bounds;       /* inside region, holds every non-empty pixel of it */
    long long bytes_sent;  /* headers + pixels (+ run tables) this rank sent, this frame */
    long long bytes_bound; /* the most it can send: whole pieces (Ma; Peterka et al. 2009) */
    int in_place;          /* 1: the partners read the pixels in place, 0: messages */
    double seconds;        /* wall time of composite_run */
} composite_result;

/* Prepares compositing of width x height compact images over comm, whose rank
 * is the group ID, in `rounds` rounds of radix[0], radix[1], ... (each >= 2,
 * their product the size of comm; layout_rounds gives them). Group IDs are
 * mixed-radix numbers, round 0's digit least significant. Allocates the
 * scratch buffers once. */
int composite_init(composite_ctx *ctx, MPI_Comm comm, int width, int height, const int *radix,
                   int rounds, ivr_err *err);
/* Local (not collective): every rank may free at any time. */
void composite_free(composite_ctx *ctx);

/* Memory for this rank's width x height partial image (4 floats a pixel)
 * that the partners on this node can read in place, or NULL (one group, or
 * no such memory here). Rendering into it and passing it to composite_run
 * saves copying pixels into and out of messages; it belongs to ctx and is
 * gone after composite_free. */
float *composite_image(composite_ctx *ctx);

/* The rounds, in place. image: the compact partial image, premultiplied RGBA
 * float, pixel (u, v) at image[4 * (v * width + u)]. bounds: a rectangle
 * outside which every pixel is (0, 0, 0, 0) (the renderer's footprint; see
 * composite_bounds to scan for it); ignored when use_bbox = 0.
 * order: for each round s in turn, its radix[s] digits front to back
 * (radix[0] + radix[1] + ... ints; layout_composite_order gives them); all
 * partners of a round pass the same. May be NULL with one group. Each pixel
 * is blended as acc = 0, then acc = acc + (1 - acc.a) * p for the partners'
 * pixels p in that order (for radix 2 that is one `over`, computed in place).
 * use_bbox = 1 sends only the non-empty pixels of each piece, in runs inside
 * Ma's rectangles; 0 sends whole pieces; the image is bit-identical either
 * way. Every rank of comm passes the same use_bbox.
 * On return, image holds the finished pixels inside res->region; the rest of
 * image is scratch. Collective over ctx->comm. Either every rank passes the
 * image composite_image gave it, or every rank passes memory of its own: in
 * the first case the partners read each other's pixels in place if all of
 * them run on one node (the first such run maps the images, collectively),
 * and exchange messages otherwise; with own memory they exchange messages.
 * The pixels, the bytes and everything in res but in_place are the same
 * either way. */
int composite_run(composite_ctx *ctx, float *image, ivr_rect bounds, const int *order, int use_bbox,
                  composite_result *res, ivr_err *err);

/* What composite_init and composite_run allocate on the rank of group
 * `group` of `groups` for width x height compact images and these rounds
 * (memory model, host/run/memory.h), computed by the same sizing: the set-up
 * buffers (blending row, requests and statuses, blocks, inputs, cursors,
 * tallies and their rows, the order check), the partial image's memory file
 * with the in-place transport's control words and the partners' addresses,
 * the two message buffers and the runs of one piece; with no rounds, the
 * partial image the caller then allocates itself. -1 for a request
 * composite_init refuses. */
long long composite_buffer_bytes(int group, int groups, int width, int height, const int *radix,
                                 int rounds);

/* What ctx holds now, the same parts (the caller's own image excluded). */
size_t composite_held_bytes(const composite_ctx *ctx);

/* The strategies (--composite): which rounds composite_run makes of G groups
 * whose k-d tree has the levels' factors. radix-k: one round per k-d level,
 * deepest first (radices: the factors, smallest first); bswap: the same, and
 * refused unless every factor is 2; direct-send: one round of radix G, every
 * group sends every other its piece of the image; auto: what measured
 * fastest on the development machine (composite_effective). */
typedef enum {
    COMPOSITE_AUTO,
    COMPOSITE_BSWAP,
    COMPOSITE_RADIX_K,
    COMPOSITE_DIRECT_SEND,
} composite_strategy;

/* The strategy that runs for `groups` groups: auto is direct send up to 16
 * groups, then binary swap for a power of two and radix-k otherwise (the
 * table of make bench-composite, composite.c); the others are themselves. */
composite_strategy composite_effective(composite_strategy strategy, int groups);

/* Whose bound composite_result.bytes_bound is for the strategy that runs
 * for `groups` groups: "Ma et al. 1994" (binary swap), "Peterka et al.
 * 2009" (radix-k, and direct send, its one-round case; with radices 2 it is
 * Ma's), or NULL for one group (nothing is sent). */
const char *composite_bound_model(composite_strategy strategy, int groups);

/* "auto", "bswap", "radix-k", "direct-send". */
const char *composite_strategy_name(composite_strategy strategy);

/* The rounds of `strategy` for `groups` groups whose k-d levels give the
 * radices level_radix[0 .. levels - 1] (deepest first, layout_radices):
 * fills radix[] and *rounds; fails for bswap on other than powers of two. */
int composite_plan(composite_strategy strategy, int groups, const int *level_radix, int levels,
                   int radix[COMPOSITE_MAX_ROUNDS], int *rounds, ivr_err *err);

/* The compositing schedule of one layout: the rounds' radices. Computed once
 * per layout (composite_schedule_of) and read by the frame, the memory
 * model and a series' steps alike. */
typedef struct {
    int radix[COMPOSITE_MAX_ROUNDS];
    int rounds;
} composite_schedule;

/* composite_plan over the k-d levels of lay (layout_radices). */
int composite_schedule_of(composite_strategy strategy, const ivr_layout *lay,
                          composite_schedule *out, ivr_err *err);

/* The smallest rectangle holding every non-empty pixel of image (one with a
 * non-zero channel); empty if there is none. For callers that do not know
 * their footprint. */
ivr_rect composite_bounds(const float *image, int width, int height);

/* The serial reference: out = images[order[0]] over images[order[1]] over ...
 * (front to back), each image `pixels` premultiplied RGBA float pixels. */
void composite_reference(float *out, const float *const *images, const int *order, int count,
                         size_t pixels);

#endif
