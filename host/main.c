/* ivr: the driver. Parses the options, agrees on every error across ranks
 * before anyone waits on a peer, and runs the pipeline of docs/design.md
 * (Pipeline): layout, value range and load once, then per frame render,
 * composite, convert, gather, rearrange and write. One rank is the same
 * pipeline with one group. */
#include <mpi.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "camera.h"
#include "clock.h"
#include "composite.h"
#include "device.h"
#include "gather.h"
#include "image.h"
#include "inject.h"
#include "layout.h"
#include "load.h"
#include "memory.h"
#include "node.h"
#include "options.h"
#include "render.h"
#include "serve.h"
#include "series.h"
#include "stats.h"
#include "tf.h"
#include "volume.h"
#include "watchdog.h"

#define IVR_VERSION "0.2.0"

typedef struct {
    ivr_options opt;
    ivr_volume_info info;
    int rank, ranks, rank_on_node;
    ivr_layout lay;
    int group, local;
    ivr_brick brick;
    ivr_member member;
    filter_spec filter; /* the member-lattice filter every step loads with */
    void *voxels;
    render_brick rbrick;
    double world_lo[3], world_hi[3];
    range_result range; /* the source data's range the presets stretch over */
    double step;        /* this member's sample step (world units) */
    ivr_device dev;
    int dev_open;
    render_context *render;
    tf_table table;
    MPI_Comm peers; /* the ranks with this rank's local ID, ordered by group */
    composite_ctx comp;
    gather_ctx gath;
    int pattern_axis; /* first axis of the pixel pattern the contexts were made for */
    float *rgba;      /* the partial image: composite_image's memory, or rgba_own */
    int rgba_own;     /* rgba was allocated here */
    double start;     /* when the pipeline began: time to first frame counts from here */
    stats_rank stats;
    serve_frame served; /* --serve: the frame the contexts and the table were set up for */
    series *series;     /* a time series or a movie (host/series.h), else NULL */
    double first_load;  /* seconds the first volume's load took */
    int shown_step;     /* --serve: the series' step the renderer holds */
} ivr_run;

/* Every rank reports whether it failed; all fail together so nobody waits
 * on a peer that has given up. Rank 0 prints one message: the lowest rank's
 * that failed by itself, not one that only echoes a peer's failure. */
static int ivr_agree(ivr_run *run, int failed, const ivr_err *err) {
    int n = run->ranks;
    int key = !failed ? 2 * n : err->echo ? n + run->rank : run->rank, least = 0;
    MPI_Allreduce(&key, &least, 1, MPI_INT, MPI_MIN, MPI_COMM_WORLD);
    if (least == 2 * n)
        return 0;
    int who = least % n;
    char msg[IVR_ERR_LEN];
    if (run->rank == who)
        memcpy(msg, err->msg, sizeof msg);
    MPI_Bcast(msg, sizeof msg, MPI_CHAR, who, MPI_COMM_WORLD);
    if (run->rank == 0)
        fprintf(stderr, "ivr: %s\n", msg);
    return -1;
}

static double min3(const double v[3]) {
    double m = v[0] < v[1] ? v[0] : v[1];
    return m < v[2] ? m : v[2];
}

/* Outputs may not be inputs (the volume, its data file, the transfer
 * function) nor each other, and their folders must be writable: checked
 * before any work. */
static int ivr_check_output(ivr_run *run, ivr_err *err) {
    const char *inputs[] = {run->opt.volume, run->info.data_path, run->opt.tf};
    const char *outputs[] = {run->opt.output, run->opt.stats};
    if (run->opt.stats && !strcmp(run->opt.stats, run->opt.output))
        return ivr_fail(err, "%s: --stats and -o name the same file", run->opt.stats);
    for (int o = 0; o < 2; o++)
        if (outputs[o] && image_check_output(outputs[o], inputs, 3, err))
            return -1;
    return 0;
}

/* What the camera needs beyond the flags: the orbit it must frame and,
 * for anatomical volumes, the face in front with superior up. */
static void ivr_camera_request(ivr_run *run) {
    camera_request *c = &run->opt.camera;
    c->orbit_deg = run->opt.orbit;
    c->orbit_frames = run->opt.frames;
    memcpy(c->base_front, run->info.anterior, sizeof c->base_front);
    memcpy(c->base_up, run->info.superior, sizeof c->base_up);
}

