/* The driver's side of --serve (host/driver/run.h; host/front/serve.h; docs/design.md:
 * Serving): host/front/serve*.c speak HTTP on rank 0 and broadcast each frame's
 * request; here a request becomes the options, layout, table and camera of
 * one frame, rendered on every rank. */
#include "driver/run.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The command line as a served frame: where the page starts. */
static int ivr_serve_initial(ivr_run *run, serve_frame *f, ivr_err *err) {
    const ivr_options *o = &run->opt;
    *f = (serve_frame){.width = o->width,
                       .height = o->height,
                       .shade = o->shade,
                       .step = o->step,
                       .has_center = o->camera.has_center,
                       .center = {o->camera.center[0], o->camera.center[1], o->camera.center[2]},
                       .azimuth = o->camera.azimuth,
                       .elevation = o->camera.elevation,
                       .zoom = o->camera.zoom};
    tf_function *tf = ivr_load_tf(&run->opt, &run->source, err);
    if (!tf)
        return -1;
    int rc = 0;
    if (tf->count > SERVE_MAX_POINTS)
        rc = ivr_fail(err,
                      "--serve: the transfer function has %d points, more than the %d a "
                      "served frame carries",
                      tf->count, SERVE_MAX_POINTS);
    for (int p = 0; rc == 0 && p < tf->count; p++) {
        f->tf[p][0] = tf->points[p].value;
        memcpy(&f->tf[p][1], tf->points[p].rgba, sizeof tf->points[p].rgba);
    }
    f->points = tf->count;
    free(tf);
    return rc;
}

/* Sets the run up for frame f as the same flags would on the command line
 * (--size, --view, --zoom, --shade, --step, the transfer function); the
 * contexts follow a new size, the table a new step or transfer function. */
static int ivr_serve_apply(ivr_run *run, const serve_frame *f, ivr_err *err) {
    ivr_options *o = &run->opt;
    serve_frame *was = &run->served;
    int resized = f->width != was->width || f->height != was->height;
    int retable = f->step != was->step || f->points != was->points ||
                  memcmp(f->tf, was->tf, sizeof f->tf[0] * (size_t)f->points);
    o->width = f->width, o->height = f->height, o->shade = f->shade, o->step = f->step;
    o->camera.has_eye = 0, o->camera.has_view = 1;
    o->camera.azimuth = f->azimuth, o->camera.elevation = f->elevation, o->camera.zoom = f->zoom;
    o->camera.has_center = f->has_center; /* --center, the page's pan */
    memcpy(o->camera.center, f->center, sizeof o->camera.center);
    /* A smaller frame frees the larger one's buffers: memory returns to the
     * model's figure for the size shown (the renderer otherwise keeps its
     * largest image). */
    int shrunk = (int64_t)f->width * f->height < (int64_t)was->width * was->height;
    if (resized)
        ivr_release_contexts(&run->frame);
    if (shrunk)
        render_release_frame(run->renderer.render);
    *was = *f;
    if (ivr_make_layout(&run->opt, &run->source.info, &run->team, &run->plan, err))
        return -1;
    if (!retable)
        return 0;
    tf_function *tf = malloc(sizeof *tf);
    if (!tf)
        return ivr_fail(err, "out of memory");
    serve_frame_tf(f, tf);
    render_times times = {0};
    int rc = ivr_build_table(&run->opt, &run->source.info, run->plan.step, tf, &run->renderer.table,
                             err) ||
             render_set_tf(run->renderer.render, &run->renderer.table, &times, err);
    free(tf);
    return rc ? -1 : 0;
}

/* The largest peak of any rank (the memory model, host/run/memory.h) for
 * frames of w x h, and that rank; 0 when the layout refuses the size.
 * Rank 0's main thread alone. The last few answers are kept: a drag
 * alternates between the moving and the resting size. */
