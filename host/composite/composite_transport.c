/* The two transports that carry one compositing round's pieces
 * (docs/design.md: Compositing; the schedules in composite.c choose the
 * pieces and partners). Messages: MPI point-to-point, the pixels packed
 * as composite.h's formats. In place: the partners read each other's
 * images from their memory files (base/composite_shared.h), and the
 * protocol is the control words after each image: the rectangle each
 * partner may read, a round sequence when the pixels are ready and one
 * when the partner's have been read, and what reading them would have
 * cost as a message (so that bytes are the same either way). The ranks
 * wait for each other asleep on those counters, not in MPI. Only
 * compositing speaks this protocol: gather's screens have counters of
 * their own (output/gather.c). */
#include <mpi.h>
#include <stdint.h>
#include <string.h>

#include "composite/composite_internal.h"

#define COMPOSITE_TAG 7100 /* + round: a message of pixels */

int composite_exchange(composite_ctx *ctx, const float *image, int s, ivr_rect region,
                       ivr_rect filled, int use_bbox, ivr_rect keep, composite_block *in,
                       long long *bytes_sent, ivr_err *err) {
    const int k = ctx->radix[s];
    MPI_Request *req = ctx->requests;
    for (int slot = 0; slot < k - 1; slot++)
        MPI_Irecv(ctx->recv + slot * ctx->slot_bytes[s], (int)ctx->slot_bytes[s], MPI_BYTE,
                  composite_partner(ctx, s, composite_slot_digit(ctx, s, slot)), COMPOSITE_TAG + s,
                  ctx->comm, &req[slot]);
    for (int t = 1; t < k; t++) { /* the next digits first: partners' sends interleave */
        const int j = (ctx->digit[s] + t) % k, slot = composite_slot(ctx, s, j);
        const ivr_rect give = composite_piece(region, k, j);
        const ivr_rect out = use_bbox ? ivr_rect_intersect(filled, give) : give;
        unsigned char *buf = ctx->send + slot * ctx->slot_bytes[s];
        composite_scan scan = {ctx->scan, ctx->scan_runs};
        const size_t len = use_bbox ? composite_pack_runs(&scan, buf, image, ctx->width, out)
                                    : composite_pack_block(buf, image, ctx->width, out);
        MPI_Isend(buf, (int)len, MPI_BYTE, composite_partner(ctx, s, j), COMPOSITE_TAG + s,
                  ctx->comm, &req[k - 1 + slot]);
        *bytes_sent += (long long)len;
    }
    MPI_Status *st = ctx->statuses;
    if (MPI_Waitall(2 * (k - 1), req, st) != MPI_SUCCESS)
        return ivr_fail(err, "composite: round %d exchange among %d groups failed", s, k);
    for (int slot = 0; slot < k - 1; slot++) {
        int got = 0;
        if (MPI_Get_count(&st[slot], MPI_BYTE, &got) != MPI_SUCCESS)
            return ivr_fail(err, "composite: round %d exchange among %d groups failed", s, k);
        if (composite_unpack(ctx->recv + slot * ctx->slot_bytes[s], got, keep, &in[slot], err))
            return -1;
    }
    return 0;
}

/* The in-place transport's words, after each rank's image in its memory
 * file, written only by that rank and read by its partners: the round
 * sequence its pixels are ready for and the one it has read its partners'
 * pixels for (counted over all frames: frame f's round s is f * rounds + s
 * + 1), then, per partner over all rounds, the rectangle of this rank's
 * image that partner reads and what this rank counted for that partner's
 * pixels. */
typedef struct {
    _Atomic uint32_t ready;
    uint32_t pad0[15]; /* each counter in a cache line of its own */
    _Atomic uint32_t read;
    uint32_t pad1[15];
} composite_control;

static size_t composite_control_offset(const composite_ctx *ctx) {
    const size_t image = 4 * (size_t)ctx->width * ctx->height * sizeof(float);
    return (image + 63) / 64 * 64;
}

static size_t composite_control_bytes(const composite_ctx *ctx) {
    return sizeof(composite_control) +
           (size_t)ctx->partners * (4 * sizeof(int32_t) + sizeof(int64_t));
}

size_t composite_in_place_bytes(const composite_ctx *ctx) {
    return composite_control_offset(ctx) + composite_control_bytes(ctx);
}

