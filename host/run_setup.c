/* The stages before the first frame (host/run.h): the plan (header,
 * layout, outputs), the device, the member-lattice filter and the load, the
 * transfer function's table and the upload. */
#include "run.h"
#include "stop.h"

#include <stdlib.h>
#include <string.h>

#include "clock.h"
#include "image.h"
#include "inject.h"
#include "watchdog.h"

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

int ivr_make_layout(ivr_run *run, ivr_err *err) {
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
    run->step = run->opt.step * ivr_finest_spacing(run) * run->member.step_scale;
    return 0;
}

/* The render table's span and size for this volume (tf_table_span). */
static void ivr_table_span(const ivr_run *run, const tf_function *tf, double *lo, double *hi,
                           int *entries) {
    tf_table_span(tf, voxel_memory_type(run->info.type) == IVR_U8, lo, hi, entries);
}

/* The command line's transfer function (a new tf_function, or NULL). */
tf_function *ivr_load_tf(ivr_run *run, ivr_err *err) {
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
        unit = run->opt.opacity_unit > 0 ? run->opt.opacity_unit : ivr_finest_spacing(run);
    int entries;
    ivr_table_span(run, tf, &lo, &hi, &entries);
    double length = run->member.step_scale * ivr_finest_spacing(run) / unit;
    int rc = filter_opacity_build(tf, lo, hi, entries, length, voxel_memory_type(run->info.type), f,
                                  err);
    free(tf);
    return rc;
}

int ivr_scan_range(ivr_run *run, ivr_err *err) {
    watchdog_stage("range");
    return load_range(MPI_COMM_WORLD, &run->info, &run->opt.range, &run->range, err);
}

int ivr_load(ivr_run *run, ivr_err *err) {
    watchdog_stage("load");
    load_stats ls = {0};
    const double t = ivr_now();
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
    run->first_load = ivr_now() - t;
    run->stats.seconds[STAGE_LOAD] = run->first_load + run->range.seconds;
    return 0;
}

int ivr_build_table(ivr_run *run, const tf_function *tf, ivr_err *err) {
    double lo, hi;
    int entries;
    ivr_table_span(run, tf, &lo, &hi, &entries);
    double unit = run->opt.opacity_unit > 0 ? run->opt.opacity_unit : ivr_finest_spacing(run);
    tf_table_free(&run->table);
    return tf_table_build(tf, lo, hi, entries, run->step, unit, &run->table, err);
}

static int ivr_prepare_tf(ivr_run *run, ivr_err *err) {
    tf_function *tf = ivr_load_tf(run, err);
    int rc = tf ? ivr_build_table(run, tf, err) : -1;
    free(tf);
    return rc;
}

/* Header, layout and output checks: everything that can be refused before
 * any rank reads data. */
int ivr_plan(ivr_run *run, ivr_err *err) {
    watchdog_stage("plan");
    if (inject_failure("plan", run->rank, err) ||
        series_open(&run->opt, run->rank, &run->series, err) ||
        volume_read_header(run->series ? series_path(run->series, 0) : run->opt.volume, &run->info,
                           err) ||
        ivr_check_output(run, err))
        return -1;
    if (run->series && run->opt.first_frame >= run->opt.frames)
        return ivr_fail(err, "--first-frame %d is past the series' last frame (%d frames: 0 to %d)",
                        run->opt.first_frame, run->opt.frames, run->opt.frames - 1);
    stop_frames(run->opt.frames, run->opt.first_frame, options_is_movie(run->opt.output));
    return ivr_make_layout(run, err);
}

int ivr_open_device(ivr_run *run, ivr_err *err) {
    watchdog_stage("device");
    if (inject_failure("device", run->rank, err) ||
        device_open(run->opt.device, run->rank_on_node, &run->dev, err))
        return -1;
    run->dev_open = 1;
    run->dev.build_log = run->opt.verbose, run->dev.build_report = run->rank == 0;
    double limit = (double)run->dev.max_alloc;
    const char *what = "device's largest allocation"; /* --mem-limit: ivr_check_memory */
    return load_check_share(&run->member, run->info.type, limit, what, run->rank, run->ranks,
                            run->opt.volume_interleave, err);
}

/* The budget render.c gives the packed gradients (brick plus gradients
 * within it): what --mem-limit leaves once everything else of this rank's
 * frames and its runtime allowance are counted, so that they are built
 * exactly where the model with them stays within the limit. */
static double ivr_gradient_budget(const memory_model *without, double limit) {
    const uint64_t *p = without->part;
    double others = (double)(p[MEMORY_RUNTIME] + without->phase[MEMORY_FRAMES] - p[MEMORY_VOLUME]);
    if (limit <= 0)
        return 0;
    return limit - others >= 1 ? limit - others : 1; /* 0 would mean no limit */
}

int ivr_check_memory(ivr_run *run, ivr_err *err) {
    const ivr_options *o = &run->opt;
    memory_request mem = {&run->info,   &run->lay,           o->filter, &o->range,
                          o->composite, run->series != NULL, 0};
    if (memory_check(MPI_COMM_WORLD, &mem, o->mem_limit, &run->stats.memory, err))
        return -1;
    run->gradient_limit = o->mem_limit;
    if (o->gradients != GRADIENT_PACKED || !(o->shade || o->serve))
        return 0;
    /* Packed gradients that do not fit are not refused but left out (render.c
     * shades by sampling and the statistics say why); the model counts them
     * where they fit. */
    memory_model with;
    mem.gradients = 1;
    if (memory_model_rank(&mem, run->rank, &with, err))
        return -1;
    run->gradient_limit = ivr_gradient_budget(&run->stats.memory, o->mem_limit);
    if (o->mem_limit <= 0 || (double)with.peak <= o->mem_limit)
        run->stats.memory = with;
    return 0;
}

int ivr_prepare_device(ivr_run *run, ivr_err *err) {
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