#define IVR_SERVE_PEAKS 4
static uint64_t ivr_serve_peak(ivr_run *run, int w, int h, int *who) {
    static struct {
        int w, h, rank;
        uint64_t peak;
    } kept[IVR_SERVE_PEAKS];
    static int next;
    for (int i = 0; i < IVR_SERVE_PEAKS; i++)
        if (kept[i].w == w && kept[i].h == h) {
            *who = kept[i].rank;
            return kept[i].peak;
        }
    layout_request lr = ivr_layout_request(&run->opt, run->team.ranks, w, h);
    ivr_layout lay;
    uint64_t worst = 0;
    *who = 0;
    if (layout_init(&lr, &run->source.info, &lay, NULL))
        return 0;
    /* Packed gradients count where the start's check counted them. */
    int gradients = run->stats.memory.part[MEMORY_GRADIENTS] > 0;
    /* Another size, the same groups: the run's compositing schedule holds. */
    memory_request mem = ivr_memory_request(run, &lay, gradients);
    for (int k = 0; k < run->team.ranks; k++) {
        memory_model m;
        if (memory_model_rank(&mem, k, &m, NULL))
            return 0;
        if (m.peak > worst)
            worst = m.peak, *who = k;
    }
    kept[next].w = w, kept[next].h = h, kept[next].rank = *who, kept[next].peak = worst;
    next = (next + 1) % IVR_SERVE_PEAKS;
    return worst;
}

static int ivr_serve_memory_fits(int w, int h, void *user) {
    ivr_run *run = user;
    int who;
    uint64_t peak = ivr_serve_peak(run, w, h, &who);
    return peak > 0 && (double)peak <= run->opt.mem_limit;
}

/* --mem-limit for a served frame's size, as at start (host/run/memory.h). */
static int ivr_serve_check_memory(ivr_run *run, const serve_frame *f, serve_refusal *why,
                                  ivr_err *err) {
    double limit = run->opt.mem_limit;
    int who;
    uint64_t peak = ivr_serve_peak(run, f->width, f->height, &who);
    if (!(limit > 0) || peak == 0 || (double)peak <= limit)
        return 0;
    *why = (serve_refusal){.limit = "mem-limit"};
    serve_largest_fit(f->width, f->height, ivr_serve_memory_fits, run, &why->width, &why->height);
    char fit[96] = "no size of this shape fits";
    if (why->width > 0)
        snprintf(fit, sizeof fit, "a size of up to %dx%d fits", why->width, why->height);
    return ivr_fail(err,
                    "a %dx%d frame needs %llu bytes (%.1f MiB) on rank %d (the memory model), "
                    "more than the --mem-limit of %.0f bytes (%.1f MiB): %s",
                    f->width, f->height, (unsigned long long)peak, (double)peak / 1048576.0, who,
                    limit, limit / 1048576.0, fit);
}

/* The volume's diagonal in finest voxel spacings: the longest ray. */
static double ivr_serve_diagonal(const ivr_run *run) {
    double d = 0;
    for (int a = 0; a < 3; a++)
        d += (run->plan.world_hi[a] - run->plan.world_lo[a]) *
             (run->plan.world_hi[a] - run->plan.world_lo[a]);
    return sqrt(d) / ivr_finest_spacing(&run->source.info);
}

/* Rank 0 alone, before a frame is broadcast: what would fail on every rank,
 * and what would cost more than the limits allow (docs/design.md: Serving). */
/* What the serving adds to the run: each shown step's histogram, made on
 * rank 0 the first time the step is shown (a series; NULL otherwise). */
typedef struct {
    ivr_run *run;
    double *bins;        /* SERVE_HISTOGRAM_BINS a step */
    unsigned char *have; /* a step's bins are made */
} ivr_served;

static int ivr_serve_check(void *user, const serve_frame *f, serve_refusal *why, ivr_err *err) {
    ivr_run *run = ((ivr_served *)user)->run;
    layout_request req = ivr_layout_request(&run->opt, run->team.ranks, f->width, f->height);
    ivr_layout lay;
    camera_request c = run->opt.camera;
    c.has_eye = 0, c.has_view = 1, c.azimuth = f->azimuth, c.elevation = f->elevation;
    c.zoom = f->zoom;
    c.has_center = f->has_center;
    memcpy(c.center, f->center, sizeof c.center);
    ivr_camera cam;
    int steps = run->series ? series_steps(run->series) : 1;
    if (f->time >= steps)
        return ivr_fail(err, "\"time\" %d: there %s %d step%s (0 to %d)", f->time,
                        steps == 1 ? "is" : "are", steps, steps == 1 ? "" : "s", steps - 1);
    if (layout_init(&req, &run->source.info, &lay, err) ||
        camera_setup(&c, run->plan.world_lo, run->plan.world_hi, f->width, f->height, &cam, err))
        return -1;
    return ivr_serve_check_memory(run, f, why, err) ||
                   serve_check_samples(f, ivr_serve_diagonal(run), run->opt.serve_max_samples, why,
                                       err)
               ? -1
               : 0;
}

