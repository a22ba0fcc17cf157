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
static int ivr_check_output(const ivr_options *opt, const ivr_volume_info *info, ivr_err *err) {
    const char *inputs[] = {opt->volume, info->data_path, opt->tf};
    const char *outputs[] = {opt->output, opt->stats};
    if (opt->stats && !strcmp(opt->stats, opt->output))
        return ivr_fail(err, "%s: --stats and -o name the same file", opt->stats);
    for (int o = 0; o < 2; o++)
        if (outputs[o] && image_check_output(outputs[o], inputs, 3, err))
            return -1;
    return 0;
}

/* A named --view needs the anatomical frame it is named in. */
static int ivr_check_named_view(const ivr_options *opt, const ivr_volume_info *info, ivr_err *err) {
    const double *a = info->anterior;
    if (!opt->camera.view_name[0] || a[0] != 0 || a[1] != 0 || a[2] != 0)
        return 0;
    return ivr_fail(err,
                    "--view %s: %s has no anatomical frame (its NRRD space is not RAS, LAS or "
                    "LPS); use --view AZ,EL",
                    opt->camera.view_name, opt->volume);
}

/* What the camera needs beyond the flags: the orbit it must frame and,
 * for anatomical volumes, the face in front with superior up. */
static void ivr_camera_request(ivr_options *opt, const ivr_volume_info *info) {
    camera_request *c = &opt->camera;
    c->orbit_deg = opt->orbit;
    c->orbit_frames = opt->frames;
    memcpy(c->base_front, info->anterior, sizeof c->base_front);
    memcpy(c->base_up, info->superior, sizeof c->base_up);
}

int ivr_make_layout(ivr_options *opt, const ivr_volume_info *info, const ivr_team *team,
                    ivr_plan_state *plan, ivr_err *err) {
    ivr_camera_request(opt, info);
    layout_request req = ivr_layout_request(opt, team->ranks, opt->width, opt->height);
    if (layout_init(&req, info, &plan->lay, err) ||
        composite_schedule_of(opt->composite, &plan->lay, &plan->schedule, err))
        return -1;
    plan->group = layout_group_of(&plan->lay, team->rank);
    plan->local = layout_local_of(&plan->lay, team->rank);
    layout_brick(&plan->lay, plan->group, &plan->brick);
    layout_member(&plan->lay, plan->group, plan->local, &plan->member);
    layout_world_box(&plan->lay, plan->world_lo, plan->world_hi);
    plan->step = opt->step * ivr_finest_spacing(info) * plan->member.step_scale;
    return 0;
}

/* The render table's span and size for this volume (tf_table_span); with
 * missing voxels it starts at their reserved value, one entry below the
 * transfer function's first point (docs/design.md: Missing values). */
