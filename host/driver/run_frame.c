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
static int ivr_partial_image(ivr_run *run, const ivr_pixels *px, ivr_err *err) {
    if (run->rgba_own)
        free(run->rgba);
    run->rgba = composite_image(&run->comp);
    run->rgba_own = run->rgba == NULL;
    if (run->rgba_own)
        run->rgba =
            malloc(sizeof(float) * 4 * (size_t)px->lattice.compact[0] * px->lattice.compact[1]);
    return run->rgba ? 0 : ivr_fail(err, "out of memory for a partial image");
}

/* The compositing and gathering contexts depend on the pixel pattern, which
 * follows the view: they are rebuilt only when the pattern changes. */
static int ivr_pattern(ivr_run *run, const ivr_camera *cam, ivr_pixels *px, ivr_err *err) {
    layout_pixels(&run->lay, cam, run->local, px);
    if (px->first_axis == run->pattern_axis)
        return 0;
    ivr_release_contexts(run);
    ivr_pixel_lattice lat[IVR_LAYOUT_SUMMARY_MEMBERS * 16];
    int m = run->lay.members;
    if (m > (int)(sizeof lat / sizeof lat[0]))
        return ivr_fail(err, "%d members per group is more than ivr supports", m);
    for (int l = 0; l < m; l++) {
        ivr_pixels p;
        layout_pixels(&run->lay, cam, l, &p);
        lat[l] = p.lattice;
    }
    const composite_schedule *sched = &run->schedule;
    if (inject_failure("composite", run->rank, err) ||
        composite_init(&run->comp, run->peers, px->lattice.compact[0], px->lattice.compact[1],
                       sched->radix, sched->rounds, err))
        return -1;
    if (gather_init(&run->gath, MPI_COMM_WORLD, run->opt.width, run->opt.height, lat, m, err)) {
        composite_free(&run->comp);
        return -1;
    }
    run->pattern_axis = px->first_axis;
    return ivr_partial_image(run, px, err);
}

/* Between two pieces of a served frame's render (render_chunks): every
 * rank says whether it failed, rank 0 also whether its server asked to
 * stop; all stop together. Collective. */
