/* What the schedules (composite.c) and the transports
 * (composite_transport.c) of compositing share (docs/design.md:
 * Compositing), private to host/composite/: how a round cuts a region into
 * pieces and who the partners are, and the two ways one round's pieces
 * travel. */
#ifndef IVR_COMPOSITE_INTERNAL_H
#define IVR_COMPOSITE_INTERNAL_H

#include <stddef.h>
#include <stdint.h>

#include "composite/composite.h"
#include "composite/composite_image.h"

/* A region is cut into bands of whole rows, each contiguous in memory (the
 * paper's §3.7 alternates the axis; rows read and write as long runs, which
 * made the rounds about twice as fast here, and are what IceT cuts too);
 * into strips of columns only when it has fewer rows than pieces. */
static inline int composite_split_x(ivr_rect r, int k) {
    return r.y1 - r.y0 < k && r.x1 - r.x0 >= k;
}

/* Piece j of k of region r: [lo + floor(j * n / k), lo + floor((j + 1) * n /
 * k)) of its n rows (or columns). For k = 2 the low half (top) has the floor
 * of the length. */
static inline ivr_rect composite_piece(ivr_rect r, int k, int j) {
    if (composite_split_x(r, k)) {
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

/* The partner that holds piece j in round s. */
static inline int composite_partner(const composite_ctx *ctx, int s, int j) {
    return ctx->group + (j - ctx->digit[s]) * ctx->place[s];
}

/* The message slot of the partner with digit j (j != own digit). */
static inline int composite_slot(const composite_ctx *ctx, int s, int j) {
    return j < ctx->digit[s] ? j : j - 1;
}

/* The digit of the partner in message slot `slot`. */
static inline int composite_slot_digit(const composite_ctx *ctx, int s, int slot) {
    return slot < ctx->digit[s] ? slot : slot + 1;
}

/* Messages (any ranks): sends every partner the pixels of `filled` in the
 * piece it keeps, and receives each partner's block for the piece `keep`
 * this rank keeps, in[slot]; adds what it sent to *bytes_sent. */
int composite_exchange(composite_ctx *ctx, const float *image, int s, ivr_rect region,
                       ivr_rect filled, int use_bbox, ivr_rect keep, composite_block *in,
                       long long *bytes_sent, ivr_err *err);

/* In place (every rank's image in the memory composite_image gives, all
 * attached): the bytes of this rank's memory file, the image and then the
 * transport's control words after it. */
size_t composite_in_place_bytes(const composite_ctx *ctx);

/* In place, round s with sequence seq: publishes, for every partner, which
 * rectangle of this rank's image holds the pixels of `filled` in the piece
 * that partner keeps, and that they are ready; waits until each partner's
 * are, and makes in[slot] its pixels of `keep`, read in place and counted
 * when use_bbox. */
int composite_exchange_in_place(composite_ctx *ctx, int s, uint32_t seq, ivr_rect region,
                                ivr_rect filled, int use_bbox, ivr_rect keep, composite_block *in,
                                ivr_err *err);

/* In place, after blending round s: records what each partner's pixels
 * would have cost as a message, for that partner to read, and that they
 * have been read; the tight rectangles replace the declared ones, as a
 * message's header would. */
void composite_acknowledge(composite_ctx *ctx, int s, uint32_t seq, composite_block *in,
                           int use_bbox);

/* In place, after the last round: waits until every partner of every round
 * has read this rank's pixels (base + s + 1 is round s's sequence); what
 * they counted is what this rank sent. */
long long composite_collect_costs(composite_ctx *ctx, uint32_t base);

#endif
