/* The memory model and the --mem-limit check (memory.h; docs/design.md:
 * Memory). */
#include "run/memory.h"

#include <malloc.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "plan/filter.h"
#include "render/gradient.h"
#include "load/load.h"
#include "input/tf.h"

/* The "would fit" search: the most ranks it names, and the most whose
 * layout it checks rank by rank (beyond, the estimate stands alone). */
#define MEMORY_MAX_RANKS (1 << 16)
#define MEMORY_CHECKED_RANKS 4096
#define MEMORY_MMAP_THRESHOLD (128 * 1024)

static const char *const memory_names[MEMORY_PARTS] = {
    "volume", "load_staging", "mpi_io",      "range_scan", "grid",   "gradients",
    "table",  "images",       "compositing", "gather",     "runtime"};

/* Words for the messages, in the same order. */
static const char *const memory_words[MEMORY_PARTS] = {
    "volume share", "load staging",     "MPI-IO allowance", "range scan",
    "grid",         "packed gradients", "tables",           "images",
    "compositing",  "gather",           "runtime allowance"};

static const char *const memory_phase_words[MEMORY_PHASES] = {"the value-range scan", "the load",
                                                              "the frames"};

const char *memory_part_name(memory_part part) {
    return memory_names[part];
}

void memory_before_mpi_init(void) {
#ifdef M_MMAP_THRESHOLD
    mallopt(M_MMAP_THRESHOLD, MEMORY_MMAP_THRESHOLD);
#endif
}

/* The frame buffers of one pixel pattern (first axis 0 or 1): compositing
 * (with the partial image the driver renders into) and gather; *pixels
 * gets the compact image's size. */
static int memory_frame_pattern(const memory_request *req, int rank, int axis, uint64_t part[],
                                size_t *pixels, ivr_err *err) {
    const ivr_layout *lay = req->lay;
    int group = layout_group_of(lay, rank), local = layout_local_of(lay, rank), m = lay->members;
    ivr_pixel_lattice *lat = malloc(sizeof *lat * (size_t)m);
    if (!lat)
        return ivr_fail(err, "out of memory for the memory model");
    ivr_pixels px;
    for (int l = 0; l < m; l++) {
        layout_pixels_along(lay, axis, l, &px);
        lat[l] = px.lattice;
    }
    layout_pixels_along(lay, axis, local, &px);
    long long gather = gather_buffer_bytes(rank, lay->ranks, lay->width, lay->height, lat, m);
    free(lat);
    const composite_schedule *s = req->schedule;
    const int *compact = px.lattice.compact;
    long long comp =
        composite_buffer_bytes(group, lay->groups, compact[0], compact[1], s->radix, s->rounds);
    if (gather < 0 || comp < 0)
        return ivr_fail(err, "the %dx%d image cannot be composited and gathered", lay->width,
                        lay->height);
    *pixels = (size_t)compact[0] * (size_t)compact[1];
    part[MEMORY_COMPOSITE] = (uint64_t)comp;
    part[MEMORY_GATHER] = (uint64_t)gather;
    return 0;
}

/* Frames: the larger of the two pixel patterns an orbit may pass through;
 * the renderer's image buffer keeps the largest compact image it saw. */
static int memory_frames(const memory_request *req, int rank, memory_model *out, ivr_err *err) {
    uint64_t best = 0, part[2][MEMORY_PARTS] = {{0}};
    size_t pixels[2], most = 0;
    int pick = 0;
    for (int axis = 0; axis < 2; axis++) {
        if (memory_frame_pattern(req, rank, axis, part[axis], &pixels[axis], err))
            return -1;
        uint64_t sum = part[axis][MEMORY_COMPOSITE] + part[axis][MEMORY_GATHER];
        pick = sum > best ? axis : pick;
        best = sum > best ? sum : best;
        most = pixels[axis] > most ? pixels[axis] : most;
    }
    out->part[MEMORY_IMAGES] = render_frame_bytes(most);
    out->part[MEMORY_COMPOSITE] = part[pick][MEMORY_COMPOSITE];
    out->part[MEMORY_GATHER] = part[pick][MEMORY_GATHER];
    return 0;
}

static uint64_t memory_max(uint64_t a, uint64_t b) {
    return a > b ? a : b;
}

/* req with its layout's compositing schedule: req's own, else planned into
 * *mine. */
static int memory_with_schedule(const memory_request *req, memory_request *with,
                                composite_schedule *mine, ivr_err *err) {
    *with = *req;
    if (req->schedule)
        return 0;
    with->schedule = mine;
    return composite_schedule_of((composite_strategy)req->composite, req->lay, mine, err);
}

