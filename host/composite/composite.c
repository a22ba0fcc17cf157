/* Radix-k compositing with bounding rectangles (docs/design.md: Compositing;
 * Peterka et al. 2009), of which Ma's binary swap is the all-2 case and
 * direct send the one-round case. Each round cuts the region a rank is
 * responsible for into k bands of rows, hands each of its k - 1 partners the
 * piece that partner keeps and blends the k - 1 pieces it gets into its own,
 * front to back, row by row, all k inputs of a round in one pass, in place
 * in its own image.
 *
 * Two transports carry the pieces. Messages (any ranks): only the non-empty
 * pixels of a piece inside the giver's rectangle of non-empty pixels travel,
 * run-length encoded. In place (every rank on one node, each image in the
 * memory composite_image gives): the giver only publishes the rectangle in
 * its memory file, and the receiver blends the giver's pixels straight from
 * the giver's image, skipping its empty pixels, then publishes what the
 * run-length message would have cost; that count is what the giver reports
 * as sent, so bytes are the same either way. No pixel is copied to or from
 * a buffer: on one node copies were most of the time (perf: packing, the
 * kernel's copy between processes, reading the copy back). The ranks wait
 * for each other asleep on counters in those files, not in MPI. The rectangles, messages
 * and blending are composite_image.c's, the two transports
 * composite_transport.c's, the memory base/composite_shared.c's; this file
 * holds the schedules: the rounds, their pieces and partners, the buffers,
 * and the plan that picks the radices. */
#include "composite/composite.h"
#include "composite/composite_image.h"
#include "composite/composite_internal.h"

#include <limits.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "base/clock.h"

/* Each round's message slot: the largest piece of the round's region whole
 * (no message is longer). Also the most runs a piece can hold, the number of
 * partners over all rounds, and the bound: what this rank sends with every
 * piece whole. */
static long long composite_size_slots(composite_ctx *ctx) {
    ivr_rect region = {0, 0, ctx->width, ctx->height};
    long long most = 0;
    ctx->scan_runs = 0;
    ctx->bytes_bound = 0;
    ctx->partners = 0;
    for (int s = 0; s < ctx->rounds; s++) {
        long long piece = 0;
        for (int j = 0; j < ctx->radix[s]; j++) {
            const ivr_rect p = composite_piece(region, ctx->radix[s], j);
            const long long area = ivr_rect_area(p);
            const size_t runs = composite_scan_runs(p.x1 - p.x0, p.y1 - p.y0);
            piece = area > piece ? area : piece;
            ctx->scan_runs = runs > ctx->scan_runs ? runs : ctx->scan_runs;
            if (j != ctx->digit[s])
                ctx->bytes_bound += COMPOSITE_HEADER_BYTES + area * COMPOSITE_PIXEL_BYTES;
        }
        ctx->slot_bytes[s] = COMPOSITE_HEADER_BYTES + piece * COMPOSITE_PIXEL_BYTES;
        most = ctx->slot_bytes[s] > most ? ctx->slot_bytes[s] : most;
        ctx->first_partner[s] = ctx->partners;
        ctx->partners += ctx->radix[s] - 1;
        region = composite_piece(region, ctx->radix[s], ctx->digit[s]);
    }
    return most;
}

/* What every round needs, whichever the transport: a row for blending, the
 * requests of the round with the most partners, the blocks and their
 * cursors and tallies, the rectangles of the in-place transport and its
 * acknowledgements over all rounds. */
static int composite_alloc(composite_ctx *ctx, ivr_err *err) {
    if (composite_size_slots(ctx) > INT_MAX)
        return ivr_fail(err, "composite: image %dx%d is too large for one message", ctx->width,
                        ctx->height);
    int most = 2;
    for (int s = 0; s < ctx->rounds; s++)
        most = ctx->radix[s] > most ? ctx->radix[s] : most;
    const size_t slots = (size_t)most - 1, rows = (size_t)ctx->height;
    ctx->slots = most - 1;
    ctx->acc_row = malloc(4 * (size_t)ctx->width * sizeof *ctx->acc_row);
    ctx->requests = malloc(2 * slots * sizeof *ctx->requests);
    ctx->statuses = malloc(2 * slots * sizeof *ctx->statuses);
    ctx->blocks = malloc(slots * sizeof *ctx->blocks);
    ctx->inputs = malloc(slots * sizeof *ctx->inputs);
    ctx->cursors = malloc(slots * sizeof *ctx->cursors);
    ctx->tallies = malloc(slots * sizeof *ctx->tallies);
    ctx->tally_rows = malloc(2 * slots * rows * sizeof *ctx->tally_rows);
    ctx->seen = malloc((size_t)most);
    if (!ctx->acc_row || !ctx->requests || !ctx->statuses || !ctx->blocks || !ctx->inputs ||
        !ctx->cursors || !ctx->tallies || !ctx->tally_rows || !ctx->seen) {
        composite_free(ctx);
        return ivr_fail(err, "composite: out of memory for %d partners", most - 1);
    }
    for (size_t i = 0; i < slots; i++)
        ctx->tallies[i] = (composite_tally){0,
                                            0,
                                            {0, 0, 0, 0},
                                            ctx->tally_rows + 2 * i * rows,
                                            ctx->tally_rows + (2 * i + 1) * rows};
    return 0;
}

