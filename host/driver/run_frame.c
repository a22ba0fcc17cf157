/* One frame (host/driver/run.h; docs/design.md: Pipeline): the pixel pattern and
 * its contexts, render, composite, convert, gather, rearrange and write;
 * and the batch of frames along the orbit. */
#include "driver/run.h"

#include <stdio.h>
#include <stdlib.h>

#include "base/clock.h"
#include "output/image.h"
#include "base/inject.h"
#include "base/stop.h"
#include "base/watchdog.h"

/* The partial image the renderer writes: composite_image's memory, which
 * the partners on this node read in place (docs/design.md: Compositing),
 * or else memory of this rank's own. */
static int ivr_partial_image(ivr_frame_state *fs, const ivr_pixels *px, ivr_err *err) {
    if (fs->rgba_own)
        free(fs->rgba);
    fs->rgba = composite_image(&fs->comp);
    fs->rgba_own = fs->rgba == NULL;
    if (fs->rgba_own)
        fs->rgba =
            malloc(sizeof(float) * 4 * (size_t)px->lattice.compact[0] * px->lattice.compact[1]);
    return fs->rgba ? 0 : ivr_fail(err, "out of memory for a partial image");
}

/* The compositing and gathering contexts depend on the pixel pattern, which
 * follows the view: they are rebuilt only when the pattern changes. */
static int ivr_pattern(const ivr_options *opt, const ivr_plan_state *plan, int rank,
                       ivr_frame_state *fs, const ivr_camera *cam, ivr_pixels *px, ivr_err *err) {
    layout_pixels(&plan->lay, cam, plan->local, px);
    if (px->first_axis == fs->pattern_axis)
        return 0;
    ivr_release_contexts(fs);
    ivr_pixel_lattice lat[IVR_LAYOUT_SUMMARY_MEMBERS * 16];
    int m = plan->lay.members;
    if (m > (int)(sizeof lat / sizeof lat[0]))
        return ivr_fail(err, "%d members per group is more than ivr supports", m);
    for (int l = 0; l < m; l++) {
        ivr_pixels p;
        layout_pixels(&plan->lay, cam, l, &p);
        lat[l] = p.lattice;
    }
    const composite_schedule *sched = &plan->schedule;
    if (inject_failure("composite", rank, err) ||
        composite_init(&fs->comp, fs->peers, px->lattice.compact[0], px->lattice.compact[1],
                       sched->radix, sched->rounds, err))
        return -1;
    if (gather_init(&fs->gath, fs->comm, opt->width, opt->height, lat, m, err)) {
        composite_free(&fs->comp);
        return -1;
    }
    fs->pattern_axis = px->first_axis;
    return ivr_partial_image(fs, px, err);
}

/* What a boundary between a served frame's pieces reads. */
typedef struct {
    MPI_Comm comm;
    int rank;
    serve_server *server; /* rank 0's, or NULL */
} ivr_chunk_asker;

/* Between two pieces of a served frame's render (render_chunks): every
 * rank says whether it failed, rank 0 also whether its server asked to
 * stop; all stop together. Collective. */
static int ivr_chunk_boundary(void *user, int failed) {
    const ivr_chunk_asker *ask = user;
    int mine = failed || (ask->rank == 0 && serve_cancel_requested(ask->server)), any = 0;
    MPI_Allreduce(&mine, &any, 1, MPI_INT, MPI_MAX, ask->comm);
    return any;
}

/* A rank that failed before its render still takes part in the first
 * boundary of a chunked frame, where every rank then stops. */
static void ivr_chunks_failed(int rank, const ivr_frame_state *fs) {
    ivr_chunk_asker ask = {.comm = fs->comm, .rank = rank, .server = fs->server};
    if (fs->chunks > 0)
        ivr_chunk_boundary(&ask, 1);
}

