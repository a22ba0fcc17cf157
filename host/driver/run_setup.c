/* The stages before the first frame (host/driver/run.h): the plan (header,
 * layout, outputs), the device, the member-lattice filter and the load, the
 * transfer function's table and the upload. */
#include "driver/run.h"
#include "base/stop.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "plan/interleave_advice.h"
#include "base/clock.h"
#include "output/image.h"
#include "base/inject.h"
#include "base/watchdog.h"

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

/* A named --view needs the anatomical frame it is named in. */
static int ivr_check_named_view(const ivr_run *run, ivr_err *err) {
    const double *a = run->info.anterior;
    if (!run->opt.camera.view_name[0] || a[0] != 0 || a[1] != 0 || a[2] != 0)
        return 0;
    return ivr_fail(err,
                    "--view %s: %s has no anatomical frame (its NRRD space is not RAS, LAS or "
                    "LPS); use --view AZ,EL",
                    run->opt.camera.view_name, run->opt.volume);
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
    layout_request req = {.ranks = run->ranks,
                          .interleave = run->opt.interleave,
                          .volume_interleave = run->opt.volume_interleave,
                          .width = run->opt.width,
                          .height = run->opt.height};
    if (layout_init(&req, &run->info, &run->lay, err) ||
        composite_schedule_of(run->opt.composite, &run->lay, &run->schedule, err))
        return -1;
    run->group = layout_group_of(&run->lay, run->rank);
    run->local = layout_local_of(&run->lay, run->rank);
    layout_brick(&run->lay, run->group, &run->brick);
    layout_member(&run->lay, run->group, run->local, &run->member);
    layout_world_box(&run->lay, run->world_lo, run->world_hi);
    run->step = run->opt.step * ivr_finest_spacing(run) * run->member.step_scale;
    return 0;
}

/* The render table's span and size for this volume (tf_table_span); with
 * missing voxels it starts at their reserved value, one entry below the
 * transfer function's first point (docs/design.md: Missing values). */
static void ivr_table_span(const ivr_run *run, const tf_function *tf, double *lo, double *hi,
                           int *entries) {
    tf_table_span(tf, voxel_memory_type(run->info.type) == IVR_U8, lo, hi, entries);
    if (!run->info.missing.active)
        return;
    *lo = run->info.missing.reserved;
    if (!(*hi > *lo))
        *hi = *lo + 1;
}

/* The reserved value and floor for this transfer function: the floor (its
 * first point) lands on the table's middle entry, the reserved value on
 * entry 0, as far below (docs/design.md: Missing values). */
static void ivr_missing_values(const tf_function *tf, ivr_missing *m) {
    double lo, hi;
    int entries;
    tf_table_span(tf, 0, &lo, &hi, &entries);
    int mid = entries / 2;
    m->floor = (float)lo;
    m->reserved = (float)(lo - (hi - lo) * mid / (entries - 1 - mid));
    if (!(m->reserved < m->floor)) /* lo so large that the step rounds away */
        m->reserved = nextafterf(m->floor, -INFINITY);
}

/* The table entry the floor falls on (0 when missing voxels are off). */
static int ivr_floor_entry(const ivr_run *run, double lo, double hi, int entries) {
    if (!run->info.missing.active)
        return 0;
    double e = floor((run->info.missing.floor - lo) * (entries - 1) / (hi - lo) + 0.5);
    return e < 0 ? 0 : e > entries - 1 ? entries - 1 : (int)e;
}

/* Entries 0 .. f - 1 fade from transparent (the reserved value) to the
 * floor's opacity, with its colour: a sample between a missing voxel and
 * one at the floor is as opaque as the data's share of it. */
static void ivr_fade_table(tf_table *t, int f) {
    const float *top = t->rgba + 4 * (size_t)f;
    for (int e = 0; e < f; e++) {
        float *p = t->rgba + 4 * (size_t)e;
        p[0] = top[0], p[1] = top[1], p[2] = top[2];
        p[3] = top[3] * (float)e / (float)f;
    }
}

/* The same for the opacity filter's extinction and transmittance. */
static void ivr_fade_filter(filter_spec *fs, int f) {
    double a_top = 1 - exp(-(double)fs->sigma[f]);
    for (int e = 0; e < f; e++) {
        double a = a_top * e / f, sigma = a > 0 ? -log1p(-a) : 0.0;
        fs->sigma[e] = (float)sigma;
        fs->trans[e] = (float)exp(-fs->length * sigma);
    }
}

void ivr_auto_spec(const ivr_run *run, tf_auto_spec *a) {
    const range_marks *m = &run->range.marks;
    memcpy(a->at, m->at, sizeof a->at);
    a->falling = m->background == RANGE_BG_HIGH;
    double unit = run->opt.opacity_unit > 0 ? run->opt.opacity_unit : ivr_finest_spacing(run);
    double extent = 0;
    for (int k = 0; k < 3; k++)
        extent += (run->info.dims[k] - 1) * run->info.spacing[k] / 3;
    a->opacity = tf_auto_opacity(extent / unit);
}

