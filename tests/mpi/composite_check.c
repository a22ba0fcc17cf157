/* MPI check of compositing and gathering (host/composite/composite.c, host/output/gather.c).
 * Run with mpirun -np N for any N up to 64. The groups are composited in the
 * radix-k rounds of layout_radices (binary swap for powers of two). Every
 * rank makes the same random partial images (one per group), so each can
 * build the references itself:
 *   - the rounds equal the serial front-to-back composite (within 1e-6) and,
 *     bit for bit, a tree composite that blends groups as the rounds do;
 *   - use_bbox on and off give bit-identical pixels; with it off every rank
 *     sends exactly sum over rounds and pieces given away of 16 bytes of
 *     header + 16 bytes per pixel (for binary swap: of the half it gives
 *     away at each stage), and with it on
 *     exactly what this file's own model of Ma's rectangles and row spans
 *     predicts; the final bounds hold every non-empty pixel;
 *   - the finished rectangles tile the compact image (sizes even, odd, tall,
 *     and smaller than the number of ranks);
 *   - gather + rearrange with 1x1, 2x1 and 2x2 pixel lattices rebuild the image
 *     that converting the tree composite of the full-screen images gives,
 *     tiles written in place into rank 0's screen and tiles sent, two frames
 *     each; a bad tile fails every rank alike either way;
 *   - converting to RGB8 rounds and clamps chosen values exactly.
 * Prints one line per check; exits non-zero if any failed. */
#include "mpi_check.h"
#include "composite/composite.h"
#include "output/gather.h"
#include "plan/layout.h"

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAX_GROUPS 64
#define MAX_ROUNDS 6 /* 2^6 = 64 */

static float rng_unit(uint64_t *s) {
    return (float)(rng_next(s) >> 40) * (1.0f / 16777216.0f);
}

static int rng_int(uint64_t *s, int n) {
    return (int)(rng_next(s) % (uint64_t)n);
}

static float *alloc_image(int w, int h) {
    float *img = calloc(4 * (size_t)w * h, sizeof *img);
    if (!img) {
        fprintf(stderr, "out of memory\n");
        MPI_Abort(MPI_COMM_WORLD, 2);
    }
    return img;
}

/* A partial image: transparent except a random non-empty rectangle of random
 * premultiplied pixels, a tenth of them transparent. Returns the rectangle. */
static ivr_rect make_partial(float *img, int w, int h, uint64_t seed) {
    memset(img, 0, 4 * (size_t)w * h * sizeof *img);
    ivr_rect r;
    r.x0 = rng_int(&seed, w);
    r.x1 = r.x0 + 1 + rng_int(&seed, w - r.x0);
    r.y0 = rng_int(&seed, h);
    r.y1 = r.y0 + 1 + rng_int(&seed, h - r.y0);
    for (int y = r.y0; y < r.y1; y++)
        for (int x = r.x0; x < r.x1; x++) {
            float *p = img + 4 * ((size_t)y * w + x);
            if (rng_int(&seed, 10) == 0)
                continue;
            p[3] = 0.05f + 0.95f * rng_unit(&seed);
            for (int c = 0; c < 3; c++)
                p[c] = rng_unit(&seed) * p[3];
        }
    return r;
}

/* The rounds of `groups`: their radices, and place[s], the group-ID step
 * between the partners of round s. ok = 0 where the strategy refuses. */
typedef struct {
    int rounds, ok;
    int radix[MAX_ROUNDS], place[MAX_ROUNDS];
    char refusal[IVR_ERR_LEN];
} rounds_model;

static rounds_model model_rounds(int groups, composite_strategy strategy) {
    rounds_model m = {0};
    int level_radix[IVR_LAYOUT_MAX_BITS], radix[COMPOSITE_MAX_ROUNDS];
    ivr_err err = {0};
    int levels = layout_radices(groups, level_radix);
    m.ok = composite_plan(strategy, groups, level_radix, levels, radix, &m.rounds, &err) == 0;
    snprintf(m.refusal, sizeof m.refusal, "%s", err.msg);
    for (int s = 0, place = 1; s < m.rounds; place *= radix[s++]) {
        m.radix[s] = radix[s];
        m.place[s] = place;
    }
    return m;
}