/* The series' step a frame asks for (the page's time slider), loaded on
 * every rank when it is not the one shown. Collective, agreed. */
static int ivr_serve_time(ivr_run *run, const serve_frame *f, ivr_err *err) {
    if (!run->series || f->time == run->shown_step)
        return 0;
    if (ivr_show_step(run, f->time, err))
        return -1;
    run->shown_step = f->time;
    return 0;
}

static void ivr_stage_seconds(const stats_rank *stats, double s[3]) {
    const double *t = stats->seconds;
    s[0] = t[STAGE_RENDER] + t[STAGE_READBACK], s[1] = t[STAGE_COMPOSITE];
    s[2] = t[STAGE_CONVERT] + t[STAGE_GATHER] + t[STAGE_REARRANGE];
}

/* A large served frame renders in pieces of rows, one per 64 image rows,
 * between which the ranks agree whether to stop (docs/design.md: Serving);
 * a small one, which ends soon anyway, in one piece with no agreement. */
#define IVR_SERVE_CHUNKED_PIXELS (512 * 512)
#define IVR_SERVE_CHUNK_ROWS 64
#define IVR_SERVE_MAX_CHUNKS 64
static int ivr_serve_chunks(const serve_frame *f) {
    if ((int64_t)f->width * f->height < IVR_SERVE_CHUNKED_PIXELS)
        return 0;
    int n = f->height / IVR_SERVE_CHUNK_ROWS;
    return n < 2 ? 2 : n > IVR_SERVE_MAX_CHUNKS ? IVR_SERVE_MAX_CHUNKS : n;
}

/* One served frame on every rank; rank 0 gets the image and the slowest
 * rank's seconds per stage. */
/* Rank 0: the histogram of the series' step shown, over the first step's
 * data range (the editor's axis), read once; NULL where it cannot be read
 * (the frame is served without it). */
static const double *ivr_step_histogram(ivr_served *sv, int step) {
    ivr_run *run = sv->run;
    if (!sv->bins || step < 0 || step >= series_steps(run->series))
        return NULL;
    double *bins = sv->bins + (size_t)step * SERVE_HISTOGRAM_BINS;
    if (sv->have[step])
        return bins;
    ivr_volume_info v;
    ivr_err ignored = {0};
    if (volume_read_header_as(series_path(run->series, step), &run->opt.request, &v, &ignored))
        return NULL;
    v.missing = run->source.info.missing;
    if (serve_histogram(&v, run->source.range.min, run->source.range.max, bins, &ignored))
        return NULL;
    sv->have[step] = 1;
    return bins;
}

