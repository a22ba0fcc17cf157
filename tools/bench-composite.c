/* Compositing-only benchmark (docs/design.md: Performance): the --composite
 * strategy's rounds (auto by default; bswap, radix-k or direct-send), convert
 * and gather of synthetic partial images, as IceT's SimpleTiming does it.
 * Each frame every rank's non-empty pixels form a random rectangle covering
 * the fraction --fill of the image (a random view), premultiplied RGBA float;
 * each round's front-to-back order is a random permutation. One warm-up frame
 * (whole pieces, which also gives the byte count without rectangles)
 * precedes the timed frames. A frame's time is the slowest rank's; the CSV
 * row gives medians over frames in milliseconds (composite; convert + gather;
 * rearrange on rank 0; the whole frame), the median over frames of the CPU
 * milliseconds all ranks spent in the whole frame together (the figure that
 * load on a shared machine disturbs least), the bytes the busiest rank sent
 * (mean over frames), the whole-pieces count (the strategy's bound, which
 * --no-bbox sends) and the strategy that ran.
 *
 * The images are rendered into composite_image's memory, so that on one
 * node the partners read them in place, as ivr does; --messages renders
 * into memory of the rank's own, so that the pieces travel as messages, as
 * between nodes.
 *
 *   mpirun -np N ivr-bench-composite [--fill F] [--frames K] [--size WxH]
 *                                    [--no-bbox] [--messages] [--seed S] [--header]
 *                                    [--composite auto|bswap|radix-k|direct-send] */
#include "composite/composite.h"
#include "output/gather.h"
#include "plan/layout.h"
#include "base/random.h"

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

typedef struct {
    double fill;
    int frames, width, height, use_bbox, header, messages;
    unsigned long long seed;
    composite_strategy strategy;
} bench_options;

/* The per-frame figures, each the maximum over ranks. */
typedef struct {
    double composite, convert_gather, rearrange, total, cpu;
    long long composite_bytes, gather_bytes;
    int in_place; /* on every rank */
} bench_frame;

static int bench_strategy(const char *name, composite_strategy *out) {
    for (composite_strategy c = COMPOSITE_AUTO; c <= COMPOSITE_DIRECT_SEND; c++)
        if (!strcmp(name, composite_strategy_name(c))) {
            *out = c;
            return 0;
        }
    return -1;
}

/* CPU seconds of this process so far: all its threads. */
static double bench_cpu_now(void) {
    struct timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static int bench_parse(int argc, char **argv, bench_options *o, ivr_err *err) {
    *o = (bench_options){0.5, 30, 1024, 1024, 1, 0, 0, 1, COMPOSITE_AUTO};
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "--no-bbox"))
            o->use_bbox = 0;
        else if (!strcmp(a, "--header"))
            o->header = 1;
        else if (!strcmp(a, "--messages"))
            o->messages = 1;
        else if (i + 1 == argc)
            return ivr_fail(err, "bench-composite: '%s' needs a value or is unknown", a);
        else if (!strcmp(a, "--fill"))
            o->fill = atof(argv[++i]);
        else if (!strcmp(a, "--frames"))
            o->frames = atoi(argv[++i]);
        else if (!strcmp(a, "--seed"))
            o->seed = strtoull(argv[++i], NULL, 10);
        else if (!strcmp(a, "--composite")) {
            if (bench_strategy(argv[++i], &o->strategy))
                return ivr_fail(err,
                                "bench-composite: --composite auto|bswap|radix-k|direct-send, "
                                "not '%s'",
                                argv[i]);
        } else if (!strcmp(a, "--size")) {
            if (sscanf(argv[++i], "%dx%d", &o->width, &o->height) != 2)
                return ivr_fail(err, "bench-composite: --size takes WxH, not '%s'", argv[i]);
        } else
            return ivr_fail(err, "bench-composite: unknown argument '%s'", a);
    }
    if (o->fill <= 0.0 || o->fill > 1.0 || o->frames < 1 || o->width < 1 || o->height < 1)
        return ivr_fail(err, "bench-composite: need 0 < fill <= 1, frames >= 1, a positive size");
    return 0;
}

static uint64_t bench_rng(uint64_t *s) {
    return ivr_random_next(s);
}