/* The k-d node of round s that group g belongs to. */
static int node_of(const rounds_model *m, int s, int g) {
    return g / (m->place[s] * m->radix[s]);
}

/* perm[s][node]: the front-to-back order of the node's slabs in round s. */
typedef struct {
    int perm[MAX_ROUNDS][MAX_GROUPS][MAX_GROUPS];
} order_model;

/* Random permutations (Fisher-Yates), the same on every rank. */
static void make_orders(order_model *om, const rounds_model *m, int groups, uint64_t seed) {
    for (int s = 0; s < m->rounds; s++)
        for (int node = 0; node < groups / (m->place[s] * m->radix[s]); node++) {
            int *p = om->perm[s][node];
            for (int j = 0; j < m->radix[s]; j++)
                p[j] = j;
            for (int j = m->radix[s] - 1; j > 0; j--) {
                int r = rng_int(&seed, j + 1), t = p[j];
                p[j] = p[r];
                p[r] = t;
            }
        }
}

/* What this group passes to composite_run: its nodes' orders, round by round. */
static void orders_of_group(const order_model *om, const rounds_model *m, int group, int *out) {
    for (int s = 0, n = 0; s < m->rounds; n += m->radix[s++])
        memcpy(out + n, om->perm[s][node_of(m, s, group)], m->radix[s] * sizeof *out);
}

/* The groups in front-to-back order, by walking the k-d tree from its root. */
static void order_groups(const order_model *om, const rounds_model *m, int s, int base, int *out,
                         int *n) {
    if (s < 0) {
        out[(*n)++] = base;
        return;
    }
    for (int pos = 0; pos < m->radix[s]; pos++) {
        int j = om->perm[s][node_of(m, s, base)][pos];
        order_groups(om, m, s - 1, base + j * m->place[s], out, n);
    }
}

/* Round s of the tree composite: for each node of the round, cur[base] =
 * acc where acc = 0, then acc = acc + (1 - acc.a) * cur[slab] front to back,
 * as composite_run blends, so the arithmetic is the rounds'. */
static void tree_stage(float **cur, int groups, const rounds_model *m, int s, const order_model *om,
                       size_t pixels) {
    const int k = m->radix[s], step = m->place[s] * k;
    for (int base = 0; base < groups; base += step) {
        const int *perm = om->perm[s][base / step];
        for (size_t i = 0; i < pixels; i++) {
            float acc[4] = {0, 0, 0, 0};
            for (int pos = 0; pos < k; pos++) {
                const float *p = cur[base + perm[pos] * m->place[s]] + 4 * i;
                const float t = 1.0f - acc[3];
                for (int c = 0; c < 4; c++)
                    acc[c] = acc[c] + t * p[c];
            }
            memcpy(cur[base] + 4 * i, acc, sizeof acc);
        }
    }
}

/* The whole tree composite; the result is in cur[0]. */
static void tree_composite(float **cur, int groups, const rounds_model *m, const order_model *om,
                           size_t pixels) {
    for (int s = 0; s < m->rounds; s++)
        tree_stage(cur, groups, m, s, om, pixels);
}

static int rect_equal(ivr_rect a, ivr_rect b) {
    return a.x0 == b.x0 && a.y0 == b.y0 && a.x1 == b.x1 && a.y1 == b.y1;
}

static int rect_inside(ivr_rect in, ivr_rect out) {
    return ivr_rect_empty(in) ||
           (in.x0 >= out.x0 && in.y0 >= out.y0 && in.x1 <= out.x1 && in.y1 <= out.y1);
}

static ivr_rect rect_meet(ivr_rect a, ivr_rect b) {
    ivr_rect r = {a.x0 > b.x0 ? a.x0 : b.x0, a.y0 > b.y0 ? a.y0 : b.y0, a.x1 < b.x1 ? a.x1 : b.x1,
                  a.y1 < b.y1 ? a.y1 : b.y1};
    return r;
}

static ivr_rect rect_join(ivr_rect a, ivr_rect b) {
    if (ivr_rect_empty(a))
        return b;
    if (ivr_rect_empty(b))
        return a;
    ivr_rect r = {a.x0 < b.x0 ? a.x0 : b.x0, a.y0 < b.y0 ? a.y0 : b.y0, a.x1 > b.x1 ? a.x1 : b.x1,
                  a.y1 > b.y1 ? a.y1 : b.y1};
    return r;
}