static int ivr_serve_frame(void *user, const serve_frame *f, serve_image *image, ivr_err *err) {
    ivr_served *sv = user;
    ivr_run *run = sv->run;
    double before[3], after[3], slowest[3];
    ivr_stage_seconds(&run->stats, before);
    uint64_t bytes[2] = {run->stats.bytes_composite, run->stats.bytes_gather}, total[2];
    ivr_camera cam;
    int failed = ivr_serve_apply(run, f, err) ||
                 camera_setup(&run->opt.camera, run->plan.world_lo, run->plan.world_hi, f->width,
                              f->height, &cam, err);
    if (ivr_agree(&run->team, failed, err) || ivr_serve_time(run, f, err))
        return -1;
    run->frame.chunks = ivr_serve_chunks(f);
    int rc = ivr_frame(&run->team, &run->opt, &run->plan, &run->renderer, &run->frame, &run->stats,
                       &cam, NULL, err);
    run->frame.chunks = 0;
    if (rc < 0)
        return -1;
    if (rc == IVR_FRAME_CANCELLED)
        return SERVE_CANCELLED;
    ivr_stage_seconds(&run->stats, after);
    for (int i = 0; i < 3; i++)
        after[i] -= before[i];
    bytes[0] = run->stats.bytes_composite - bytes[0], bytes[1] = run->stats.bytes_gather - bytes[1];
    MPI_Reduce(after, slowest, 3, MPI_DOUBLE, MPI_MAX, 0, MPI_COMM_WORLD);
    MPI_Reduce(bytes, total, 2, MPI_UINT64_T, MPI_SUM, 0, MPI_COMM_WORLD);
    if (run->team.rank != 0)
        return 0;
    *image = (serve_image){.rgb = run->frame.gath.screen,
                           .width = f->width,
                           .height = f->height,
                           .ranks = run->team.ranks,
                           .tiles = run->frame.gath.headers,
                           .lattice = run->frame.gath.lattice,
                           .members = run->plan.lay.members,
                           .timing = {.render_s = slowest[0],
                                      .composite_s = slowest[1],
                                      .gather_s = slowest[2],
                                      .bytes_composite = total[0],
                                      .bytes_gather = total[1]},
                           .half_height = cam.half_height,
                           .histogram = ivr_step_histogram(sv, f->time),
                           .time = f->time};
    memcpy(image->right, cam.right, sizeof cam.right);
    memcpy(image->up, cam.up, sizeof cam.up);
    for (int a = 0; a < 3; a++)
        image->center[a] =
            f->has_center ? f->center[a] : 0.5 * (run->plan.world_lo[a] + run->plan.world_hi[a]);
    return 0;
}

/* Loads once, then renders what the browser asks for until a quit. */
int ivr_serve(ivr_run *run, ivr_err *err) {
    serve_info info = {.volume = &run->source.info,
                       .range_lo = run->source.range.lo,
                       .range_hi = run->source.range.hi,
                       .data_min = run->source.range.min,
                       .data_max = run->source.range.max,
                       .ranks = run->team.ranks,
                       .groups = run->plan.lay.groups,
                       .members = run->plan.lay.members,
                       .device = run->renderer.dev.name,
                       .steps = 1,
                       .max_samples = run->opt.serve_max_samples,
                       .mem_limit = run->opt.mem_limit,
                       .diagonal = ivr_serve_diagonal(run)};
    ivr_auto_spec(&run->opt, &run->source, &info.autos);
    memcpy(info.world_lo, run->plan.world_lo, sizeof info.world_lo);
    memcpy(info.world_hi, run->plan.world_hi, sizeof info.world_hi);
    if (run->series)
        info.steps = series_steps(run->series), info.step_numbers = series_numbers(run->series);
    serve_address where = {.bind = run->opt.serve_bind,
                           .port = run->opt.serve_port,
                           .token_file = run->opt.serve_token_file};
    serve_server *server = NULL;
    int failed = ivr_serve_initial(run, &info.initial, err) ||
                 serve_start(run->team.rank, &where, &info, &server, err);
    run->served = info.initial; /* what ivr_prepare_device set up */
    if (ivr_agree(&run->team, failed, err)) {
        serve_stop(server);
        return -1;
    }
    run->frame.server = server; /* asked between a frame's pieces (rank 0) */
    ivr_served served = {.run = run};
    if (run->series && run->team.rank == 0) {
        size_t steps = (size_t)series_steps(run->series);
        served.bins = malloc(steps * SERVE_HISTOGRAM_BINS * sizeof *served.bins);
        served.have = calloc(steps, 1);
        if (!served.bins || !served.have) /* the page keeps the first step's */
            free(served.bins), free(served.have), served.bins = NULL, served.have = NULL;
    }
    serve_pipeline pipeline = {.user = &served, .frame = ivr_serve_frame, .check = ivr_serve_check};
    int rc = serve_loop(run->team.rank, server, &pipeline, err);
    free(served.bins);
    free(served.have);
    run->frame.server = NULL;
    serve_stop(server);
    return rc;
}