/* The message buffers, made at the first compositing by messages: radix - 1
 * slots of the round's size for the largest round (regions shrink, so this
 * stays about one image) to send and as many to receive, and the runs of
 * one piece. */
static int composite_alloc_messages(composite_ctx *ctx, ivr_err *err) {
    if (ctx->send)
        return 0;
    long long bytes = 0;
    for (int s = 0; s < ctx->rounds; s++) {
        const long long round = (ctx->radix[s] - 1) * ctx->slot_bytes[s];
        bytes = round > bytes ? round : bytes;
    }
    ctx->capacity = (size_t)bytes;
    ctx->send = malloc(ctx->capacity);
    ctx->recv = malloc(ctx->capacity);
    ctx->scan = malloc(3 * ctx->scan_runs * sizeof *ctx->scan + 1);
    if (!ctx->send || !ctx->recv || !ctx->scan) {
        free(ctx->send);
        free(ctx->recv);
        free(ctx->scan);
        ctx->send = ctx->recv = NULL;
        ctx->scan = NULL;
        return ivr_fail(err, "composite: out of memory for two %lld-byte message buffers", bytes);
    }
    return 0;
}

/* Checks the radices against the number of groups and records the digits. */
static int composite_set_rounds(composite_ctx *ctx, int size, const int *radix, int rounds,
                                ivr_err *err) {
    if (rounds < 0 || rounds > COMPOSITE_MAX_ROUNDS || (rounds > 0 && !radix))
        return ivr_fail(err, "composite: %d rounds is not in [0, %d]", rounds,
                        COMPOSITE_MAX_ROUNDS);
    long long product = 1;
    for (int s = 0; s < rounds; s++) {
        if (radix[s] < 2)
            return ivr_fail(err, "composite: round %d has radix %d", s, radix[s]);
        ctx->radix[s] = radix[s];
        ctx->place[s] = (int)product;
        ctx->digit[s] = (int)(ctx->group / product % radix[s]);
        product *= radix[s];
        if (product > size)
            break;
    }
    if (product != size)
        return ivr_fail(err, "composite: the rounds' radices multiply to %lld, not the %d groups",
                        product, size);
    ctx->rounds = rounds;
    return 0;
}

int composite_init(composite_ctx *ctx, MPI_Comm comm, int width, int height, const int *radix,
                   int rounds, ivr_err *err) {
    memset(ctx, 0, sizeof *ctx);
    ctx->shared.fd = -1;
    if (width <= 0 || height <= 0)
        return ivr_fail(err, "composite: image size %dx%d is not positive", width, height);
    int size = 0;
    if (MPI_Comm_size(comm, &size) != MPI_SUCCESS ||
        MPI_Comm_rank(comm, &ctx->group) != MPI_SUCCESS)
        return ivr_fail(err, "composite: cannot query the communicator");
    if (composite_set_rounds(ctx, size, radix, rounds, err))
        return -1;
    ctx->comm = comm;
    ctx->width = width;
    ctx->height = height;
    ctx->region = (ivr_rect){0, 0, width, height};
    for (int s = 0; s < ctx->rounds; s++)
        ctx->region = composite_piece(ctx->region, ctx->radix[s], ctx->digit[s]);
    if (ctx->rounds > 0 && composite_alloc(ctx, err))
        return -1;
    if (ctx->rounds > 0)
        composite_shared_create(&ctx->shared, composite_in_place_bytes(ctx));
    return 0;
}

float *composite_image(composite_ctx *ctx) {
    return ctx->shared.image;
}

void composite_free(composite_ctx *ctx) {
    free(ctx->send);
    free(ctx->recv);
    free(ctx->scan);
    free(ctx->acc_row);
    free(ctx->requests);
    free(ctx->statuses);
    free(ctx->blocks);
    free(ctx->inputs);
    free(ctx->cursors);
    free(ctx->tallies);
    free(ctx->tally_rows);
    free(ctx->seen);
    composite_shared_free(&ctx->shared);
    const composite_shared none = ctx->shared;
    memset(ctx, 0, sizeof *ctx);
    ctx->shared = none;
}

/* Blends the round's received pieces into the kept one, order[0 .. k - 1]
 * front to back; this rank's own pixels stay where they are, at the
 * position of its digit. */