static int pixel_empty(const float *p) {
    return p[0] == 0.0f && p[1] == 0.0f && p[2] == 0.0f && p[3] == 0.0f;
}

/* What the message of the non-empty pixels of rectangle r of img costs
 * (composite.h), and the tight rectangle t around them: runs of active
 * pixels in t's row-major order cost 16 + 16 per pixel + 8 per run + 4;
 * t whole, 16 + 16 per pixel of t, is sent where that is no longer. */
static long long run_bytes(const float *img, int w, ivr_rect r, ivr_rect *tight) {
    ivr_rect t = {0, 0, 0, 0};
    for (int y = r.y0; y < r.y1; y++)
        for (int x = r.x0; x < r.x1; x++)
            if (!pixel_empty(img + 4 * ((size_t)y * w + x)))
                t = ivr_rect_empty(t) ? (ivr_rect){x, y, x + 1, y + 1}
                                      : rect_join(t, (ivr_rect){x, y, x + 1, y + 1});
    *tight = t;
    long long active = 0, runs = 0;
    int before = 0; /* the previous pixel in t's row-major order was active */
    for (int y = t.y0; y < t.y1; y++)
        for (int x = t.x0; x < t.x1; x++) {
            const int on = !pixel_empty(img + 4 * ((size_t)y * w + x));
            active += on;
            runs += on && !before;
            before = on;
        }
    if (ivr_rect_empty(t))
        return 16;
    const long long whole = 16 + 16 * ivr_rect_area(t);
    const long long coded = 16 + 16 * active + 8 * runs + 4;
    return whole <= coded ? whole : coded;
}

/* Piece j of k of region r: a band of whole rows, j * n / k rounded down,
 * or a strip of columns when r has fewer than k rows (and k columns). */
static ivr_rect piece_of(ivr_rect r, int k, int j) {
    if (r.y1 - r.y0 < k && r.x1 - r.x0 >= k) {
        const int n = r.x1 - r.x0, x0 = r.x0;
        r.x0 = x0 + j * n / k;
        r.x1 = x0 + (j + 1) * n / k;
    } else {
        const int n = r.y1 - r.y0, y0 = r.y0;
        r.y0 = y0 + j * n / k;
        r.y1 = y0 + (j + 1) * n / k;
    }
    return r;
}

/* The test's own model of the rounds for all groups at once: the split rule
 * and, when bounds is non-NULL, Ma's rectangles (each group sends each
 * partner the non-empty pixels of its rectangle cut to the piece the partner
 * keeps, in runs, and keeps the union of what stays and the tight rectangles
 * of what arrives). cur[] are the groups' images; with bounds they are merged round
 * by round into the tree composite, whose level s is what group q holds at
 * round s. Gives every group's final region and bytes sent. */
static void model_stages(int w, int h, int groups, const rounds_model *m, const ivr_rect *bounds,
                         float **cur, const order_model *om, ivr_rect *region, long long *bytes) {
    static ivr_rect sent[MAX_GROUPS][MAX_GROUPS]; /* [from][piece] */
    ivr_rect filled[MAX_GROUPS], keep[MAX_GROUPS];
    for (int q = 0; q < groups; q++) {
        region[q] = (ivr_rect){0, 0, w, h};
        filled[q] = bounds ? bounds[q] : region[q];
        bytes[q] = 0;
    }
    for (int s = 0; s < m->rounds; s++) {
        const int k = m->radix[s], place = m->place[s];
        for (int q = 0; q < groups; q++) {
            const int digit = q / place % k;
            keep[q] = piece_of(region[q], k, digit);
            for (int j = 0; j < k; j++) {
                ivr_rect give = piece_of(region[q], k, j);
                sent[q][j] = (ivr_rect){0, 0, 0, 0};
                if (j == digit)
                    continue;
                if (bounds)
                    bytes[q] +=
                        run_bytes(cur[q - q % place], w, rect_meet(filled[q], give), &sent[q][j]);
                else
                    bytes[q] += 16 + 16 * ivr_rect_area(give);
            }
        }
        for (int q = 0; q < groups; q++) {
            const int digit = q / place % k;
            filled[q] = rect_meet(filled[q], keep[q]);
            for (int j = 0; j < k; j++)
                if (j != digit)
                    filled[q] = rect_join(filled[q], sent[q + (j - digit) * place][digit]);
            region[q] = keep[q];
        }
        if (bounds)
            tree_stage(cur, groups, m, s, om, (size_t)w * h);
    }
}