static int ivr_make_layout(ivr_run *run, ivr_err *err) {
    ivr_camera_request(run);
    layout_request req = {run->ranks, run->opt.interleave, run->opt.volume_interleave,
                          run->opt.width, run->opt.height};
    int level_radix[IVR_LAYOUT_MAX_BITS], radix[COMPOSITE_MAX_ROUNDS], rounds = 0;
    if (layout_init(&req, &run->info, &run->lay, err) ||
        composite_plan(run->opt.composite, run->lay.groups, level_radix,
                       layout_radices(run->lay.groups, level_radix), radix, &rounds, err))
        return -1;
    run->group = layout_group_of(&run->lay, run->rank);
    run->local = layout_local_of(&run->lay, run->rank);
    layout_brick(&run->lay, run->group, &run->brick);
    layout_member(&run->lay, run->group, run->local, &run->member);
    layout_world_box(&run->lay, run->world_lo, run->world_hi);
    run->step = run->opt.step * min3(run->info.spacing) * run->member.step_scale;
    return 0;
}

static tf_function *ivr_load_tf(ivr_run *run, ivr_err *err);
static void ivr_table_span(const ivr_run *run, const tf_function *tf, double *lo, double *hi,
                           int *entries);

/* The member-lattice filter; the opacity filter reads the transfer function
 * over the render table's span (docs/design.md: Volume interleaving). */
static int ivr_make_filter(ivr_run *run, filter_spec *f, ivr_err *err) {
    if (run->opt.filter != FILTER_OPACITY) {
        filter_plain(run->opt.filter, f);
        return 0;
    }
    tf_function *tf = ivr_load_tf(run, err);
    if (!tf)
        return -1;
    double lo, hi,
        unit = run->opt.opacity_unit > 0 ? run->opt.opacity_unit : min3(run->info.spacing);
    int entries;
    ivr_table_span(run, tf, &lo, &hi, &entries);
    double length = run->member.step_scale * min3(run->info.spacing) / unit;
    int rc = filter_opacity_build(tf, lo, hi, entries, length, voxel_memory_type(run->info.type), f,
                                  err);
    free(tf);
    return rc;
}

static int ivr_load(ivr_run *run, ivr_err *err) {
    watchdog_stage("load");
    load_stats ls = {0};
    if (ivr_make_filter(run, &run->filter, err) ||
        load_member(MPI_COMM_WORLD, &run->info, &run->lay, &run->member, &run->filter, &run->voxels,
                    &ls, err))
        return -1;
    render_brick *b = &run->rbrick;
    for (int a = 0; a < 3; a++) {
        b->dims[a] = run->member.held_dims[a];
        b->origin[a] = run->member.world_origin[a];
        b->spacing[a] = run->member.world_spacing[a];
        b->box_lo[a] = run->brick.world_lo[a];
        b->box_hi[a] = run->brick.world_hi[a];
    }
    b->type = voxel_memory_type(run->info.type);
    b->data = run->voxels;
    run->stats.voxels = run->member.held_voxels;
    run->stats.volume_bytes = run->member.held_voxels * voxel_type_size(b->type);
    run->stats.bytes_read = ls.bytes_read;
    run->stats.load_staging = ls.slab_bytes;
    return 0;
}

/* The table covers the transfer function's control points (it is constant
 * outside them, as the clamped lookup is); 256 entries for 8-bit data. The
 * opacity is corrected for this member's step. */
static void ivr_table_span(const ivr_run *run, const tf_function *tf, double *lo, double *hi,
                           int *entries) {
    *lo = tf->points[0].value, *hi = tf->points[tf->count - 1].value;
    *entries = 4096;
    if (voxel_memory_type(run->info.type) == IVR_U8)
        *lo = 0, *hi = 255, *entries = 256;
    if (!(*hi > *lo))
        *hi = *lo + 1;
}

static int ivr_build_table(ivr_run *run, const tf_function *tf, ivr_err *err) {
    double lo, hi;
    int entries;
    ivr_table_span(run, tf, &lo, &hi, &entries);
    double unit = run->opt.opacity_unit > 0 ? run->opt.opacity_unit : min3(run->info.spacing);
    tf_table_free(&run->table);
    return tf_table_build(tf, lo, hi, entries, run->step, unit, &run->table, err);
}