/* 0, -1, or RENDER_STOPPED (every rank alike, unless one failed). */
static int ivr_render_partial(const ivr_options *o, const ivr_plan_state *plan, int rank,
                              const ivr_renderer *rd, ivr_frame_state *fs, stats_rank *stats,
                              const ivr_camera *cam, const ivr_pixels *px, ivr_rect *bounds,
                              ivr_err *err) {
    ivr_rect r;
    layout_brick_rect(cam, px, &plan->brick, &r);
    render_pixels rp = {.lattice = px->lattice, .cast = r};
    render_settings s = {.step = plan->step,
                         .ert = o->ert,
                         .shade = o->shade,
                         .ambient = o->ambient,
                         .diffuse = o->diffuse,
                         .specular = o->specular,
                         .specular_power = o->specular_power,
                         .skip_empty = o->skip_empty,
                         .renderer = o->renderer,
                         .mem_limit = rd->gradient_limit,
                         .gradients = o->gradients,
                         .classification = o->classification};
    render_times times = {0};
    ivr_chunk_asker ask = {.comm = fs->comm, .rank = rank, .server = fs->server};
    render_chunks chunks = {.chunks = fs->chunks, .boundary = ivr_chunk_boundary, .user = &ask};
    if (inject_failure("render", rank, err)) {
        ivr_chunks_failed(rank, fs);
        return -1;
    }
    int rc = render_frame_chunked(rd->render, cam, &rp, &s, fs->chunks > 0 ? &chunks : NULL,
                                  fs->rgba, &times, err);
    if (rc)
        return rc;
    stats->seconds[STAGE_UPLOAD] += times.upload; /* the packed gradients, once */
    stats->seconds[STAGE_RENDER] += times.render;
    stats->seconds[STAGE_READBACK] += times.readback;
    stats->samples += times.samples;
    gradient_use_add(&stats->gradients, &times.gradients);
    *bounds = r;
    return 0;
}

/* The --composite strategy's rounds (radix-k, binary swap for powers of
 * two, or direct send) over the ranks of this local ID, in this view's k-d
 * order. Collective. */
static int ivr_composite(const ivr_options *opt, const ivr_plan_state *plan, int rank,
                         ivr_frame_state *fs, stats_rank *stats, const ivr_camera *cam,
                         ivr_rect bounds, ivr_rect *region, ivr_err *err) {
    watchdog_stage("composite");
    const ivr_layout *lay = &plan->lay;
    int *order = malloc(sizeof *order * (size_t)lay->groups);
    if (!order)
        return ivr_fail(err, "out of memory for the compositing order");
    layout_composite_order(
        lay, cam, rank, composite_effective(opt->composite, lay->groups) == COMPOSITE_DIRECT_SEND,
        order);
    composite_result cr;
    int rc = composite_run(&fs->comp, fs->rgba, bounds, order, opt->use_bbox, &cr, err);
    free(order);
    if (rc)
        return -1;
    stats->seconds[STAGE_COMPOSITE] += cr.seconds;
    stats->bytes_composite += (uint64_t)cr.bytes_sent;
    stats->bytes_composite_bound += (uint64_t)cr.bytes_bound;
    stats->composite_frames++;
    stats->composite_in_place += (uint64_t)cr.in_place;
    *region = cr.region;
    return inject_failure("gather", rank, err);
}

/* Convert, gather, rearrange; rank 0 writes the image. Collective. */
static int ivr_gather_and_write(const ivr_options *opt, const ivr_plan_state *plan, int rank,
                                ivr_frame_state *fs, stats_rank *stats, ivr_rect region,
                                const char *path, ivr_err *err) {
    watchdog_stage("gather");
    float bg[3] = {(float)opt->bg[0], (float)opt->bg[1], (float)opt->bg[2]};
    gather_stats gs = {0};
    if (gather_run(&fs->gath, fs->rgba, plan->local, region, bg, &gs, err))
        return -1;
    stats->seconds[STAGE_CONVERT] += gs.convert_s;
    stats->seconds[STAGE_GATHER] += gs.gather_s;
    stats->seconds[STAGE_REARRANGE] += gs.rearrange_s;
    stats->bytes_gather += (uint64_t)gs.bytes_sent;
    if (rank != 0 || !path)
        return 0;
    double t = ivr_now();
    int rc = inject_failure("write", rank, err) ||
             image_write_png(path, fs->gath.screen, opt->width, opt->height, err);
    stats->seconds[STAGE_WRITE] += ivr_now() - t;
    if (rc == 0)
        stop_frame_done(path);
    return rc ? -1 : 0;
}