/* Max abs difference, and whether every pixel is bit-identical, inside r. */
static double compare_region(const float *a, const float *b, int w, ivr_rect r, int *identical) {
    double worst = 0.0;
    *identical = 1;
    for (int y = r.y0; y < r.y1; y++)
        for (int x = 4 * r.x0; x < 4 * r.x1; x++) {
            size_t i = 4 * (size_t)y * w + x;
            double d = fabs((double)a[i] - b[i]);
            worst = d > worst ? d : worst;
            *identical &= memcmp(&a[i], &b[i], sizeof a[i]) == 0;
        }
    return worst;
}

/* Every pixel of region outside bounds is transparent: the bounds hold. */
static int bounds_hold(const float *img, int w, ivr_rect region, ivr_rect bounds) {
    for (int y = region.y0; y < region.y1; y++)
        for (int x = region.x0; x < region.x1; x++) {
            if (x >= bounds.x0 && x < bounds.x1 && y >= bounds.y0 && y < bounds.y1)
                continue;
            const float *p = img + 4 * ((size_t)y * w + x);
            if (p[0] != 0.0f || p[1] != 0.0f || p[2] != 0.0f || p[3] != 0.0f)
                return 0;
        }
    return 1;
}

/* The finished rectangles of all ranks are disjoint and cover the image. */
static int regions_tile(ivr_rect mine, int w, int h) {
    ivr_rect *all = malloc(size_world * sizeof *all);
    MPI_Allgather(&mine, 4, MPI_INT, all, 4, MPI_INT, MPI_COMM_WORLD);
    long long area = 0;
    int ok = 1;
    for (int a = 0; a < size_world; a++) {
        area += ivr_rect_area(all[a]);
        ok &= rect_inside(all[a], (ivr_rect){0, 0, w, h});
        for (int b = a + 1; b < size_world; b++)
            ok &= ivr_rect_empty(rect_meet(all[a], all[b]));
    }
    free(all);
    return ok && area == (long long)w * h;
}

static int run_swap(composite_ctx *ctx, float *img, ivr_rect bounds, const int *front, int use_bbox,
                    composite_result *res) {
    ivr_err err;
    if (composite_run(ctx, img, bounds, front, use_bbox, res, &err) == 0)
        return 1;
    fprintf(stderr, "rank %d: %s\n", rank_world, err.msg);
    return 0;
}

static int power_of_two(int n) {
    return n > 0 && (n & (n - 1)) == 0;
}

/* Binary swap takes powers of two only: anything else is refused with one
 * message naming the number of groups. */
static int check_refusal(const rounds_model *m, composite_strategy strategy, int groups) {
    if (strategy != COMPOSITE_BSWAP || power_of_two(groups))
        return 0;
    char want[64];
    snprintf(want, sizeof want, "power-of-two number of groups, not %d", groups);
    check(!m->ok && strstr(m->refusal, want) != NULL, "bswap on %d groups is refused (%s)", groups,
          m->refusal);
    return 1;
}

/* The same rounds with the partners reading each other's images in place
 * (composite_image, one node): the pixels, the bytes and the bounds are the
 * messages' (by_runs: use_bbox 1, whole: 0). */
