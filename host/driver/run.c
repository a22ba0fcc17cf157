/* The run's agreement on errors and its teardown (host/driver/run.h). */
#include "driver/run.h"
#include "base/stop.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Every rank reports whether it failed; all fail together so nobody waits
 * on a peer that has given up. Rank 0 prints one message: the lowest rank's
 * that failed by itself, not one that only echoes a peer's failure. */
int ivr_agree(ivr_team *team, int failed, const ivr_err *err) {
    int n = team->ranks;
    int key = !failed ? 2 * n : err->echo ? n + team->rank : team->rank;
    /* One reduction: the least key (as the largest negated) and the signal
     * any rank caught (stop.h). */
    stop_reinstall();
    int mine[2] = {-key, stop_caught()}, all[2] = {0, 0};
    MPI_Allreduce(mine, all, 2, MPI_INT, MPI_MAX, team->comm);
    int least = -all[0];
    if (least == 2 * n && all[1] == 0)
        return 0;
    if (least == 2 * n) { /* a signal: every rank stops here, rank 0 says so once */
        if (!team->stopped && team->rank == 0) {
            char text[IVR_ERR_LEN + 4096];
            stop_describe(all[1], text, sizeof text);
            fprintf(stderr, "ivr: %s\n", text);
        }
        team->stopped = all[1];
        return -1;
    }
    int who = least % n;
    char msg[IVR_ERR_LEN];
    if (team->rank == who)
        memcpy(msg, err->msg, sizeof msg);
    MPI_Bcast(msg, sizeof msg, MPI_CHAR, who, team->comm);
    if (team->message)
        memcpy(team->message, msg, sizeof msg);
    else if (team->rank == 0)
        fprintf(stderr, "ivr: %s\n", msg);
    return -1;
}

double ivr_finest_spacing(const ivr_volume_info *info) {
    const double *s = info->spacing;
    double m = s[0] < s[1] ? s[0] : s[1];
    return m < s[2] ? m : s[2];
}

layout_request ivr_layout_request(const ivr_options *opt, int ranks, int width, int height) {
    return (layout_request){.ranks = ranks,
                            .interleave = opt->interleave,
                            .volume_interleave = opt->volume_interleave,
                            .width = width,
                            .height = height};
}

memory_request ivr_memory_request(const ivr_run *run, const ivr_layout *lay, int gradients) {
    const ivr_options *o = &run->opt;
    return (memory_request){.info = &run->source.info,
                            .lay = lay,
                            .schedule = &run->plan.schedule,
                            .filter = o->filter,
                            .range = &o->range,
                            .composite = o->composite,
                            .series = run->series != NULL,
                            .gradients = gradients,
                            .preintegrated = o->classification == RENDER_PREINTEGRATED};
}

void ivr_release_contexts(ivr_frame_state *fs) {
    if (fs->pattern_axis >= 0) {
        composite_free(&fs->comp);
        gather_free(&fs->gath);
    }
    fs->pattern_axis = -1;
}

void ivr_cleanup(ivr_run *run) {
    ivr_frame_state *fs = &run->frame;
    ivr_renderer *r = &run->renderer;
    ivr_release_contexts(fs);
    if (fs->peers != MPI_COMM_NULL)
        MPI_Comm_free(&fs->peers);
    series_free(run->series);
    render_destroy(r->render);
    if (r->dev_open)
        device_close(&r->dev);
    tf_table_free(&r->table);
    filter_free(&run->loaded.filter);
    options_free(&run->opt);
    free(run->loaded.voxels);
    if (fs->rgba_own)
        free(fs->rgba);
}
