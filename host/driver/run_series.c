/* The driver's side of a time series (host/driver/run.h; host/front/series.h;
 * docs/design.md: Time series): series.c schedules the steps and their
 * loads, and calls back here for the agreement, a frame and a new volume. */
#include "driver/run.h"

#include <stdlib.h>

#include "base/watchdog.h"

static int ivr_series_agree(void *user, int failed, ivr_err *err) {
    ivr_run *run = user;
    return ivr_agree(&run->team, failed, err);
}

static int ivr_series_frame(void *user, const ivr_camera *cam, const uint8_t **rgb, ivr_err *err) {
    ivr_run *run = user;
    if (ivr_frame(&run->team, &run->opt, &run->plan, &run->renderer, &run->frame, &run->stats, cam,
                  NULL, err))
        return -1;
    *rgb = run->frame.gath.screen;
    return 0;
}

/* The next step's voxels replace the brick's; the old ones are freed once
 * the renderer no longer reads them. */
static int ivr_series_volume(void *user, series_step *step, ivr_err *err) {
    ivr_run *run = user;
    ivr_loaded *held = &run->loaded;
    ivr_renderer *r = &run->renderer;
    watchdog_stage("upload");
    void *old = held->voxels;
    held->rbrick.data = step->voxels;
    render_times times = {0};
    if (render_set_volume(r->render, &held->rbrick, step->block_min, step->block_max, &r->table,
                          &times, err)) {
        held->rbrick.data = old;
        return -1;
    }
    held->voxels = step->voxels, step->voxels = NULL;
    free(old);
    if (!render_uses_host_voxels(r->render)) { /* the device has its copy */
        free(held->voxels);
        held->voxels = NULL;
    }
    run->stats.seconds[STAGE_UPLOAD] += times.upload;
    return 0;
}

static void ivr_series_setup(ivr_run *run, series_context *c, series_pipeline *p) {
    *c = (series_context){.opt = &run->opt,
                          .first = &run->source.info,
                          .lay = &run->plan.lay,
                          .member = &run->plan.member,
                          .world_lo = run->plan.world_lo,
                          .world_hi = run->plan.world_hi,
                          .stats = &run->stats,
                          .rank = run->team.rank,
                          .ranks = run->team.ranks,
                          .start = run->start,
                          .first_load = run->loaded.first_load,
                          .filter = &run->loaded.filter};
    *p = (series_pipeline){.user = run,
                           .agree = ivr_series_agree,
                           .frame = ivr_series_frame,
                           .volume = ivr_series_volume};
}

int ivr_series(ivr_run *run, ivr_err *err) {
    series_context c;
    series_pipeline p;
    ivr_series_setup(run, &c, &p);
    return series_render(run->series, &c, &p, err);
}

int ivr_show_step(ivr_run *run, int step, ivr_err *err) {
    series_context c;
    series_pipeline p;
    ivr_series_setup(run, &c, &p);
    return series_show_step(run->series, &c, &p, step, err);
}