int memory_model_rank(const memory_request *given, int rank, memory_model *out, ivr_err *err) {
    memset(out, 0, sizeof *out);
    memory_request planned, *req = &planned;
    composite_schedule schedule;
    const ivr_layout *lay = given->lay;
    load_memory lm;
    if (memory_with_schedule(given, req, &schedule, err) ||
        load_model(req->info, lay, rank, req->filter, &lm, err) ||
        memory_frames(req, rank, out, err))
        return -1;
    ivr_member member;
    layout_member(lay, layout_group_of(lay, rank), layout_local_of(lay, rank), &member);
    int entries = tf_table_entries(voxel_memory_type(req->info->type));
    uint64_t *p = out->part;
    p[MEMORY_VOLUME] = lm.held;
    p[MEMORY_LOAD] = lm.staging;
    p[MEMORY_MPI_IO] = lm.mpi_io;
    p[MEMORY_RANGE] = load_range_bytes(req->info, req->range, rank, lay->ranks);
    p[MEMORY_GRID] = render_brick_bytes(member.held_dims);
    if (req->gradients && voxel_memory_type(req->info->type) == IVR_U8) {
        const size_t dims[3] = {(size_t)member.held_dims[0], (size_t)member.held_dims[1],
                                (size_t)member.held_dims[2]};
        p[MEMORY_GRADIENTS] = gradient_bytes(dims);
    }
    p[MEMORY_TABLE] = render_table_bytes(entries) + tf_table_bytes(entries) +
                      filter_table_bytes(req->filter, entries) +
                      (req->preintegrated ? render_preint_bytes(entries) : 0);
    p[MEMORY_RUNTIME] = MEMORY_RUNTIME_BYTES;
    out->phase[MEMORY_SCAN] = p[MEMORY_RANGE];
    out->phase[MEMORY_LOADING] = p[MEMORY_VOLUME] + p[MEMORY_LOAD] + p[MEMORY_MPI_IO];
    out->phase[MEMORY_FRAMES] = p[MEMORY_VOLUME] + p[MEMORY_GRID] + p[MEMORY_GRADIENTS] +
                                p[MEMORY_TABLE] + p[MEMORY_IMAGES] + p[MEMORY_COMPOSITE] +
                                p[MEMORY_GATHER];
    if (req->series) /* the reader thread loads the next step meanwhile */
        out->phase[MEMORY_FRAMES] += out->phase[MEMORY_LOADING] + p[MEMORY_GRID];
    uint64_t largest = 0;
    for (int ph = 0; ph < MEMORY_PHASES; ph++)
        largest = memory_max(largest, out->phase[ph]);
    out->peak = p[MEMORY_RUNTIME] + largest;
    return 0;
}

/* The largest peak of any rank of a layout for `ranks` ranks, or 0 when
 * there is no such layout. */
static uint64_t memory_layout_peak(const memory_request *req, int ranks) {
    const ivr_layout *lay = req->lay;
    layout_request lr = {.ranks = ranks,
                         .interleave = lay->interleave,
                         .volume_interleave = lay->volume_interleave,
                         .width = lay->width,
                         .height = lay->height};
    ivr_layout other;
    if (layout_init(&lr, req->info, &other, NULL))
        return 0;
    memory_request r = *req;
    composite_schedule schedule;
    r.lay = &other;
    r.schedule = &schedule;
    if (composite_schedule_of((composite_strategy)req->composite, &other, &schedule, NULL))
        return 0;
    uint64_t most = 0;
    for (int k = 0; k < ranks; k++) {
        memory_model m;
        if (memory_model_rank(&r, k, &m, NULL))
            return 0;
        most = memory_max(most, m.peak);
    }
    return most;
}

/* About how many ranks would keep every peak within limit, as words: the
 * parts that shrink with more ranks (volume, load, MPI-IO, scan, grid)
 * shrink as 1/N, the rest stays; the estimate, rounded up to whole groups,
 * is then checked with the layout itself and raised a group at a time. */