static int ivr_chunk_boundary(void *user, int failed) {
    ivr_run *run = user;
    int mine = failed || (run->rank == 0 && serve_cancel_requested(run->server)), any = 0;
    MPI_Allreduce(&mine, &any, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
    return any;
}

/* A rank that failed before its render still takes part in the first
 * boundary of a chunked frame, where every rank then stops. */
static void ivr_chunks_failed(ivr_run *run) {
    if (run->frame_chunks > 0)
        ivr_chunk_boundary(run, 1);
}

/* 0, -1, or RENDER_STOPPED (every rank alike, unless one failed). */
static int ivr_render_partial(ivr_run *run, const ivr_camera *cam, const ivr_pixels *px,
                              ivr_rect *bounds, ivr_err *err) {
    const ivr_options *o = &run->opt;
    ivr_rect r;
    layout_brick_rect(cam, px, &run->brick, &r);
    render_pixels rp = {.lattice = px->lattice, .cast = r};
    render_settings s = {.step = run->step,
                         .ert = o->ert,
                         .shade = o->shade,
                         .ambient = o->ambient,
                         .diffuse = o->diffuse,
                         .specular = o->specular,
                         .specular_power = o->specular_power,
                         .skip_empty = o->skip_empty,
                         .renderer = o->renderer,
                         .mem_limit = run->gradient_limit,
                         .gradients = o->gradients,
                         .classification = o->classification};
    render_times times = {0};
    render_chunks chunks = {
        .chunks = run->frame_chunks, .boundary = ivr_chunk_boundary, .user = run};
    if (inject_failure("render", run->rank, err)) {
        ivr_chunks_failed(run);
        return -1;
    }
    int rc = render_frame_chunked(run->render, cam, &rp, &s, run->frame_chunks > 0 ? &chunks : NULL,
                                  run->rgba, &times, err);
    if (rc)
        return rc;
    run->stats.seconds[STAGE_UPLOAD] += times.upload; /* the packed gradients, once */
    run->stats.seconds[STAGE_RENDER] += times.render;
    run->stats.seconds[STAGE_READBACK] += times.readback;
    run->stats.samples += times.samples;
    gradient_use_add(&run->stats.gradients, &times.gradients);
    *bounds = r;
    return 0;
}

/* The --composite strategy's rounds (radix-k, binary swap for powers of
 * two, or direct send) over the ranks of this local ID, in this view's k-d
 * order. Collective. */
static int ivr_composite(ivr_run *run, const ivr_camera *cam, ivr_rect bounds, ivr_rect *region,
                         ivr_err *err) {
    watchdog_stage("composite");
    int *order = malloc(sizeof *order * (size_t)run->lay.groups);
    if (!order)
        return ivr_fail(err, "out of memory for the compositing order");
    layout_composite_order(
        &run->lay, cam, run->rank,
        composite_effective(run->opt.composite, run->lay.groups) == COMPOSITE_DIRECT_SEND, order);
    composite_result cr;
    int rc = composite_run(&run->comp, run->rgba, bounds, order, run->opt.use_bbox, &cr, err);
    free(order);
    if (rc)
        return -1;
    run->stats.seconds[STAGE_COMPOSITE] += cr.seconds;
    run->stats.bytes_composite += (uint64_t)cr.bytes_sent;
    run->stats.bytes_composite_bound += (uint64_t)cr.bytes_bound;
    run->stats.composite_frames++;
    run->stats.composite_in_place += (uint64_t)cr.in_place;
    *region = cr.region;
    return inject_failure("gather", run->rank, err);
}

/* Convert, gather, rearrange; rank 0 writes the image. Collective. */
static int ivr_gather_and_write(ivr_run *run, ivr_rect region, const char *path, ivr_err *err) {
    watchdog_stage("gather");
    float bg[3] = {(float)run->opt.bg[0], (float)run->opt.bg[1], (float)run->opt.bg[2]};
    gather_stats gs = {0};
    if (gather_run(&run->gath, run->rgba, run->local, region, bg, &gs, err))
        return -1;
    run->stats.seconds[STAGE_CONVERT] += gs.convert_s;
    run->stats.seconds[STAGE_GATHER] += gs.gather_s;
    run->stats.seconds[STAGE_REARRANGE] += gs.rearrange_s;
    run->stats.bytes_gather += (uint64_t)gs.bytes_sent;
    if (run->rank != 0 || !path)
        return 0;
    double t = ivr_now();
    int rc = inject_failure("write", run->rank, err) ||
             image_write_png(path, run->gath.screen, run->opt.width, run->opt.height, err);
    run->stats.seconds[STAGE_WRITE] += ivr_now() - t;
    if (rc == 0)
        stop_frame_done(path);
    return rc ? -1 : 0;
}

/* One line per frame on rank 0: wall seconds, frames per second, and the
 * slowest rank's render seconds with the samples of all ranks. */
static void ivr_progress(ivr_run *run, int frame, double seconds, double render, uint64_t samples) {
    double slowest = 0;
    uint64_t total = 0;
    MPI_Reduce(&render, &slowest, 1, MPI_DOUBLE, MPI_MAX, 0, MPI_COMM_WORLD);
    MPI_Reduce(&samples, &total, 1, MPI_UINT64_T, MPI_SUM, 0, MPI_COMM_WORLD);
    if (run->rank == 0 && frame == run->opt.first_frame)
        printf("first frame %.3f s after start (load, upload and kernel build included)\n",
               run->stats.first_frame);
    if (run->rank == 0)
        printf("frame %d/%d: %.3f s, %.2f frames/s (render %.3f s, %llu samples)\n", frame + 1,
               run->opt.frames, seconds, 1.0 / seconds, slowest, (unsigned long long)total);
    fflush(stdout);
}

/* One frame, the same for the batch and the serve loop: render, composite,
 * gather; rank 0 writes it to path (NULL: leaves it in run->gath.screen).
 * Collective; every failure is agreed. */
int ivr_frame(ivr_run *run, const ivr_camera *cam, const char *path, ivr_err *err) {
    watchdog_stage("render");
    ivr_pixels px;
    ivr_rect bounds = {0, 0, 0, 0};
    int rc = -1;
    if (ivr_pattern(run, cam, &px, err))
        ivr_chunks_failed(run);
    else
        rc = ivr_render_partial(run, cam, &px, &bounds, err);
    if (ivr_agree(run, rc < 0, err))
        return -1;
    if (rc == RENDER_STOPPED)
        return IVR_FRAME_CANCELLED;
    ivr_rect region;
    if (ivr_agree(run, ivr_composite(run, cam, bounds, &region, err) != 0, err) ||
        ivr_agree(run, ivr_gather_and_write(run, region, path, err) != 0, err))
        return -1;
    return 0;
}

int ivr_render_frames(ivr_run *run, ivr_err *err) {
    const ivr_options *o = &run->opt;
    ivr_camera cam;
    int failed =
        camera_setup(&o->camera, run->world_lo, run->world_hi, o->width, o->height, &cam, err) != 0;
    if (ivr_agree(run, failed, err))
        return -1;
    double center[3];
    for (int a = 0; a < 3; a++)
        center[a] = 0.5 * (run->world_lo[a] + run->world_hi[a]);
    for (int f = 0; f < o->frames; f++) {
        double t0 = ivr_now(), render0 = run->stats.seconds[STAGE_RENDER];
        uint64_t samples0 = run->stats.samples;
        if (f > 0)
            camera_orbit(&cam, center, o->orbit / o->frames);
        if (f < o->first_frame) /* --first-frame: the camera turns as it did */
            continue;
        char path[4096];
        image_frame_path(o->output, f, o->frames, path, sizeof path);
        if (ivr_frame(run, &cam, path, err))
            return -1;
        if (f == o->first_frame)
            run->stats.first_frame = ivr_now() - run->start;
        if (o->frames > 1)
            ivr_progress(run, f, ivr_now() - t0, run->stats.seconds[STAGE_RENDER] - render0,
                         run->stats.samples - samples0);
    }
    return 0;
}