/* The command line's transfer function (a new tf_function, or NULL). */
static tf_function *ivr_load_tf(ivr_run *run, ivr_err *err) {
    tf_function *tf = malloc(sizeof *tf);
    if (!tf) {
        ivr_fail(err, "out of memory");
        return NULL;
    }
    const char *spec = run->opt.tf ? run->opt.tf : "grey";
    if (tf_load(spec, run->range.lo, run->range.hi, tf, err) == 0)
        return tf;
    free(tf);
    return NULL;
}

static int ivr_prepare_tf(ivr_run *run, ivr_err *err) {
    tf_function *tf = ivr_load_tf(run, err);
    int rc = tf ? ivr_build_table(run, tf, err) : -1;
    free(tf);
    return rc;
}

/* Header, layout and output checks: everything that can be refused before
 * any rank reads data. */
static int ivr_plan(ivr_run *run, ivr_err *err) {
    watchdog_stage("plan");
    if (inject_failure("plan", run->rank, err) ||
        series_open(&run->opt, run->rank, &run->series, err) ||
        volume_read_header(run->series ? series_path(run->series, 0) : run->opt.volume, &run->info,
                           err) ||
        ivr_check_output(run, err))
        return -1;
    return ivr_make_layout(run, err);
}

static int ivr_open_device(ivr_run *run, ivr_err *err) {
    watchdog_stage("device");
    if (inject_failure("device", run->rank, err) ||
        device_open(run->opt.device, run->rank_on_node, &run->dev, err))
        return -1;
    run->dev_open = 1;
    run->dev.build_log = run->opt.verbose, run->dev.build_report = run->rank == 0;
    double limit = (double)run->dev.max_alloc;
    const char *what = "device's largest allocation"; /* --mem-limit: memory_check */
    return load_check_share(&run->member, run->info.type, limit, what, run->rank, run->ranks,
                            run->opt.volume_interleave, err);
}

static int ivr_prepare_device(ivr_run *run, ivr_err *err) {
    watchdog_stage("upload");
    if (ivr_prepare_tf(run, err))
        return -1;
    render_times times = {0};
    if (render_create(&run->dev, &run->rbrick, &run->render, &times, err) ||
        render_set_tf(run->render, &run->table, &times, err))
        return -1;
    if (!render_uses_host_voxels(run->render)) { /* the device has its copy */
        free(run->voxels);
        run->voxels = NULL;
    }
    run->stats.seconds[STAGE_UPLOAD] = times.upload;
    return 0;
}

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
    if (run->pattern_axis >= 0) {
        composite_free(&run->comp);
        gather_free(&run->gath);
    }
    run->pattern_axis = -1;
    ivr_pixel_lattice lat[IVR_LAYOUT_SUMMARY_MEMBERS * 16];
    int m = run->lay.members;
    if (m > (int)(sizeof lat / sizeof lat[0]))
        return ivr_fail(err, "%d members per group is more than ivr supports", m);
    for (int l = 0; l < m; l++) {
        ivr_pixels p;
        layout_pixels(&run->lay, cam, l, &p);
        lat[l] = p.lattice;
    }
    int level_radix[IVR_LAYOUT_MAX_BITS], radix[COMPOSITE_MAX_ROUNDS], rounds = 0;
    int levels = layout_radices(run->lay.groups, level_radix);
    if (inject_failure("composite", run->rank, err) ||
        composite_plan(run->opt.composite, run->lay.groups, level_radix, levels, radix, &rounds,
                       err) ||
        composite_init(&run->comp, run->peers, px->lattice.compact[0], px->lattice.compact[1],
                       radix, rounds, err))
        return -1;
    if (gather_init(&run->gath, MPI_COMM_WORLD, run->opt.width, run->opt.height, lat, m, err)) {
        composite_free(&run->comp);
        return -1;
    }
    run->pattern_axis = px->first_axis;
    return ivr_partial_image(run, px, err);
}

