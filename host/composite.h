/* Compositing (DESIGN.md, Compositing): Ma's binary swap with bounding
 * rectangles, over the ranks that share a local ID. Plain data in, plain data
 * out: the renderer hands over a compact partial image and the front/back
 * order of each stage; the rank gets back the finished rectangle it owns. */
#ifndef IVR_COMPOSITE_H
#define IVR_COMPOSITE_H

#include <mpi.h>
#include <stddef.h>
#include <stdint.h>

#include "error.h"

/* A half-open pixel rectangle [x0, x1) x [y0, y1) of a compact image;
 * empty when x0 >= x1 or y0 >= y1. */
typedef struct {
    int x0, y0, x1, y1;
} composite_rect;

/* What one stage's message costs. It starts with a header of four int32, a
 * rectangle x0 y0 x1 y1 (all zero when nothing follows).
 * use_bbox = 0: the header is the half given away and its pixels follow
 * whole, row by row, 4 floats each; a rank therefore sends exactly
 *   sum over stages s of (COMPOSITE_HEADER_BYTES + COMPOSITE_PIXEL_BYTES * |half given away at s|).
 * use_bbox = 1: the header is the tight rectangle of the non-empty pixels in
 * (own rectangle) ∩ (half given away); then, per row of it, an int32 pair
 * [x0, x1) between the row's first and last non-empty pixel; then those
 * pixels, row by row: HEADER + SPAN * rows + PIXEL * pixels in spans.
 * A pixel is empty when all four channels are zero. */
#define COMPOSITE_HEADER_BYTES 16
#define COMPOSITE_SPAN_BYTES 8
#define COMPOSITE_PIXEL_BYTES 16

/* Set-up state, reused frame after frame: the communicator (not owned), this
 * rank's group ID (its rank in comm), the number of stages, the compact image
 * size, the rectangle this rank finishes (fixed by the size and the group),
 * and the scratch buffers for one stage's outgoing and incoming message.
 * Read-only for callers. */
typedef struct {
    MPI_Comm comm;
    int group;
    int stages; /* log2(groups) */
    int width, height;
    composite_rect region; /* what composite_run leaves finished */
    unsigned char *send, *recv;
    size_t capacity; /* bytes of each message buffer */
    int32_t *spans;  /* a span per image row */
} composite_ctx;

/* One frame's outcome on this rank. */
typedef struct {
    composite_rect region; /* the finished part of the compact image this rank holds */
    composite_rect bounds; /* inside region, holds every non-empty pixel of it */
    long long bytes_sent;  /* headers + pixels this rank sent, this frame */
    double seconds;        /* wall time of composite_run */
} composite_result;

/* Prepares compositing of width x height compact images over comm, whose size
 * must be a power of two (the groups) and whose rank is the group ID.
 * Allocates the scratch buffers once. */
int composite_init(composite_ctx *ctx, MPI_Comm comm, int width, int height, ivr_err *err);
void composite_free(composite_ctx *ctx);

/* Binary swap, in place. image: the compact partial image, premultiplied RGBA
 * float, pixel (u, v) at image[4 * (v * width + u)]. bounds: a rectangle
 * outside which every pixel is (0, 0, 0, 0) (the renderer's footprint; see
 * composite_bounds to scan for it); ignored when use_bbox = 0.
 * front_low[s], s = 0 .. stages - 1: 1 if, at stage s, the groups whose bit s
 * is 0 are in front of those whose bit s is 1, for the k-d node that is the
 * common ancestor of this group and its stage-s partner (both partners pass
 * the same value); may be NULL with one group.
 * use_bbox = 1 sends only the non-empty part of each half (Ma's rectangles,
 * cut to row spans); 0 sends whole halves; the image is bit-identical either
 * way. Every rank of comm passes the same use_bbox.
 * On return, image holds the finished pixels inside res->region; the rest of
 * image is scratch. Collective over ctx->comm. */
int composite_run(composite_ctx *ctx, float *image, composite_rect bounds, const int *front_low,
                  int use_bbox, composite_result *res, ivr_err *err);

/* The smallest rectangle holding every non-empty pixel of image (one with a
 * non-zero channel); empty if there is none. For callers that do not know
 * their footprint. */
composite_rect composite_bounds(const float *image, int width, int height);

/* The serial reference: out = images[order[0]] over images[order[1]] over ...
 * (front to back), each image `pixels` premultiplied RGBA float pixels. */
void composite_reference(float *out, const float *const *images, const int *order, int count,
                         size_t pixels);

/* Rectangle helpers, shared with gather and the tests. */
static inline int composite_rect_empty(composite_rect r) {
    return r.x0 >= r.x1 || r.y0 >= r.y1;
}

static inline long long composite_rect_area(composite_rect r) {
    return composite_rect_empty(r) ? 0 : (long long)(r.x1 - r.x0) * (r.y1 - r.y0);
}

#endif