static void composite_blend_round(composite_ctx *ctx, float *image, int s,
                                  const composite_block *in, const int *order) {
    const int k = ctx->radix[s], digit = ctx->digit[s];
    int own = 0, n = 0;
    for (int pos = 0; pos < k; pos++) {
        const int j = order[pos];
        if (j == digit)
            own = pos;
        else
            ctx->inputs[n++] = &in[composite_slot(ctx, s, j)];
    }
    composite_blend_inputs(image, ctx->width, ctx->inputs, n, own, ctx->cursors, ctx->acc_row);
}

/* An order must name each of the round's k digits once. */
static int composite_check_order(composite_ctx *ctx, int s, const int *order, ivr_err *err) {
    const int k = ctx->radix[s];
    memset(ctx->seen, 0, (size_t)k);
    for (int pos = 0; pos < k; pos++) {
        if (order[pos] < 0 || order[pos] >= k || ctx->seen[order[pos]])
            return ivr_fail(err, "composite: round %d order is not a permutation of 0..%d", s,
                            k - 1);
        ctx->seen[order[pos]] = 1;
    }
    return 0;
}

/* Whether this run reads the partners' images in place: all of them could
 * map each other's images (decided together at the first run, so a rank
 * without the memory turns every rank to messages) and this rank passes
 * the image composite_image gave it (as every rank must then). */
static int composite_in_place(composite_ctx *ctx, const float *image) {
    if (ctx->rounds == 0 || !composite_shared_attach(&ctx->shared, ctx->comm))
        return 0;
    return image == ctx->shared.image;
}

int composite_run(composite_ctx *ctx, float *image, ivr_rect bounds, const int *order, int use_bbox,
                  composite_result *res, ivr_err *err) {
    const double t0 = ivr_now();
    if (ctx->rounds > 0 && !order)
        return ivr_fail(err, "composite: no front-to-back order for %d rounds", ctx->rounds);
    const int in_place = composite_in_place(ctx, image);
    if (ctx->rounds > 0 && !in_place && composite_alloc_messages(ctx, err))
        return -1;
    ivr_rect region = {0, 0, ctx->width, ctx->height};
    ivr_rect filled = use_bbox ? ivr_rect_intersect(bounds, region) : region;
    long long bytes = 0;
    const uint32_t base = ctx->sequence;
    composite_block *in = ctx->blocks;
    for (int s = 0; s < ctx->rounds; order += ctx->radix[s++]) {
        const int k = ctx->radix[s];
        if (composite_check_order(ctx, s, order, err))
            return -1;
        const ivr_rect keep = composite_piece(region, k, ctx->digit[s]);
        const uint32_t seq = base + (uint32_t)s + 1;
        if (in_place
                ? composite_exchange_in_place(ctx, s, seq, region, filled, use_bbox, keep, in, err)
                : composite_exchange(ctx, image, s, region, filled, use_bbox, keep, in, &bytes,
                                     err))
            return -1;
        ivr_rect mine = ivr_rect_intersect(filled, keep);
        composite_blend_round(ctx, image, s, in, order);
        if (in_place)
            composite_acknowledge(ctx, s, seq, in, use_bbox);
        for (int slot = 0; slot < k - 1; slot++)
            mine = ivr_rect_union(mine, in[slot].rect);
        filled = use_bbox ? mine : keep;
        region = keep;
    }
    if (in_place) {
        bytes = composite_collect_costs(ctx, base);
        ctx->sequence = base + (uint32_t)ctx->rounds;
    }
    res->region = region;
    res->bounds = filled;
    res->bytes_sent = bytes;
    res->bytes_bound = ctx->bytes_bound;
    res->in_place = in_place;
    res->seconds = ivr_now() - t0;
    return 0;
}

const char *composite_strategy_name(composite_strategy strategy) {
    static const char *const names[] = {"auto", "bswap", "radix-k", "direct-send"};
    return strategy >= COMPOSITE_AUTO && strategy <= COMPOSITE_DIRECT_SEND ? names[strategy] : "?";
}

const char *composite_bound_model(composite_strategy strategy, int groups) {
    if (groups < 2)
        return NULL;
    return composite_effective(strategy, groups) == COMPOSITE_BSWAP ? "Ma et al. 1994"
                                                                    : "Peterka et al. 2009";
}

/* auto, from make bench-composite on the 2-core AMD EPYC (docs/benchmarks.md): with the partners
 * reading each other's images in place, direct send took the least CPU at every G measured, 3 to
 * 16, sparse and dense (one round: one wait for the rectangles, each own pixel read and written
 * once for all G - 1 inputs), and radix-k never less. Above the measured range, where G - 1
 * messages and inputs per rank grow, the rounds of the k-d levels: binary swap for powers of two,
 * else radix-k. */
#define COMPOSITE_AUTO_DIRECT_MAX 16

