/* The image layer of compositing, shared by the schedules in composite.c and
 * the transports in composite_transport.c: rectangles, the messages (the formats composite.h
 * documents: a whole rectangle, or the runs of its active pixels) and blending received messages
 * into the partial image without expanding their empty pixels. Internal to the compositing stage;
 * pure, no MPI. */
#ifndef IVR_COMPOSITE_IMAGE_H
#define IVR_COMPOSITE_IMAGE_H

#include <stddef.h>
#include <stdint.h>

#include "composite/composite.h"

/* What the runs of a block read in place would cost as a message, counted
 * while it is blended: active pixels, runs within rows, their tight
 * rectangle, and per row of the block its first active column and the end
 * of its last run (-1: none), which tell where runs join across rows. */
typedef struct composite_tally {
    long long active, row_runs;
    ivr_rect tight;
    int32_t *first, *end; /* one per row of the block's rectangle */
} composite_tally;

/* A partner's pixels for one round. From a message (stride 0), as
 * composite_unpack reads it: every pixel of rect row by row (runs == NULL)
 * or the pixels of its nruns runs one after another; run i is the
 * runs[2i + 1] pixels from position runs[2i] of rect in row-major order,
 * increasing, disjoint, and a run may continue from one row into the next.
 * In place (stride > 0): the pixels of rect in the partner's own image,
 * `stride` pixels a row, pixel (0, 0) at `pixels`; their runs are found as
 * they are read, empty pixels skipped, and counted in *tally if non-NULL. */
struct composite_block {
    ivr_rect rect;
    const int32_t *runs; /* start, length pairs; NULL for a whole rectangle */
    int nruns;
    const float *pixels;
    int stride;
    composite_tally *tally;
};
typedef struct composite_block composite_block;

/* Scratch for composite_pack_runs: the runs of one piece, found while it is
 * scanned, as (row, first column, end column) triples. */
typedef struct {
    int32_t *runs;
    size_t capacity; /* triples */
} composite_scan;

/* The most runs a w x h piece can hold: ceil(w / 2) in each row. */
static inline size_t composite_scan_runs(int w, int h) {
    return w > 0 && h > 0 ? (size_t)h * (size_t)((w + 1) / 2) : 0;
}

/* A message of every pixel of r (use_bbox = 0) into buf; returns its bytes. */
size_t composite_pack_block(unsigned char *buf, const float *image, int width, ivr_rect r);

/* A message of the non-empty pixels of r (use_bbox = 1) into buf, which
 * holds at least COMPOSITE_HEADER_BYTES + COMPOSITE_PIXEL_BYTES * |r| bytes:
 * the runs of those pixels, or the tight rectangle around them whole where
 * that is no longer. Reads each pixel of r once (twice in the rare case of
 * a rectangle with one empty pixel between two runs); scan holds at least
 * composite_scan_runs of r's size. Returns the message's bytes. */
size_t composite_pack_runs(composite_scan *scan, unsigned char *buf, const float *image, int width,
                           ivr_rect r);

/* Reads a received message of `bytes` bytes (its length tells the format);
 * fails unless it describes pixels inside keep and exactly as many bytes as
 * arrived. */
int composite_unpack(const unsigned char *buf, int bytes, ivr_rect keep, composite_block *in,
                     ivr_err *err);

/* Walks a block row by row: the run it is in, the pixels of that run it
 * has used, where the next pixel is. */
typedef struct composite_cursor_s {
    const composite_block *b;
    int run;
    long long used;
    const float *pixels;
} composite_cursor;

/* Blends one round's inputs into image (width pixels a row) front to back:
 * in[0 .. count - 1] are the received blocks in their order, and the rank's
 * own pixels, which are image itself, come between in[own - 1] and in[own].
 * Each pixel becomes acc = 0, then acc = acc + (1 - acc.a) * p for the
 * inputs' pixels p in order, an input's empty pixels skipped (they change
 * nothing). Row by row, so that a row stays in cache while every input
 * meets it; in place, except that with two or more inputs in front of the
 * own pixels those are first accumulated in acc_row (scratch of width
 * pixels). Only pixels of the blocks' rectangles are touched. cursors:
 * scratch, count of them. */
void composite_blend_inputs(float *image, int width, const composite_block *const *in, int count,
                            int own, composite_cursor *cursors, float *acc_row);

/* The bytes of the message that composite_pack_runs would make of the
 * pixels a tally counted in a block with rectangle rect, and their tight
 * rectangle. */
long long composite_tally_bytes(const composite_tally *t, ivr_rect rect, ivr_rect *tight);

#endif