/* Rank q's control block (this rank's own, writable, when q is its group). */
static composite_control *composite_control_of(const composite_ctx *ctx, int q) {
    return (composite_control *)((unsigned char *)ctx->shared.peer[q] +
                                 composite_control_offset(ctx));
}

static int32_t *composite_control_rect(composite_control *c, int index) {
    return (int32_t *)(c + 1) + 4 * index;
}

static int64_t *composite_control_cost(const composite_ctx *ctx, composite_control *c, int index) {
    return (int64_t *)(composite_control_rect(c, ctx->partners)) + index;
}

/* Where this rank is in the list of partner `slot`'s partners in round s:
 * the index of its entries in that partner's control block. */
static int composite_index_at_partner(const composite_ctx *ctx, int s, int slot) {
    const int theirs = composite_slot_digit(ctx, s, slot), mine = ctx->digit[s];
    return ctx->first_partner[s] + (mine < theirs ? mine : mine - 1);
}

int composite_exchange_in_place(composite_ctx *ctx, int s, uint32_t seq, ivr_rect region,
                                ivr_rect filled, int use_bbox, ivr_rect keep, composite_block *in,
                                ivr_err *err) {
    const int k = ctx->radix[s];
    composite_control *own = composite_control_of(ctx, ctx->group);
    for (int slot = 0; slot < k - 1; slot++) {
        const ivr_rect give = composite_piece(region, k, composite_slot_digit(ctx, s, slot));
        const ivr_rect out = use_bbox ? ivr_rect_intersect(filled, give) : give;
        const int32_t r[4] = {out.x0, out.y0, out.x1, out.y1};
        memcpy(composite_control_rect(own, ctx->first_partner[s] + slot), r, sizeof r);
    }
    composite_shared_raise(&own->ready, seq);
    for (int slot = 0; slot < k - 1; slot++) {
        const int partner = composite_partner(ctx, s, composite_slot_digit(ctx, s, slot));
        composite_control *theirs = composite_control_of(ctx, partner);
        composite_shared_wait(&theirs->ready, seq);
        int32_t g[4];
        memcpy(g, composite_control_rect(theirs, composite_index_at_partner(ctx, s, slot)),
               sizeof g);
        const ivr_rect r = {g[0], g[1], g[2], g[3]};
        if (!ivr_rect_empty(r) && !ivr_rect_inside(r, keep))
            return ivr_fail(err,
                            "composite: round %d partner's rectangle [%d,%d)x[%d,%d) is not "
                            "in this rank's piece",
                            s, r.x0, r.x1, r.y0, r.y1);
        in[slot] = (composite_block){ivr_rect_empty(r) ? (ivr_rect){0, 0, 0, 0} : r,
                                     NULL,
                                     0,
                                     ctx->shared.peer[partner],
                                     ctx->width,
                                     use_bbox ? &ctx->tallies[slot] : NULL};
    }
    return 0;
}

void composite_acknowledge(composite_ctx *ctx, int s, uint32_t seq, composite_block *in,
                           int use_bbox) {
    composite_control *own = composite_control_of(ctx, ctx->group);
    for (int slot = 0; slot < ctx->radix[s] - 1; slot++) {
        ivr_rect tight = in[slot].rect;
        *composite_control_cost(ctx, own, ctx->first_partner[s] + slot) =
            use_bbox
                ? composite_tally_bytes(in[slot].tally, in[slot].rect, &tight)
                : COMPOSITE_HEADER_BYTES + COMPOSITE_PIXEL_BYTES * ivr_rect_area(in[slot].rect);
        in[slot].rect = tight;
    }
    composite_shared_raise(&own->read, seq);
}

long long composite_collect_costs(composite_ctx *ctx, uint32_t base) {
    long long bytes = 0;
    for (int s = 0; s < ctx->rounds; s++)
        for (int slot = 0; slot < ctx->radix[s] - 1; slot++) {
            const int partner = composite_partner(ctx, s, composite_slot_digit(ctx, s, slot));
            composite_control *theirs = composite_control_of(ctx, partner);
            composite_shared_wait(&theirs->read, base + (uint32_t)s + 1);
            bytes += *composite_control_cost(ctx, theirs, composite_index_at_partner(ctx, s, slot));
        }
    return bytes;
}