composite_strategy composite_effective(composite_strategy strategy, int groups) {
    if (strategy != COMPOSITE_AUTO)
        return strategy;
    if (groups == 1)
        return COMPOSITE_BSWAP; /* no rounds: the statistics name binary swap, as for any 2^k */
    if (groups <= COMPOSITE_AUTO_DIRECT_MAX)
        return COMPOSITE_DIRECT_SEND;
    return (groups & (groups - 1)) == 0 ? COMPOSITE_BSWAP : COMPOSITE_RADIX_K;
}

int composite_plan(composite_strategy strategy, int groups, const int *level_radix, int levels,
                   int radix[COMPOSITE_MAX_ROUNDS], int *rounds, ivr_err *err) {
    *rounds = 0;
    strategy = composite_effective(strategy, groups);
    if (strategy == COMPOSITE_DIRECT_SEND) {
        radix[0] = groups;
        *rounds = groups > 1;
        return 0;
    }
    if (levels < 0 || levels > COMPOSITE_MAX_ROUNDS)
        return ivr_fail(err, "composite: %d k-d levels is not in [0, %d]", levels,
                        COMPOSITE_MAX_ROUNDS);
    for (int s = 0; s < levels; s++) {
        if (strategy == COMPOSITE_BSWAP && level_radix[s] != 2)
            return ivr_fail(err,
                            "--composite bswap needs a power-of-two number of groups, not %d; "
                            "use radix-k, direct-send or auto",
                            groups);
        radix[s] = level_radix[s];
    }
    *rounds = levels;
    return 0;
}

int composite_schedule_of(composite_strategy strategy, const ivr_layout *lay,
                          composite_schedule *out, ivr_err *err) {
    int level_radix[IVR_LAYOUT_MAX_BITS];
    int levels = layout_radices(lay->groups, level_radix);
    return composite_plan(strategy, lay->groups, level_radix, levels, out->radix, &out->rounds,
                          err);
}

/* The set-up buffers composite_alloc makes for the slots of the largest
 * radix and `rows` rows. */
static size_t composite_setup_bytes(const composite_ctx *ctx, size_t slots) {
    const size_t rows = (size_t)ctx->height;
    return 4 * (size_t)ctx->width * sizeof(float) + 2 * slots * sizeof(MPI_Request) +
           2 * slots * sizeof(MPI_Status) + slots * sizeof(composite_block) +
           slots * sizeof(const composite_block *) + slots * sizeof(composite_cursor) +
           slots * sizeof(composite_tally) + 2 * slots * rows * sizeof(int32_t) + (slots + 1);
}

/* The in-place transport: the image's memory file (its control words
 * after the image) and the partners' addresses once attached. */
static size_t composite_file_bytes(const composite_ctx *ctx, int groups) {
    return composite_shared_file_bytes(composite_in_place_bytes(ctx)) +
           (size_t)groups * sizeof(const float *);
}

long long composite_buffer_bytes(int group, int groups, int width, int height, const int *radix,
                                 int rounds) {
    composite_ctx c;
    memset(&c, 0, sizeof c);
    c.group = group, c.width = width, c.height = height;
    if (width <= 0 || height <= 0 || group < 0 || group >= groups ||
        composite_set_rounds(&c, groups, radix, rounds, NULL))
        return -1;
    if (c.rounds == 0) /* nothing to composite: the caller's own image */
        return (long long)(4 * (size_t)width * height * sizeof(float));
    if (composite_size_slots(&c) > INT_MAX)
        return -1;
    int most = 2;
    long long messages = 0;
    for (int s = 0; s < c.rounds; s++) {
        most = c.radix[s] > most ? c.radix[s] : most;
        const long long round = (c.radix[s] - 1) * c.slot_bytes[s];
        messages = round > messages ? round : messages;
    }
    /* Messages: send and receive, and the runs of one piece. In place the
     * partners' pages this rank reads over all rounds are fewer than the
     * two buffers (regions shrink at least by half a round). */
    messages = 2 * messages + (long long)(3 * c.scan_runs * sizeof(int32_t) + 1);
    return (long long)(composite_setup_bytes(&c, (size_t)most - 1) +
                       composite_file_bytes(&c, groups)) +
           messages;
}

size_t composite_held_bytes(const composite_ctx *ctx) {
    if (ctx->rounds == 0)
        return 0;
    size_t bytes = composite_setup_bytes(ctx, (size_t)ctx->slots) + 2 * ctx->capacity +
                   (ctx->scan ? 3 * ctx->scan_runs * sizeof(int32_t) + 1 : 0);
    if (ctx->shared.image)
        bytes += composite_shared_file_bytes(ctx->shared.bytes);
    return bytes + (ctx->shared.peer ? (size_t)ctx->shared.size * sizeof(const float *) : 0);
}