/* The command line's transfer function (a new tf_function, or NULL). */
tf_function *ivr_load_tf(ivr_run *run, ivr_err *err) {
    tf_function *tf = malloc(sizeof *tf);
    if (!tf) {
        ivr_fail(err, "out of memory");
        return NULL;
    }
    tf_auto_spec autos;
    ivr_auto_spec(run, &autos);
    if (tf_load_with(ivr_tf_name(run), run->range.lo, run->range.hi, &autos, tf, err) == 0)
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
    if (rc == 0) /* the reserved value is empty space */
        ivr_fade_filter(f, ivr_floor_entry(run, lo, hi, entries));
    free(tf);
    return rc;
}

/* The shortest text of v that reads back as the same float. */
static void ivr_float_text(double v, char *out, size_t len) {
    for (int digits = 6; digits <= 9; digits++) {
        snprintf(out, len, "%.*g", digits, v);
        if ((float)strtod(out, NULL) == (float)v)
            return;
    }
}

/* A range end that looks like a fill value: say how to mark it missing
 * (rank 0, before rendering; docs/design.md: Missing values). */
static void ivr_hint_fill(const ivr_run *run) {
    for (int side = 0; side < 2 && run->rank == 0; side++) {
        if (!range_looks_like_fill(&run->opt.range, &run->range, side))
            continue;
        double v = side ? run->range.hi : run->range.lo;
        uint64_t at = side ? run->range.at_max : run->range.at_min;
        char text[32];
        ivr_float_text(v, text, sizeof text);
        fprintf(stderr,
                "warning: --range auto: its %s end %s is the data's %s, held by %.1f %% of the "
                "voxels, and looks like a fill value; if it marks missing data, add --fill %s "
                "(transparent, outside the range)\n",
                side ? "high" : "low", text, side ? "maximum" : "minimum",
                100.0 * (double)at / (double)run->range.counted, text);
    }
}

/* After the scan: missing voxels (NaN, --fill) switch the reserved value
 * on, for float memory (docs/design.md: Missing values). */
static int ivr_plan_missing(ivr_run *run, ivr_err *err) {
    ivr_missing *m = &run->info.missing;
    memset(m, 0, sizeof *m);
    if (run->range.nan + run->range.fill == 0)
        return 0;
    tf_function *tf = ivr_load_tf(run, err);
    if (!tf)
        return -1;
    m->has_fill = run->opt.range.has_fill;
    m->fill = (float)run->opt.range.fill;
    ivr_missing_values(tf, m);
    m->active = 1;
    free(tf);
    return 0;
}

int ivr_scan_range(ivr_run *run, ivr_err *err) {
    watchdog_stage("range");
    if (run->opt.range.has_fill && voxel_memory_type(run->info.type) != IVR_F32)
        return ivr_fail(err,
                        "--fill %g: this volume is %s, whose values all show; --fill is for float "
                        "and int16 volumes (ivr-convert IN OUT.nrrd --fill %g --type float writes "
                        "the missing voxels as NaN)",
                        run->opt.range.fill, voxel_type_name(run->info.type), run->opt.range.fill);
    if (load_range(MPI_COMM_WORLD, &run->info, &run->opt.range, &run->range, err))
        return -1;
    ivr_hint_fill(run);
    return ivr_plan_missing(run, err);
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
    if (tf_table_build(tf, lo, hi, entries, run->step, unit, &run->table, err))
        return -1;
    ivr_fade_table(&run->table, ivr_floor_entry(run, lo, hi, entries));
    return 0;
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
        ivr_check_output(run, err) || ivr_check_named_view(run, err))
        return -1;
    if (run->series && run->opt.first_frame >= run->opt.frames)
        return ivr_fail(err, "--first-frame %d is past the series' last frame (%d frames: 0 to %d)",
                        run->opt.first_frame, run->opt.frames, run->opt.frames - 1);
    stop_frames(run->opt.frames, run->opt.first_frame, options_is_movie(run->opt.output));
    if (ivr_make_layout(run, err))
        return -1;
    char warning[IVR_ERR_LEN];
    if (run->rank == 0 && advice_interleave(&run->lay, warning, sizeof warning))
        fprintf(stderr, "warning: %s\n", warning);
    return 0;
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
    memory_request mem = {.info = &run->info,
                          .lay = &run->lay,
                          .schedule = &run->schedule,
                          .filter = o->filter,
                          .range = &o->range,
                          .composite = o->composite,
                          .series = run->series != NULL,
                          .preintegrated = o->classification == RENDER_PREINTEGRATED};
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