/* One line per frame on rank 0: wall seconds, frames per second, and the
 * slowest rank's render seconds with the samples of all ranks. */
static void ivr_progress(const ivr_options *opt, MPI_Comm comm, int rank, const stats_rank *stats,
                         int frame, double seconds, double render, uint64_t samples) {
    double slowest = 0;
    uint64_t total = 0;
    MPI_Reduce(&render, &slowest, 1, MPI_DOUBLE, MPI_MAX, 0, comm);
    MPI_Reduce(&samples, &total, 1, MPI_UINT64_T, MPI_SUM, 0, comm);
    if (rank == 0 && frame == opt->first_frame)
        printf("first frame %.3f s after start (load, upload and kernel build included)\n",
               stats->first_frame);
    if (rank == 0)
        printf("frame %d/%d: %.3f s, %.2f frames/s (render %.3f s, %llu samples)\n", frame + 1,
               opt->frames, seconds, 1.0 / seconds, slowest, (unsigned long long)total);
    fflush(stdout);
}

/* One frame, the same for the batch and the serve loop: render, composite,
 * gather; rank 0 writes it to path (NULL: leaves it in fs->gath.screen).
 * Collective; every failure is agreed. */
int ivr_frame(ivr_team *team, const ivr_options *opt, const ivr_plan_state *plan,
              const ivr_renderer *r, ivr_frame_state *fs, stats_rank *stats, const ivr_camera *cam,
              const char *path, ivr_err *err) {
    watchdog_stage("render");
    const int rank = team->rank;
    ivr_pixels px;
    ivr_rect bounds = {0, 0, 0, 0};
    int rc = -1;
    if (ivr_pattern(opt, plan, rank, fs, cam, &px, err))
        ivr_chunks_failed(rank, fs);
    else
        rc = ivr_render_partial(opt, plan, rank, r, fs, stats, cam, &px, &bounds, err);
    if (ivr_agree(team, rc < 0, err))
        return -1;
    if (rc == RENDER_STOPPED)
        return IVR_FRAME_CANCELLED;
    ivr_rect region;
    if (ivr_agree(team, ivr_composite(opt, plan, rank, fs, stats, cam, bounds, &region, err) != 0,
                  err) ||
        ivr_agree(team, ivr_gather_and_write(opt, plan, rank, fs, stats, region, path, err) != 0,
                  err))
        return -1;
    return 0;
}

int ivr_render_frames(ivr_team *team, const ivr_options *o, const ivr_plan_state *plan,
                      const ivr_renderer *r, ivr_frame_state *fs, stats_rank *stats, double start,
                      ivr_err *err) {
    ivr_camera cam;
    int failed = camera_setup(&o->camera, plan->world_lo, plan->world_hi, o->width, o->height, &cam,
                              err) != 0;
    if (ivr_agree(team, failed, err))
        return -1;
    double center[3];
    for (int a = 0; a < 3; a++)
        center[a] = 0.5 * (plan->world_lo[a] + plan->world_hi[a]);
    for (int f = 0; f < o->frames; f++) {
        double t0 = ivr_now(), render0 = stats->seconds[STAGE_RENDER];
        uint64_t samples0 = stats->samples;
        if (f > 0)
            camera_orbit(&cam, center, o->orbit / o->frames);
        if (f < o->first_frame) /* --first-frame: the camera turns as it did */
            continue;
        char path[4096];
        image_frame_path(o->output, f, o->frames, path, sizeof path);
        if (ivr_frame(team, o, plan, r, fs, stats, &cam, path, err))
            return -1;
        if (f == o->first_frame)
            stats->first_frame = ivr_now() - start;
        if (o->frames > 1)
            ivr_progress(o, team->comm, team->rank, stats, f, ivr_now() - t0,
                         stats->seconds[STAGE_RENDER] - render0, stats->samples - samples0);
    }
    return 0;
}