static void memory_ranks_that_fit(const memory_request *req, const memory_model *worst,
                                  double limit, char *out, size_t size) {
    const uint64_t *p = worst->part;
    double fixed = (double)(p[MEMORY_RUNTIME] + p[MEMORY_TABLE] + p[MEMORY_IMAGES] +
                            p[MEMORY_COMPOSITE] + p[MEMORY_GATHER]);
    double shrinking = (double)(worst->peak) - fixed;
    int n = req->lay->ranks, m = req->lay->members;
    double want = limit > fixed ? ceil(n * shrinking / (limit - fixed)) : INFINITY;
    long long k = want > MEMORY_MAX_RANKS ? MEMORY_MAX_RANKS + 1
                                          : ((long long)(want > n ? want : n + 1) + m - 1) / m * m;
    long long first = k;
    for (int tries = 0; tries < 8 && k <= MEMORY_CHECKED_RANKS; tries++, k += m) {
        uint64_t peak = memory_layout_peak(req, (int)k);
        if (peak > 0 && (double)peak <= limit) {
            snprintf(out, size, "about %lld ranks would fit %.0f bytes", k, limit);
            return;
        }
    }
    if (k <= MEMORY_MAX_RANKS && k > MEMORY_CHECKED_RANKS)
        snprintf(out, size, "about %lld ranks would fit %.0f bytes", k, limit);
    else if (first > MEMORY_MAX_RANKS)
        snprintf(out, size,
                 "no rank count fits %.0f bytes at this image size and -i (the parts that do "
                 "not shrink with more ranks take %.0f)",
                 limit, fixed);
    else
        snprintf(out, size, "none of %lld to %lld ranks fits %.0f bytes at this image size and -i",
                 first, k - m, limit);
}

static double memory_mib(uint64_t bytes) {
    return (double)bytes / (1024.0 * 1024.0);
}

/* The largest phase's parts, "volume share N + load staging N + ...". */
static void memory_describe(const memory_model *m, char *out, size_t size) {
    static const int phase_parts[MEMORY_PHASES][8] = {
        {MEMORY_RANGE, -1},
        {MEMORY_VOLUME, MEMORY_LOAD, MEMORY_MPI_IO, -1},
        {MEMORY_VOLUME, MEMORY_GRID, MEMORY_GRADIENTS, MEMORY_TABLE, MEMORY_IMAGES,
         MEMORY_COMPOSITE, MEMORY_GATHER, -1}};
    int ph = 0;
    for (int i = 1; i < MEMORY_PHASES; i++)
        ph = m->phase[i] > m->phase[ph] ? i : ph;
    int used = snprintf(out, size, "during %s: ", memory_phase_words[ph]);
    for (int i = 0; phase_parts[ph][i] >= 0 && used > 0 && (size_t)used < size; i++) {
        int part = phase_parts[ph][i];
        used += snprintf(out + used, size - (size_t)used, "%s%s %llu", i ? " + " : "",
                         memory_words[part], (unsigned long long)m->part[part]);
    }
    if (used > 0 && (size_t)used < size)
        snprintf(out + used, size - (size_t)used, ", plus the %s %llu",
                 memory_words[MEMORY_RUNTIME], (unsigned long long)m->part[MEMORY_RUNTIME]);
}

/* The worst rank's message: its peak, its parts, what would fit. */
static int memory_refuse(const memory_request *req, const memory_model *mine, int rank,
                         double limit, ivr_err *err) {
    char parts[512];
    memory_describe(mine, parts, sizeof parts);
    char ranks[200];
    memory_ranks_that_fit(req, mine, limit, ranks, sizeof ranks);
    return ivr_fail(err,
                    "rank %d would need %llu bytes (%.1f MiB) at its peak, more than the "
                    "--mem-limit of %.0f bytes (%.1f MiB): %s; --mem-limit %llu would fit every "
                    "rank, or %s",
                    rank, (unsigned long long)mine->peak, memory_mib(mine->peak), limit,
                    limit / (1024.0 * 1024.0), parts, (unsigned long long)mine->peak, ranks);
}

int memory_check(MPI_Comm comm, const memory_request *req, double limit, memory_model *mine,
                 ivr_err *err) {
    int rank = 0, failed = 0, any = 0;
    MPI_Comm_rank(comm, &rank);
    failed = memory_model_rank(req, rank, mine, err) != 0;
    MPI_Allreduce(&failed, &any, 1, MPI_INT, MPI_MAX, comm);
    if (any) {
        if (!failed) {
            ivr_fail(err, "the memory model failed on another rank");
            err->echo = 1;
        }
        return -1;
    }
    struct {
        double peak;
        int rank;
    } in = {(double)mine->peak, rank}, worst;
    MPI_Allreduce(&in, &worst, 1, MPI_DOUBLE_INT, MPI_MAXLOC, comm);
    if (!(limit > 0) || !(worst.peak > limit))
        return 0;
    if (rank == worst.rank)
        return memory_refuse(req, mine, rank, limit, err);
    ivr_fail(err, "rank %d would need %.0f bytes, more than the --mem-limit of %.0f bytes",
             worst.rank, worst.peak, limit);
    err->echo = 1; /* the worst rank says it all */
    return -1;
}

uint64_t memory_frame_bytes(const render_context *render, const composite_ctx *comp,
                            const gather_ctx *gath) {
    return render_held_frame_bytes(render) + (comp ? composite_held_bytes(comp) : 0) +
           (gath ? gather_held_bytes(gath) : 0);
}