static void check_in_place(composite_ctx *ctx, const float *partial, ivr_rect own, const int *order,
                           const float *by_runs, const composite_result *rb, const float *whole,
                           const composite_result *rn, const char *plan, int w, int h, int trial) {
    float *image = composite_image(ctx);
    check(image != NULL, "%s %dx%d trial %d: composite_image gives memory", plan, w, h, trial);
    for (int use_bbox = 1; image && use_bbox >= 0; use_bbox--) {
        const float *want = use_bbox ? by_runs : whole;
        const composite_result *was = use_bbox ? rb : rn;
        composite_result r = {0};
        memcpy(image, partial, 4 * (size_t)w * h * sizeof *image);
        int ok = run_swap(ctx, image, own, order, use_bbox, &r), same = 0;
        if (ok)
            compare_region(image, want, w, r.region, &same);
        check(ok && r.in_place == 1 && same && rect_equal(r.region, was->region) &&
                  rect_equal(r.bounds, was->bounds) && r.bytes_sent == was->bytes_sent,
              "%s %dx%d trial %d use_bbox=%d: in place equals messages, bit for bit and byte for "
              "byte (rank 0: %lld)",
              plan, w, h, trial, use_bbox, r.bytes_sent);
    }
}

/* The rounds of `strategy` over MPI_COMM_WORLD (one member per group) on
 * w x h images. */
