/* The driver's side of a time series (host/driver/run.h; host/front/series.h;
 * docs/design.md: Time series): series.c schedules the steps and their
 * loads, and calls back here for the agreement, a frame and a new volume. */
#include "driver/run.h"

#include <stdlib.h>

#include "base/watchdog.h"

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
    *c = (series_context){.opt = &run->opt,
                          .first = &run->info,
                          .lay = &run->lay,
                          .member = &run->member,
                          .world_lo = run->world_lo,
                          .world_hi = run->world_hi,
                          .stats = &run->stats,
                          .rank = run->rank,
                          .ranks = run->ranks,
                          .start = run->start,
                          .first_load = run->first_load,
                          .filter = &run->filter};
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