static void ivr_table_span(const ivr_volume_info *info, const tf_function *tf, double *lo,
                           double *hi, int *entries) {
    tf_table_span(tf, voxel_memory_type(info->type) == IVR_U8, lo, hi, entries);
    if (!info->missing.active)
        return;
    *lo = info->missing.reserved;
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
static int ivr_floor_entry(const ivr_missing *missing, double lo, double hi, int entries) {
    if (!missing->active)
        return 0;
    double e = floor((missing->floor - lo) * (entries - 1) / (hi - lo) + 0.5);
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
    filter_keep_build(fs);
}

void ivr_auto_spec(const ivr_options *opt, const ivr_source *source, tf_auto_spec *a) {
    const range_marks *m = &source->range.marks;
    const ivr_volume_info *info = &source->info;
    memcpy(a->at, m->at, sizeof a->at);
    a->falling = m->background == RANGE_BG_HIGH;
    double unit = opt->opacity_unit > 0 ? opt->opacity_unit : ivr_finest_spacing(info);
    double extent = 0;
    for (int k = 0; k < 3; k++)
        extent += (info->dims[k] - 1) * info->spacing[k] / 3;
    a->opacity = tf_auto_opacity(extent / unit);
}

/* The command line's transfer function (a new tf_function, or NULL). */
tf_function *ivr_load_tf(const ivr_options *opt, const ivr_source *source, ivr_err *err) {
    tf_function *tf = malloc(sizeof *tf);
    if (!tf) {
        ivr_fail(err, "out of memory");
        return NULL;
    }
    tf_auto_spec autos;
    ivr_auto_spec(opt, source, &autos);
    if (tf_load_with(ivr_tf_name(opt), source->range.lo, source->range.hi, &autos, tf, err) == 0)
        return tf;
    free(tf);
    return NULL;
}

/* The member-lattice filter; the opacity filter reads the transfer function
 * over the render table's span (docs/design.md: Volume interleaving). */
static int ivr_make_filter(const ivr_options *opt, const ivr_source *source,
                           const ivr_member *member, filter_spec *f, ivr_err *err) {
    if (opt->filter != FILTER_OPACITY) {
        filter_plain(opt->filter, f);
        return 0;
    }
    tf_function *tf = ivr_load_tf(opt, source, err);
    if (!tf)
        return -1;
    const ivr_volume_info *info = &source->info;
    double lo, hi, unit = opt->opacity_unit > 0 ? opt->opacity_unit : ivr_finest_spacing(info);
    int entries;
    ivr_table_span(info, tf, &lo, &hi, &entries);
    double length = member->step_scale * ivr_finest_spacing(info) / unit;
    int rc =
        filter_opacity_build(tf, lo, hi, entries, length, voxel_memory_type(info->type), f, err);
    if (rc == 0) /* the reserved value is empty space */
        ivr_fade_filter(f, ivr_floor_entry(&info->missing, lo, hi, entries));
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
static void ivr_hint_fill(const ivr_options *opt, const range_result *range, int rank) {
    for (int side = 0; side < 2 && rank == 0; side++) {
        if (!range_looks_like_fill(&opt->range, range, side))
            continue;
        double v = side ? range->hi : range->lo;
        uint64_t at = side ? range->at_max : range->at_min;
        char text[32];
        ivr_float_text(v, text, sizeof text);
        fprintf(stderr,
                "warning: --range auto: its %s end %s is the data's %s, held by %.1f %% of the "
                "voxels, and looks like a fill value; if it marks missing data, add --fill %s "
                "(transparent, outside the range)\n",
                side ? "high" : "low", text, side ? "maximum" : "minimum",
                100.0 * (double)at / (double)range->counted, text);
    }
}

/* After the scan: missing voxels (NaN, --fill) switch the reserved value
 * on, for float memory (docs/design.md: Missing values). */
static int ivr_plan_missing(const ivr_options *opt, ivr_source *source, ivr_err *err) {
    ivr_missing *m = &source->info.missing;
    memset(m, 0, sizeof *m);
    if (source->range.nan + source->range.fill == 0)
        return 0;
    tf_function *tf = ivr_load_tf(opt, source, err);
    if (!tf)
        return -1;
    m->has_fill = opt->range.has_fill;
    m->fill = (float)opt->range.fill;
    ivr_missing_values(tf, m);
    m->active = 1;
    free(tf);
    return 0;
}

int ivr_scan_range(const ivr_options *opt, const ivr_team *team, ivr_source *source, ivr_err *err) {
    watchdog_stage("range");
    const ivr_volume_info *info = &source->info;
    if (opt->range.has_fill && voxel_memory_type(info->type) != IVR_F32)
        return ivr_fail(err,
                        "--fill %g: this volume is %s, whose values all show; --fill is for float "
                        "and int16 volumes (ivr-convert IN OUT.nrrd --fill %g --type float writes "
                        "the missing voxels as NaN)",
                        opt->range.fill, voxel_type_name(info->type), opt->range.fill);
    if (load_range(team->comm, info, &opt->range, &source->range, err))
        return -1;
    ivr_hint_fill(opt, &source->range, team->message ? -1 : team->rank); /* the library: quiet */
    return ivr_plan_missing(opt, source, err);
}

int ivr_load(const ivr_options *opt, const ivr_team *team, const ivr_source *source,
             const ivr_plan_state *plan, ivr_loaded *loaded, stats_rank *stats, ivr_err *err) {
    watchdog_stage("load");
    load_stats ls = {0};
    const double t = ivr_now();
    const ivr_member *member = &plan->member;
    if (ivr_make_filter(opt, source, member, &loaded->filter, err) ||
        load_member(team->comm, &source->info, &plan->lay, member, &loaded->filter, &loaded->voxels,
                    &ls, err))
        return -1;
    render_brick *b = &loaded->rbrick;
    for (int a = 0; a < 3; a++) {
        b->dims[a] = member->held_dims[a];
        b->origin[a] = member->world_origin[a];
        b->spacing[a] = member->world_spacing[a];
        b->box_lo[a] = plan->brick.world_lo[a];
        b->box_hi[a] = plan->brick.world_hi[a];
    }
    b->type = voxel_memory_type(source->info.type);
    b->data = loaded->voxels;
    stats->voxels = member->held_voxels;
    stats->volume_bytes = member->held_voxels * voxel_type_size(b->type);
    stats->bytes_read = ls.bytes_read;
    loaded->collective_reads = ls.collective;
    stats->load_staging = ls.slab_bytes;
    loaded->first_load = ivr_now() - t;
    stats->seconds[STAGE_LOAD] = loaded->first_load + source->range.seconds;
    return 0;
}

int ivr_build_table(const ivr_options *opt, const ivr_volume_info *info, double step,
                    const tf_function *tf, tf_table *table, ivr_err *err) {
    double lo, hi;
    int entries;
    ivr_table_span(info, tf, &lo, &hi, &entries);
    double unit = opt->opacity_unit > 0 ? opt->opacity_unit : ivr_finest_spacing(info);
    tf_table_free(table);
    if (tf_table_build(tf, lo, hi, entries, step, unit, table, err))
        return -1;
    ivr_fade_table(table, ivr_floor_entry(&info->missing, lo, hi, entries));
    return 0;
}

static int ivr_prepare_tf(const ivr_options *opt, const ivr_source *source, double step,
                          tf_table *table, ivr_err *err) {
    tf_function *tf = ivr_load_tf(opt, source, err);
    int rc = tf ? ivr_build_table(opt, &source->info, step, tf, table, err) : -1;
    free(tf);
    return rc;
}

/* Header, layout and output checks: everything that can be refused before
 * any rank reads data. */
int ivr_plan(ivr_options *opt, const ivr_team *team, series **series, ivr_source *source,
             ivr_plan_state *plan, ivr_err *err) {
    watchdog_stage("plan");
    ivr_volume_info *info = &source->info;
    if (inject_failure("plan", team->rank, err) || series_open(opt, team->rank, series, err) ||
        volume_read_header_as(*series ? series_path(*series, 0) : opt->volume, &opt->request, info,
                              err) ||
        ivr_check_output(opt, info, err) || ivr_check_named_view(opt, info, err))
        return -1;
    if (*series && opt->first_frame >= opt->frames)
        return ivr_fail(err, "--first-frame %d is past the series' last frame (%d frames: 0 to %d)",
                        opt->first_frame, opt->frames, opt->frames - 1);
    stop_frames(opt->frames, opt->first_frame, options_is_movie(opt->output));
    if (ivr_make_layout(opt, info, team, plan, err))
        return -1;
    char warning[IVR_ERR_LEN];
    if (team->rank == 0 && advice_interleave(&plan->lay, warning, sizeof warning))
        fprintf(stderr, "warning: %s\n", warning);
    return 0;
}

int ivr_open_device(const ivr_options *opt, const ivr_volume_info *info, const ivr_member *member,
                    const ivr_team *team, ivr_renderer *r, ivr_err *err) {
    watchdog_stage("device");
    if (inject_failure("device", team->rank, err) ||
        device_open(opt->device, team->rank_on_node, &r->dev, err))
        return -1;
    r->dev_open = 1;
    r->dev.build_log = opt->verbose, r->dev.build_report = team->rank == 0;
    double limit = (double)r->dev.max_alloc;
    const char *what = "device's largest allocation"; /* --mem-limit: ivr_check_memory */
    return load_check_share(member, info->type, limit, what, team->rank, team->ranks,
                            opt->volume_interleave, err);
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

int ivr_check_memory(const ivr_options *o, const memory_request *without, const ivr_team *team,
                     memory_model *model, double *gradient_limit, ivr_err *err) {
    memory_request mem = *without;
    if (memory_check(team->comm, &mem, o->mem_limit, model, err))
        return -1;
    *gradient_limit = o->mem_limit;
    if (o->gradients != GRADIENT_PACKED || !(o->shade || o->serve))
        return 0;
    /* Packed gradients that do not fit are not refused but left out (render.c
     * shades by sampling and the statistics say why); the model counts them
     * where they fit. */
    memory_model with;
    mem.gradients = 1;
    if (memory_model_rank(&mem, team->rank, &with, err))
        return -1;
    *gradient_limit = ivr_gradient_budget(model, o->mem_limit);
    if (o->mem_limit <= 0 || (double)with.peak <= o->mem_limit)
        *model = with;
    return 0;
}

int ivr_prepare_device(const ivr_options *opt, const ivr_source *source, const ivr_plan_state *plan,
                       ivr_loaded *loaded, ivr_renderer *r, stats_rank *stats, ivr_err *err) {
    watchdog_stage("upload");
    if (ivr_prepare_tf(opt, source, plan->step, &r->table, err))
        return -1;
    render_times times = {0};
    if (render_create(&r->dev, &loaded->rbrick, &r->render, &times, err) ||
        render_set_tf(r->render, &r->table, &times, err))
        return -1;
    if (!render_uses_host_voxels(r->render)) { /* the device has its copy */
        free(loaded->voxels);
        loaded->voxels = NULL;
    }
    stats->seconds[STAGE_UPLOAD] = times.upload;
    return 0;
}