static void check_swap(int w, int h, int trial, composite_strategy strategy) {
    const int groups = size_world, g = rank_world;
    const rounds_model m = model_rounds(groups, strategy);
    const char *plan = composite_strategy_name(strategy);
    if (check_refusal(&m, strategy, groups))
        return;
    const size_t pixels = (size_t)w * h;
    uint64_t seed = 1000003u * (uint64_t)trial + 17u * (uint64_t)w + (uint64_t)h;
    float **imgs = malloc(groups * sizeof *imgs);
    /* Odd trials hand over a scanned rectangle instead of the drawn one. */
    ivr_rect bounds[MAX_GROUPS];
    for (int q = 0; q < groups; q++) {
        imgs[q] = alloc_image(w, h);
        bounds[q] = make_partial(imgs[q], w, h, seed + 7919u * (uint64_t)(q + 1));
        if (trial % 2)
            bounds[q] = composite_bounds(imgs[q], w, h);
    }
    const ivr_rect own = bounds[g];
    static order_model om;
    int own_order[MAX_GROUPS], order[MAX_GROUPS], n = 0;
    make_orders(&om, &m, groups, seed ^ 0xABCDEFu);
    orders_of_group(&om, &m, g, own_order);
    order_groups(&om, &m, m.rounds - 1, 0, order, &n);

    float *with = alloc_image(w, h), *without = alloc_image(w, h), *serial = alloc_image(w, h);
    memcpy(with, imgs[g], 4 * pixels * sizeof *with);
    memcpy(without, imgs[g], 4 * pixels * sizeof *without);
    /* composite_reference is production code; tests/unit/test_composite_image.c
     * holds it bit for bit to a formulation of its own (test_serial_reference). */
    composite_reference(serial, (const float *const *)imgs, order, n, pixels);

    composite_ctx ctx;
    composite_result rb = {0}, rn = {0};
    ivr_err err;
    int ok = composite_init(&ctx, MPI_COMM_WORLD, w, h, m.radix, m.rounds, &err) == 0;
    ok = ok && run_swap(&ctx, with, own, own_order, 1, &rb);
    ok = ok && run_swap(&ctx, without, own, own_order, 0, &rn);
    const ivr_rect fixed = ctx.region;
    check(ok, "%s %dx%d trial %d: composite_run succeeds", plan, w, h, trial);
    if (ok && groups > 1)
        check_in_place(&ctx, imgs[g], own, own_order, with, &rb, without, &rn, plan, w, h, trial);
    composite_free(&ctx);

    ivr_rect region[MAX_GROUPS], unused[MAX_GROUPS];
    long long bytes_whole[MAX_GROUPS], bytes_bbox[MAX_GROUPS];
    model_stages(w, h, groups, &m, NULL, imgs, &om, region, bytes_whole);
    model_stages(w, h, groups, &m, bounds, imgs, &om, unused, bytes_bbox); /* imgs[0]: tree */
    int identical = 0, exact_tree = 0;
    double err_serial = compare_region(with, serial, w, rb.region, &identical);
    compare_region(with, imgs[0], w, rb.region, &exact_tree);
    compare_region(with, without, w, rb.region, &identical);
    check(rect_equal(rb.region, region[g]) && rect_equal(rn.region, region[g]) &&
              rect_equal(fixed, region[g]),
          "%s %dx%d trial %d: finished region follows the split rule", plan, w, h, trial);
    check(regions_tile(rb.region, w, h), "%s %dx%d trial %d: finished regions tile the image", plan,
          w, h, trial);
    double worst = 0.0;
    MPI_Allreduce(&err_serial, &worst, 1, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
    check(worst <= 1e-6, "%s %dx%d trial %d: equals the serial composite (max diff %.2g)", plan, w,
          h, trial, worst);
    check(exact_tree, "%s %dx%d trial %d: bit-identical to the tree composite", plan, w, h, trial);
    check(identical, "%s %dx%d trial %d: use_bbox on and off bit-identical", plan, w, h, trial);
    check(rn.bytes_sent == bytes_whole[g] && rn.bytes_bound == bytes_whole[g],
          "%s %dx%d trial %d: use_bbox=0 sends sum of (16 + 16*piece) given, its bound (rank 0: "
          "%lld)",
          plan, w, h, trial, rn.bytes_sent);
    check(rb.bytes_sent == bytes_bbox[g],
          "%s %dx%d trial %d: use_bbox=1 sends 16 + 16/pixel + 8/run + 4, or the tight rectangle "
          "whole if no longer (rank 0: %lld)",
          plan, w, h, trial, rb.bytes_sent);
    check(rb.bytes_sent <= rb.bytes_bound && rb.bytes_bound == bytes_whole[g],
          "%s %dx%d trial %d: use_bbox=1 sends within the bound (rank 0: %lld of %lld)", plan, w, h,
          trial, rb.bytes_sent, rb.bytes_bound);
    check(rect_inside(rb.bounds, rb.region) && bounds_hold(with, w, rb.region, rb.bounds),
          "%s %dx%d trial %d: the final bounds hold every non-empty pixel", plan, w, h, trial);
    for (int q = 0; q < groups; q++)
        free(imgs[q]);
    free(imgs);
    free(with);
    free(without);
    free(serial);
}

/* The pixel lattice of local ID `local` among `members`: 1x1, 2x1 or 2x2. */
static ivr_pixel_lattice lattice_of(int members, int local) {
    if (members == 1)
        return (ivr_pixel_lattice){.stride = {1, 1}, .offset = {0, 0}};
    if (members == 2)
        return (ivr_pixel_lattice){.stride = {2, 1}, .offset = {local, 0}};
    return (ivr_pixel_lattice){.stride = {2, 2}, .offset = {local & 1, local >> 1}};
}

/* Subsamples a screen image on a lattice into a compact image. */
static void compact_of(const float *screen, int W, int H, ivr_pixel_lattice lat, float *out) {
    ivr_lattice_fit(&lat, W, H);
    int cw = lat.compact[0], ch = lat.compact[1];
    for (int v = 0; v < ch; v++)
        for (int u = 0; u < cw; u++)
            memcpy(out + 4 * ((size_t)v * cw + u),
                   screen + 4 * ((size_t)(lat.stride[1] * v + lat.offset[1]) * W +
                                 lat.stride[0] * u + lat.offset[0]),
                   4 * sizeof *out);
}

/* The whole pipeline with `members` ranks per group: composite the compact
 * images of each local ID, gather to world rank 0, rearrange; compare with
 * converting the tree composite of the full-screen partial images. */
static void check_pipeline(int W, int H, int members, composite_strategy strategy) {
    const int local = rank_world % members, group = rank_world / members;
    const int groups = size_world / members;
    const rounds_model m = model_rounds(groups, strategy);
    if (check_refusal(&m, strategy, groups))
        return;
    const char *plan = composite_strategy_name(strategy);
    const float bg[3] = {0.2f, 0.4f, 0.6f};
    uint64_t seed = 424242u + 31u * (uint64_t)members + (uint64_t)W;
    float **screens = malloc(groups * sizeof *screens);
    for (int q = 0; q < groups; q++) {
        screens[q] = alloc_image(W, H);
        make_partial(screens[q], W, H, seed + 104729u * (uint64_t)(q + 1));
    }
    static order_model om;
    int own_order[MAX_GROUPS];
    make_orders(&om, &m, groups, seed ^ 0x5151u);
    orders_of_group(&om, &m, group, own_order);

    ivr_pixel_lattice lat[4];
    for (int l = 0; l < members; l++)
        lat[l] = lattice_of(members, l);
    ivr_lattice_fit(&lat[local], W, H);
    int cw = lat[local].compact[0], ch = lat[local].compact[1];
    float *compact = alloc_image(cw, ch);
    compact_of(screens[group], W, H, lat[local], compact);

    MPI_Comm lcomm;
    MPI_Comm_split(MPI_COMM_WORLD, local, group, &lcomm);
    composite_ctx cctx;
    composite_result res = {0};
    ivr_err err = {0};
    int ok = composite_init(&cctx, lcomm, cw, ch, m.radix, m.rounds, &err) == 0;
    /* As ivr does: render into the memory the partners read in place. */
    float *image = ok && composite_image(&cctx) ? composite_image(&cctx) : compact;
    if (image != compact)
        memcpy(image, compact, 4 * (size_t)cw * ch * sizeof *image);
    ok = ok && composite_run(&cctx, image, composite_bounds(image, cw, ch), own_order, 1, &res,
                             &err) == 0;
    if (!ok)
        fprintf(stderr, "rank %d: %s\n", rank_world, err.msg);
    check(ok, "pipeline %s %dx%d, %d groups x %d members: composites", plan, W, H, groups, members);
    unsigned char *direct = NULL;
    if (ok && rank_world == 0) {
        tree_composite(screens, groups, &m, &om, (size_t)W * H);
        direct = malloc(3 * (size_t)W * H);
        gather_convert(screens[0], W, (ivr_rect){0, 0, W, H}, bg, direct);
    }
    /* Tiles written in place into rank 0's screen, then sent as between
     * nodes; two frames each, so that both of rank 0's screens are used. */
    for (int send = 0; ok && send <= 1; send++) {
        gather_ctx gctx;
        int runs = gather_init(&gctx, MPI_COMM_WORLD, W, H, lat, members, &err) == 0, placed = 1;
        gctx.send_tiles = send;
        gather_stats st = {0};
        const long long expect = 24 + (rank_world == 0 ? 0 : 3 * ivr_rect_area(res.region));
        for (int frame = 0; runs && frame < 2; frame++) {
            runs = gather_run(&gctx, image, local, res.region, bg, &st, &err) == 0 &&
                   st.bytes_sent == expect;
            if (runs && rank_world == 0)
                placed &= memcmp(direct, gctx.screen, 3 * (size_t)W * H) == 0;
        }
        if (!runs)
            fprintf(stderr, "rank %d: %s (bytes %lld, want %lld)\n", rank_world, err.msg,
                    st.bytes_sent, expect);
        const char *how = send ? "tiles sent" : "tiles in place";
        check(runs,
              "pipeline %s %dx%d, %d groups x %d members, %s: gather sends 24 + 3/pixel bytes",
              plan, W, H, groups, members, how);
        check(placed,
              "pipeline %s %dx%d, %d groups x %d members (lattice %dx%d), %s: screen equals direct",
              plan, W, H, groups, members, lat[0].stride[0], lat[0].stride[1], how);
        gather_free(&gctx);
    }
    free(direct);
    if (ok)
        composite_free(&cctx);
    MPI_Comm_free(&lcomm);
    for (int q = 0; q < groups; q++)
        free(screens[q]);
    free(screens);
    free(compact);
}

/* A tile outside its compact image, or tiles that overlap past the screen,
 * fail the frame on every rank with the same message (no rank hangs). */
static void check_gather_errors(int send) {
    const int W = 16, H = 16;
    const ivr_pixel_lattice whole = {.stride = {1, 1}, .offset = {0, 0}};
    const float bg[3] = {0, 0, 0};
    float *img = alloc_image(W, H);
    gather_ctx ctx;
    ivr_err err = {0};
    int ok = gather_init(&ctx, MPI_COMM_WORLD, W, H, &whole, 1, &err) == 0;
    ctx.send_tiles = send;
    const char *how = send ? "tiles sent" : "tiles in place";
    check(ok, "gather (%s): set-up on a %dx%d screen", how, W, H);
    if (!ok) {
        free(img);
        return;
    }
    gather_stats st;
    const int last = rank_world == size_world - 1;
    ivr_rect bad = last ? (ivr_rect){0, 0, W + 1, 1} : (ivr_rect){0, 0, 0, 0};
    int rc = gather_run(&ctx, img, 0, bad, bg, &st, &err);
    char msg[IVR_ERR_LEN], first[IVR_ERR_LEN];
    snprintf(msg, sizeof msg, "%s", err.msg);
    memcpy(first, msg, sizeof first);
    MPI_Bcast(first, sizeof first, MPI_CHAR, 0, MPI_COMM_WORLD);
    check(rc == -1 && strcmp(msg, first) == 0,
          "gather (%s): a tile outside its image fails every rank", how);
    if (size_world > 1) {
        rc = gather_run(&ctx, img, 0, (ivr_rect){0, 0, W, H}, bg, &st, &err);
        check(rc == -1, "gather (%s): overlapping tiles that overflow the screen fail every rank",
              how);
    }
    rc = gather_run(&ctx, img, 0, rank_world == 0 ? (ivr_rect){0, 0, W, H} : (ivr_rect){0, 0, 0, 0},
                    bg, &st, &err);
    check(rc == 0, "gather (%s): a good frame after failed ones succeeds", how);
    gather_free(&ctx);
    free(img);
}

/* Chosen values whose RGB8 conversion is known by hand. */
static void check_convert(void) {
    const float px[][4] = {
        {0, 0, 0, 0},
        {1, 1, 1, 1},
        {0.5f, 0.25f, 0.75f, 1},
        {0.25f, 0, 0.5f, 0.5f},
        {1.5f, -0.5f, 0.003f, 1},
        {0.001f, 0.998f, 0.999f, 1},
        {NAN, 0.25f, 2.0f, 1},
    };
    const float bg[3] = {0.5f, 1.0f, 0.25f};
    const unsigned char want[][3] = {
        {128, 255, 64},  /* background shows through: 127.5+.5, 255, 63.75+.5 */
        {255, 255, 255}, /* opaque white */
        {128, 64, 191},  /* 127.5+.5, 63.75+.5, 191.25+.5 */
        {128, 128, 159}, /* .25+.5*.5, 0+.5*1, .5+.5*.25=.625 -> 159.375+.5 */
        {255, 0, 1},     /* clamped, clamped, .765+.5 */
        {0, 254, 255},   /* .255+.5, 254.49+.5, 254.745+.5 */
        {0, 64, 255},    /* NaN to 0, 63.75+.5, clamped */
    };
    const int n = (int)(sizeof px / sizeof px[0]);
    unsigned char got[sizeof want];
    gather_convert(&px[0][0], n, (ivr_rect){0, 0, n, 1}, bg, got);
    int ok = memcmp(got, want, sizeof want) == 0;
    if (!ok && rank_world == 0)
        for (int i = 0; i < n; i++)
            fprintf(stderr, "pixel %d: got %d %d %d\n", i, got[3 * i], got[3 * i + 1],
                    got[3 * i + 2]);
    check(ok, "convert: RGB8 rounding and clamping (NaN to 0) exact on %d chosen pixels", n);
}

int main(int argc, char **argv) {
    mpi_check_init(&argc, &argv);
    if (size_world > MAX_GROUPS) {
        if (rank_world == 0)
            fprintf(stderr, "composite_check: needs at most %d ranks\n", MAX_GROUPS);
        MPI_Finalize();
        return 2;
    }
    const int sizes[][2] = {{128, 96}, {97, 61}, {61, 97}, {3, 2}};
    for (composite_strategy c = COMPOSITE_AUTO; c <= COMPOSITE_DIRECT_SEND; c++) {
        for (size_t i = 0; i < sizeof sizes / sizeof sizes[0]; i++)
            for (int trial = 0; trial < 4; trial++)
                check_swap(sizes[i][0], sizes[i][1], trial, c);
        for (int members = 1; members <= 4 && size_world % members == 0; members *= 2) {
            check_pipeline(97, 61, members, c);
            check_pipeline(64, 48, members, c);
        }
    }
    check_gather_errors(0);
    check_gather_errors(1);
    check_convert();
    return mpi_check_finish("composite_check");
}