static int ivr_render_partial(ivr_run *run, const ivr_camera *cam, const ivr_pixels *px,
                              ivr_rect *bounds, ivr_err *err) {
    const ivr_options *o = &run->opt;
    ivr_rect r;
    layout_brick_rect(cam, px, &run->brick, &r);
    render_pixels rp = {px->lattice, r};
    render_settings s = {run->step,         o->ert,        o->shade,
                         o->ambient,        o->diffuse,    o->specular,
                         o->specular_power, o->skip_empty, o->renderer};
    render_times times = {0};
    if (inject_failure("render", run->rank, err) ||
        render_frame(run->render, cam, &rp, &s, run->rgba, &times, err))
        return -1;
    run->stats.seconds[STAGE_RENDER] += times.render;
    run->stats.seconds[STAGE_READBACK] += times.readback;
    run->stats.samples += times.samples;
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
    return rc ? -1 : 0;
}

/* One line per frame on rank 0: wall seconds, frames per second, and the
 * slowest rank's render seconds with the samples of all ranks. */
static void ivr_progress(ivr_run *run, int frame, double seconds, double render, uint64_t samples) {
    double slowest = 0;
    uint64_t total = 0;
    MPI_Reduce(&render, &slowest, 1, MPI_DOUBLE, MPI_MAX, 0, MPI_COMM_WORLD);
    MPI_Reduce(&samples, &total, 1, MPI_UINT64_T, MPI_SUM, 0, MPI_COMM_WORLD);
    if (run->rank == 0 && frame == 0)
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
static int ivr_frame(ivr_run *run, const ivr_camera *cam, const char *path, ivr_err *err) {
    watchdog_stage("render");
    ivr_pixels px;
    ivr_rect bounds = {0, 0, 0, 0};
    int failed = ivr_pattern(run, cam, &px, err) || ivr_render_partial(run, cam, &px, &bounds, err);
    if (ivr_agree(run, failed, err))
        return -1;
    ivr_rect region;
    if (ivr_agree(run, ivr_composite(run, cam, bounds, &region, err) != 0, err) ||
        ivr_agree(run, ivr_gather_and_write(run, region, path, err) != 0, err))
        return -1;
    return 0;
}

static int ivr_render_frames(ivr_run *run, ivr_err *err) {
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
        char path[4096];
        image_frame_path(o->output, f, o->frames, path, sizeof path);
        if (ivr_frame(run, &cam, path, err))
            return -1;
        if (f == 0)
            run->stats.first_frame = ivr_now() - run->start;
        if (o->frames > 1)
            ivr_progress(run, f, ivr_now() - t0, run->stats.seconds[STAGE_RENDER] - render0,
                         run->stats.samples - samples0);
    }
    return 0;
}

/* ---- time series (host/series.h; docs/design.md: Time series) ---- */

static int ivr_series_agree(void *user, int failed, ivr_err *err) {
    return ivr_agree(user, failed, err);
}

static int ivr_series_frame(void *user, const ivr_camera *cam, const uint8_t **rgb, ivr_err *err) {
    ivr_run *run = user;
    if (ivr_frame(run, cam, NULL, err))
        return -1;
    *rgb = run->gath.screen;
    return 0;
}

/* The next step's voxels replace the brick's; the old ones are freed once
 * the renderer no longer reads them. */
static int ivr_series_volume(void *user, series_step *step, ivr_err *err) {
    ivr_run *run = user;
    watchdog_stage("upload");
    void *old = run->voxels;
    run->rbrick.data = step->voxels;
    render_times times = {0};
    if (render_set_volume(run->render, &run->rbrick, step->block_min, step->block_max, &run->table,
                          &times, err)) {
        run->rbrick.data = old;
        return -1;
    }
    run->voxels = step->voxels, step->voxels = NULL;
    free(old);
    if (!render_uses_host_voxels(run->render)) { /* the device has its copy */
        free(run->voxels);
        run->voxels = NULL;
    }
    run->stats.seconds[STAGE_UPLOAD] += times.upload;
    return 0;
}

static void ivr_series_setup(ivr_run *run, series_context *c, series_pipeline *p) {
    *c = (series_context){&run->opt,     &run->info,    &run->lay,       &run->member,
                          run->world_lo, run->world_hi, &run->stats,     run->rank,
                          run->ranks,    run->start,    run->first_load, &run->filter};
    *p = (series_pipeline){run, ivr_series_agree, ivr_series_frame, ivr_series_volume};
}