static int bench_between(uint64_t *s, int lo, int hi) { /* uniform in [lo, hi] */
    return lo + (int)(bench_rng(s) % (uint64_t)(hi - lo + 1));
}

/* Renders a "view": clears the image and fills a random rectangle of the
 * given area fraction with one premultiplied colour. Not timed. */
static ivr_rect bench_render(float *image, int w, int h, double fill, uint64_t seed, int rank) {
    memset(image, 0, 4 * (size_t)w * h * sizeof *image);
    const double area = fill * w * h;
    int min_w = (int)(area / h + 0.999999);
    int rw = bench_between(&seed, min_w < 1 ? 1 : min_w, w);
    int rh = (int)(area / rw + 0.5);
    rh = rh < 1 ? 1 : rh > h ? h : rh;
    ivr_rect r;
    r.x0 = bench_between(&seed, 0, w - rw);
    r.y0 = bench_between(&seed, 0, h - rh);
    r.x1 = r.x0 + rw;
    r.y1 = r.y0 + rh;
    const float alpha = 0.5f, rgb[3] = {(rank & 1) * 0.5f, (rank & 2) * 0.25f, (rank & 4) * .125f};
    for (int y = r.y0; y < r.y1; y++) {
        float *p = image + 4 * ((size_t)y * w + r.x0);
        for (int x = r.x0; x < r.x1; x++, p += 4) {
            p[0] = rgb[0] * alpha;
            p[1] = rgb[1] * alpha;
            p[2] = rgb[2] * alpha;
            p[3] = alpha;
        }
    }
    return r;
}

/* One frame on every rank; fills f with the slowest rank's figures. */
static int bench_frame_run(composite_ctx *cc, gather_ctx *gc, float *image, const bench_options *o,
                           int frame, int use_bbox, bench_frame *f, ivr_err *err) {
    uint64_t seed = o->seed * 1000003u + (uint64_t)frame;
    int digits = 0;
    for (int s = 0; s < cc->rounds; s++)
        digits += cc->radix[s];
    int *order = malloc(sizeof *order * (size_t)(digits + 1));
    if (!order)
        return ivr_fail(err, "bench-composite: out of memory");
    for (int s = 0, n = 0; s < cc->rounds; n += cc->radix[s++])
        for (int j = 0; j < cc->radix[s]; j++) { /* Fisher-Yates, the same on every rank */
            int r = (int)(bench_rng(&seed) % (uint64_t)(j + 1));
            order[n + j] = r == j ? j : order[n + r];
            order[n + r] = j;
        }
    ivr_rect bounds = bench_render(image, o->width, o->height, o->fill,
                                   seed + 7919u * (cc->group + 1u), cc->group);
    const float bg[3] = {1.0f, 1.0f, 1.0f};
    composite_result res;
    gather_stats st;
    MPI_Barrier(MPI_COMM_WORLD);
    const double t0 = MPI_Wtime(), c0 = bench_cpu_now();
    int rc = composite_run(cc, image, bounds, order, use_bbox, &res, err) ||
             gather_run(gc, image, 0, res.region, bg, &st, err);
    const double cpu = bench_cpu_now() - c0;
    free(order);
    if (rc)
        return -1;
    double mine[4] = {res.seconds, st.convert_s + st.gather_s, st.rearrange_s, MPI_Wtime() - t0};
    double worst[4], cpu_all = 0;
    long long bytes[2] = {res.bytes_sent, st.bytes_sent}, most[2];
    int in_place = 0;
    MPI_Reduce(&res.in_place, &in_place, 1, MPI_INT, MPI_MIN, 0, MPI_COMM_WORLD);
    MPI_Reduce(mine, worst, 4, MPI_DOUBLE, MPI_MAX, 0, MPI_COMM_WORLD);
    MPI_Reduce(&cpu, &cpu_all, 1, MPI_DOUBLE, MPI_SUM, 0, MPI_COMM_WORLD);
    MPI_Reduce(bytes, most, 2, MPI_LONG_LONG, MPI_MAX, 0, MPI_COMM_WORLD);
    *f = (bench_frame){1e3 * worst[0], 1e3 * worst[1], 1e3 * worst[2], 1e3 * worst[3],
                       1e3 * cpu_all,  most[0],        most[1],        in_place};
    return 0;
}