static int ivr_series(ivr_run *run, ivr_err *err) {
    series_context c;
    series_pipeline p;
    ivr_series_setup(run, &c, &p);
    return series_render(run->series, &c, &p, err);
}

/* ---- --serve (host/serve.h; docs/design.md: Serving) ---- */

/* The command line as a served frame: where the page starts. */
static int ivr_serve_initial(ivr_run *run, serve_frame *f, ivr_err *err) {
    const ivr_options *o = &run->opt;
    *f = (serve_frame){.width = o->width,
                       .height = o->height,
                       .shade = o->shade,
                       .step = o->step,
                       .azimuth = o->camera.azimuth,
                       .elevation = o->camera.elevation,
                       .zoom = o->camera.zoom};
    tf_function *tf = ivr_load_tf(run, err);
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
    if (resized && run->pattern_axis >= 0) {
        composite_free(&run->comp);
        gather_free(&run->gath);
        run->pattern_axis = -1;
    }
    *was = *f;
    if (ivr_make_layout(run, err))
        return -1;
    if (!retable)
        return 0;
    tf_function *tf = malloc(sizeof *tf);
    if (!tf)
        return ivr_fail(err, "out of memory");
    serve_frame_tf(f, tf);
    render_times times = {0};
    int rc = ivr_build_table(run, tf, err) || render_set_tf(run->render, &run->table, &times, err);
    free(tf);
    return rc ? -1 : 0;
}

/* Rank 0 alone, before a frame is broadcast: what would fail on every rank. */
static int ivr_serve_check(void *user, const serve_frame *f, ivr_err *err) {
    ivr_run *run = user;
    layout_request req = {run->ranks, run->opt.interleave, run->opt.volume_interleave, f->width,
                          f->height};
    ivr_layout lay;
    camera_request c = run->opt.camera;
    c.has_eye = 0, c.has_view = 1, c.azimuth = f->azimuth, c.elevation = f->elevation;
    c.zoom = f->zoom;
    ivr_camera cam;
    int steps = run->series ? series_steps(run->series) : 1;
    if (f->time >= steps)
        return ivr_fail(err, "\"time\" %d: there %s %d step%s (0 to %d)", f->time,
                        steps == 1 ? "is" : "are", steps, steps == 1 ? "" : "s", steps - 1);
    return layout_init(&req, &run->info, &lay, err) ||
                   camera_setup(&c, run->world_lo, run->world_hi, f->width, f->height, &cam, err)
               ? -1
               : 0;
}

/* The series' step a frame asks for (the page's time slider), loaded on
 * every rank when it is not the one shown. Collective, agreed. */
static int ivr_serve_time(ivr_run *run, const serve_frame *f, ivr_err *err) {
    if (!run->series || f->time == run->shown_step)
        return 0;
    series_context c;
    series_pipeline p;
    ivr_series_setup(run, &c, &p);
    if (series_show_step(run->series, &c, &p, f->time, err))
        return -1;
    run->shown_step = f->time;
    return 0;
}

static void ivr_stage_seconds(const ivr_run *run, double s[3]) {
    const double *t = run->stats.seconds;
    s[0] = t[STAGE_RENDER] + t[STAGE_READBACK], s[1] = t[STAGE_COMPOSITE];
    s[2] = t[STAGE_CONVERT] + t[STAGE_GATHER] + t[STAGE_REARRANGE];
}

/* One served frame on every rank; rank 0 gets the image and the slowest
 * rank's seconds per stage. */
static int ivr_serve_frame(void *user, const serve_frame *f, serve_image *image, ivr_err *err) {
    ivr_run *run = user;
    double before[3], after[3], slowest[3];
    ivr_stage_seconds(run, before);
    uint64_t bytes[2] = {run->stats.bytes_composite, run->stats.bytes_gather}, total[2];
    ivr_camera cam;
    int failed =
        ivr_serve_apply(run, f, err) || camera_setup(&run->opt.camera, run->world_lo, run->world_hi,
                                                     f->width, f->height, &cam, err);
    if (ivr_agree(run, failed, err) || ivr_serve_time(run, f, err) ||
        ivr_frame(run, &cam, NULL, err))
        return -1;
    ivr_stage_seconds(run, after);
    for (int i = 0; i < 3; i++)
        after[i] -= before[i];
    bytes[0] = run->stats.bytes_composite - bytes[0], bytes[1] = run->stats.bytes_gather - bytes[1];
    MPI_Reduce(after, slowest, 3, MPI_DOUBLE, MPI_MAX, 0, MPI_COMM_WORLD);
    MPI_Reduce(bytes, total, 2, MPI_UINT64_T, MPI_SUM, 0, MPI_COMM_WORLD);
    if (run->rank != 0)
        return 0;
    *image = (serve_image){run->gath.screen,
                           f->width,
                           f->height,
                           run->ranks,
                           run->gath.headers,
                           run->gath.lattice,
                           {slowest[0], slowest[1], slowest[2], total[0], total[1]}};
    return 0;
}

/* Loads once, then renders what the browser asks for until a quit. */
static int ivr_serve(ivr_run *run, ivr_err *err) {
    serve_info info = {.volume = &run->info,
                       .range_lo = run->range.lo,
                       .range_hi = run->range.hi,
                       .data_min = run->range.min,
                       .data_max = run->range.max,
                       .ranks = run->ranks,
                       .groups = run->lay.groups,
                       .members = run->lay.members,
                       .device = run->dev.name,
                       .steps = 1};
    if (run->series)
        info.steps = series_steps(run->series), info.step_numbers = series_numbers(run->series);
    serve_address where = {run->opt.serve_bind, run->opt.serve_port};
    serve_server *server = NULL;
    int failed = ivr_serve_initial(run, &info.initial, err) ||
                 serve_start(run->rank, &where, &info, &server, err);
    run->served = info.initial; /* what ivr_prepare_device set up */
    if (ivr_agree(run, failed, err)) {
        serve_stop(server);
        return -1;
    }
    serve_pipeline pipeline = {run, ivr_serve_frame, ivr_serve_check};
    int rc = serve_loop(run->rank, server, &pipeline, err);
    serve_stop(server);
    return rc;
}

/* The layout's pixel pattern for the first frame's view, for the statistics. */
static int ivr_summarise_layout(ivr_run *run, ivr_layout_summary *sum) {
    ivr_camera cam;
    if (camera_setup(&run->opt.camera, run->world_lo, run->world_hi, run->opt.width,
                     run->opt.height, &cam, NULL))
        return -1;
    layout_summary(&run->lay, &cam, sum);
    return 0;
}

static int ivr_report(ivr_run *run, ivr_err *err) {
    watchdog_stage("report");
    stats_summary s = {0};
    run->stats.frame_bytes = memory_frame_bytes(run->render, &run->comp, &run->gath);
    if (stats_reduce(MPI_COMM_WORLD, &run->stats, &s, err))
        return -1;
    if (run->rank != 0 || (!run->opt.verbose && !run->opt.stats))
        return 0;
    s.ranks = run->ranks, s.interleave = run->opt.interleave;
    s.groups = run->lay.groups, s.members = run->lay.members, s.frames = run->opt.frames;
    s.width = run->opt.width, s.height = run->opt.height;
    s.mem_limit = run->opt.mem_limit;
    memcpy(s.dims, run->info.dims, sizeof s.dims);
    s.type = voxel_type_name(run->info.type);
    static const char *const range_modes[] = {"auto", "full", "fixed"};
    s.range_mode = range_modes[run->opt.range.mode];
    s.range_lo = run->range.lo, s.range_hi = run->range.hi;
    s.data_min = run->range.min, s.data_max = run->range.max, s.non_finite = run->range.non_finite;
    s.device = run->dev.name;
    s.renderer = run->opt.renderer == RENDER_SLICES ? "slices" : "raycast";
    s.filter = filter_name(run->opt.filter);
    s.composite = composite_strategy_name(composite_effective(run->opt.composite, run->lay.groups));
    s.composite_bound = composite_bound_model(run->opt.composite, run->lay.groups);
    ivr_layout_summary layout;
    s.layout = ivr_summarise_layout(run, &layout) == 0 ? &layout : NULL;
    s.series = series_stats(run->series);
    if (run->opt.verbose)
        stats_print_table(stdout, &s);
    return run->opt.stats ? stats_write_json(run->opt.stats, &s, err) : 0;
}