static int bench_cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* The median of the field at byte offset `field` of each frame. */
static double bench_median(const bench_frame *frames, int n, size_t field, double *scratch) {
    for (int i = 0; i < n; i++)
        scratch[i] = *(const double *)((const char *)&frames[i] + field);
    qsort(scratch, n, sizeof *scratch, bench_cmp);
    return n % 2 ? scratch[n / 2] : 0.5 * (scratch[n / 2 - 1] + scratch[n / 2]);
}

static void bench_report(const bench_options *o, int ranks, const bench_frame *frames,
                         long long bound) {
    double *scratch = malloc(o->frames * sizeof *scratch);
    long long cbytes = 0, gbytes = 0;
    for (int i = 0; i < o->frames; i++) {
        cbytes += frames[i].composite_bytes;
        gbytes += frames[i].gather_bytes;
    }
    if (o->header)
        printf("ranks,fill,width,height,frames,bbox,composite_ms,convert_gather_ms,rearrange_ms,"
               "total_ms,cpu_ms_all_ranks,composite_bytes_max_rank,gather_bytes_max_rank,"
               "composite_bytes_bound,strategy,transport\n");
    printf("%d,%.2f,%d,%d,%d,%d,%.2f,%.2f,%.2f,%.2f,%.2f,%lld,%lld,%lld,%s,%s\n", ranks, o->fill,
           o->width, o->height, o->frames, o->use_bbox,
           bench_median(frames, o->frames, offsetof(bench_frame, composite), scratch),
           bench_median(frames, o->frames, offsetof(bench_frame, convert_gather), scratch),
           bench_median(frames, o->frames, offsetof(bench_frame, rearrange), scratch),
           bench_median(frames, o->frames, offsetof(bench_frame, total), scratch),
           bench_median(frames, o->frames, offsetof(bench_frame, cpu), scratch), cbytes / o->frames,
           gbytes / o->frames, bound,
           composite_strategy_name(composite_effective(o->strategy, ranks)),
           frames[0].in_place ? "in-place" : "messages");
    free(scratch);
}

static int bench_main(const bench_options *o, int rank, int ranks, ivr_err *err) {
    const ivr_pixel_lattice whole = {.stride = {1, 1}, .offset = {0, 0}};
    composite_ctx cc;
    gather_ctx gc;
    float *own = malloc(4 * (size_t)o->width * o->height * sizeof *own), *image = own;
    bench_frame *frames = malloc(o->frames * sizeof *frames);
    int rc = -1;
    if (!own || !frames) {
        ivr_fail(err, "bench-composite: out of memory");
        goto out_free;
    }
    int level_radix[IVR_LAYOUT_MAX_BITS], radix[COMPOSITE_MAX_ROUNDS], rounds = 0;
    const int levels = layout_radices(ranks, level_radix);
    if (composite_plan(o->strategy, ranks, level_radix, levels, radix, &rounds, err) ||
        composite_init(&cc, MPI_COMM_WORLD, o->width, o->height, radix, rounds, err))
        goto out_free;
    if (!o->messages && composite_image(&cc)) /* as ivr renders: partners read it in place */
        image = composite_image(&cc);
    if (gather_init(&gc, MPI_COMM_WORLD, o->width, o->height, &whole, 1, err))
        goto out_composite;
    bench_frame warm;
    if (bench_frame_run(&cc, &gc, image, o, -1, 0, &warm, err))
        goto out_gather;
    for (int i = 0; i < o->frames; i++)
        if (bench_frame_run(&cc, &gc, image, o, i, o->use_bbox, &frames[i], err))
            goto out_gather;
    if (rank == 0)
        bench_report(o, ranks, frames, warm.composite_bytes);
    rc = 0;
out_gather:
    gather_free(&gc);
out_composite:
    composite_free(&cc);
out_free:
    free(own);
    free(frames);
    return rc;
}

int main(int argc, char **argv) {
    MPI_Init(&argc, &argv);
    int rank, ranks;
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    MPI_Comm_size(MPI_COMM_WORLD, &ranks);
    bench_options o;
    ivr_err err = {0};
    int rc = bench_parse(argc, argv, &o, &err);
    if (rc == 0)
        rc = bench_main(&o, rank, ranks, &err);
    if (rc)
        fprintf(stderr, "rank %d: %s\n", rank, err.msg);
    MPI_Finalize();
    return rc ? 1 : 0;
}