static void ivr_cleanup(ivr_run *run) {
    if (run->pattern_axis >= 0) {
        composite_free(&run->comp);
        gather_free(&run->gath);
    }
    if (run->peers != MPI_COMM_NULL)
        MPI_Comm_free(&run->peers);
    series_free(run->series);
    render_destroy(run->render);
    if (run->dev_open)
        device_close(&run->dev);
    tf_table_free(&run->table);
    filter_free(&run->filter);
    options_free(&run->opt);
    free(run->voxels);
    if (run->rgba_own)
        free(run->rgba);
}

/* Flags that print and stop; returns 1 when one was handled. */
static int ivr_informational(ivr_run *run, ivr_err *err, int *failed) {
    if (run->opt.help || run->opt.version) {
        if (run->rank == 0 && run->opt.help)
            options_usage(stdout);
        else if (run->rank == 0)
            printf("ivr %s\n", IVR_VERSION);
        return 1;
    }
    if (run->opt.list_devices) {
        if (run->rank == 0)
            *failed = device_list(stdout, err) != 0;
        return 1;
    }
    return 0;
}

/* The stages in order; each is agreed on by all ranks before the next. */
static int ivr_run_pipeline(ivr_run *run, ivr_err *err) {
    run->start = ivr_now();
    if (ivr_agree(run, ivr_plan(run, err) != 0, err))
        return -1;
    MPI_Comm_split(MPI_COMM_WORLD, run->local, run->group, &run->peers);
    memory_request mem = {&run->info,      &run->lay,          run->opt.filter,
                          &run->opt.range, run->opt.composite, run->series != NULL};
    if (ivr_agree(run, ivr_open_device(run, err) != 0, err) ||
        ivr_agree(run,
                  memory_check(MPI_COMM_WORLD, &mem, run->opt.mem_limit, &run->stats.memory, err) !=
                      0,
                  err))
        return -1;
    watchdog_stage("range");
    if (ivr_agree(run,
                  load_range(MPI_COMM_WORLD, &run->info, &run->opt.range, &run->range, err) != 0,
                  err))
        return -1;
    double t = ivr_now();
    if (ivr_agree(run, ivr_load(run, err) != 0, err))
        return -1;
    run->first_load = ivr_now() - t;
    run->stats.seconds[STAGE_LOAD] = run->first_load + run->range.seconds;
    if (ivr_agree(run, ivr_prepare_device(run, err) != 0, err) ||
        (run->opt.serve ? ivr_serve(run, err)
         : run->series  ? ivr_series(run, err)
                        : ivr_render_frames(run, err)))
        return -1;
    run->stats.seconds[STAGE_TOTAL] = ivr_now() - run->start;
    run->stats.cpu_seconds = stats_cpu_seconds();
    return ivr_agree(run, ivr_report(run, err) != 0, err);
}

int main(int argc, char **argv) {
    memory_before_mpi_init();
    load_before_mpi_init();
    /* Parsed before MPI_Init: a series' reader thread needs MPI_THREAD_MULTIPLE. */
    ivr_run *run = calloc(1, sizeof *run);
    ivr_err err = {0};
    int failed = options_parse(argc, argv, &run->opt, &err) != 0, provided;
    MPI_Init_thread(&argc, &argv, series_thread_level(&run->opt), &provided);
    run->peers = MPI_COMM_NULL;
    run->pattern_axis = -1;
    MPI_Comm_rank(MPI_COMM_WORLD, &run->rank);
    MPI_Comm_size(MPI_COMM_WORLD, &run->ranks);
    node_share share = node_share_cores(MPI_COMM_WORLD);
    run->rank_on_node = share.rank_on_node;
    run->stats.node_ranks = (uint64_t)share.node_ranks;
    run->stats.pocl_threads = (uint64_t)share.threads;
    watchdog_start(run->opt.stage_timeout, run->rank);
    watchdog_stage("options");
    int status = ivr_agree(run, failed, &err);
    if (status == 0 && ivr_informational(run, &err, &failed))
        status = ivr_agree(run, failed, &err);
    else if (status == 0)
        status = ivr_run_pipeline(run, &err);
    watchdog_stage("finalize");
    ivr_cleanup(run);
    free(run);
    MPI_Finalize();
    watchdog_stop();
    return status == 0 ? 0 : 1;
}
