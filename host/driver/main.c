/* ivr: the driver. Parses the options, agrees on every error across ranks
 * before anyone waits on a peer, and runs the pipeline of docs/design.md
 * (Pipeline): layout, value range and load once, then per frame render,
 * composite, convert, gather, rearrange and write. One rank is the same
 * pipeline with one group. */
#include <mpi.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "base/clock.h"
#include "base/node.h"
#include "driver/run.h"
#include "base/stop.h"
#include "base/watchdog.h"

#define IVR_VERSION "0.2.0"

/* The layout's pixel pattern for the first frame's view, for the statistics. */
static int ivr_summarise_layout(ivr_run *run, ivr_layout_summary *sum) {
    ivr_camera cam;
    if (camera_setup(&run->opt.camera, run->plan.world_lo, run->plan.world_hi, run->opt.width,
                     run->opt.height, &cam, NULL))
        return -1;
    layout_summary(&run->plan.lay, &cam, sum);
    return 0;
}

static int ivr_report(ivr_run *run, ivr_err *err) {
    watchdog_stage("report");
    stats_summary s = {0};
    run->stats.frame_bytes =
        memory_frame_bytes(run->renderer.render, &run->frame.comp, &run->frame.gath);
    if (stats_reduce(run->team.comm, &run->stats, &s, err)) {
        stats_free(&s);
        return -1;
    }
    if (run->team.rank != 0 || (!run->opt.verbose && !run->opt.stats)) {
        stats_free(&s);
        return 0;
    }
    s.ranks = run->team.ranks, s.interleave = run->opt.interleave;
    s.groups = run->plan.lay.groups, s.members = run->plan.lay.members, s.frames = run->opt.frames;
    s.width = run->opt.width, s.height = run->opt.height;
    s.mem_limit = run->opt.mem_limit;
    memcpy(s.dims, run->source.info.dims, sizeof s.dims);
    s.type = voxel_type_name(run->source.info.type);
    s.source = run->source.info.source_note;
    if (run->source.info.source != IVR_SOURCE_MEMORY)
        s.reads = run->loaded.collective_reads ? "collective" : "independent";
    static const char *const range_modes[] = {"auto", "full", "fixed"};
    s.range_mode = range_modes[run->opt.range.mode];
    s.range_lo = run->source.range.lo, s.range_hi = run->source.range.hi;
    s.data_min = run->source.range.min, s.data_max = run->source.range.max,
    s.non_finite = run->source.range.non_finite;
    s.counted = run->source.range.counted;
    s.nan = run->source.range.nan, s.fill = run->source.range.fill,
    s.has_fill = run->opt.range.has_fill;
    s.fill_value = run->opt.range.fill;
    tf_function *tf = ivr_load_tf(&run->opt, &run->source, err); /* as the frames had it */
    if (!tf) {
        stats_free(&s);
        return -1;
    }
    static const char *const backgrounds[] = {"none", "low", "high"};
    s.tf_name = ivr_tf_name(&run->opt), s.tf = tf;
    if (!strcmp(s.tf_name, "auto"))
        s.tf_background = backgrounds[run->source.range.marks.background];
    s.tf_edge = run->source.range.marks.edge;
    s.device = run->renderer.dev.name;
    s.renderer = run->opt.renderer == RENDER_SLICES ? "slices" : "raycast";
    s.filter = filter_name(run->opt.filter);
    s.gradients_asked = gradient_mode_name(run->opt.gradients);
    /* One group composites nothing: the statistics say so rather than name
     * the strategy that would have run. */
    int composites = run->plan.lay.groups > 1;
    s.composite =
        composites
            ? composite_strategy_name(composite_effective(run->opt.composite, run->plan.lay.groups))
            : "none";
    s.composite_bound =
        composites ? composite_bound_model(run->opt.composite, run->plan.lay.groups) : "none";
    ivr_layout_summary layout;
    s.layout = ivr_summarise_layout(run, &layout) == 0 ? &layout : NULL;
    s.series = series_stats(run->series);
    if (run->opt.verbose)
        stats_print_table(stdout, &s);
    int failed = run->opt.stats ? stats_write_json(run->opt.stats, &s, err) : 0;
    stats_free(&s);
    free(tf);
    return failed;
}

/* Flags that print and stop; returns 1 when one was handled. */
static int ivr_informational(ivr_run *run, ivr_err *err, int *failed) {
    if (run->opt.help || run->opt.version) {
        if (run->team.rank == 0 && run->opt.help)
            options_usage(stdout);
        else if (run->team.rank == 0)
            printf("ivr %s\n", IVR_VERSION);
        return 1;
    }
    if (run->opt.list_devices) {
        if (run->team.rank == 0)
            *failed = device_list(stdout, err) != 0;
        return 1;
    }
    return 0;
}

/* The frames: a browser's, a series' or the batch along the orbit. */
static int ivr_frames(ivr_run *run, ivr_err *err) {
    if (run->opt.serve)
        return ivr_serve(run, err);
    if (run->series)
        return ivr_series(run, err);
    return ivr_render_frames(&run->team, &run->opt, &run->plan, &run->renderer, &run->frame,
                             &run->stats, run->start, err);
}

/* The stages in order; each is agreed on by all ranks before the next. */
static int ivr_run_pipeline(ivr_run *run, ivr_err *err) {
    const ivr_options *o = &run->opt;
    ivr_team *team = &run->team;
    ivr_source *src = &run->source;
    const ivr_plan_state *plan = &run->plan;
    ivr_renderer *r = &run->renderer;
    stats_rank *stats = &run->stats;
    run->start = ivr_now();
    if (ivr_agree(team, ivr_plan(&run->opt, team, &run->series, src, &run->plan, err) != 0, err))
        return -1;
    MPI_Comm_split(team->comm, plan->local, plan->group, &run->frame.peers);
    memory_request mem = ivr_memory_request(run, &plan->lay, 0);
    double *budget = &r->gradient_limit;
    if (ivr_agree(team, ivr_open_device(o, &src->info, &plan->member, team, r, err) != 0, err) ||
        ivr_agree(team, ivr_check_memory(o, &mem, team, &stats->memory, budget, err) != 0, err) ||
        ivr_agree(team, ivr_scan_range(o, team, src, err) != 0, err) ||
        ivr_agree(team, ivr_load(o, team, src, plan, &run->loaded, stats, err) != 0, err) ||
        ivr_agree(team, ivr_prepare_device(o, src, plan, &run->loaded, r, stats, err) != 0, err) ||
        ivr_frames(run, err))
        return -1;
    stats->seconds[STAGE_TOTAL] = ivr_now() - run->start;
    stats->cpu_seconds = stats_cpu_seconds();
    return ivr_agree(team, ivr_report(run, err) != 0, err);
}

int main(int argc, char **argv) {
    memory_before_mpi_init();
    load_before_mpi_init();
    /* Parsed before MPI_Init: a series' reader thread needs MPI_THREAD_MULTIPLE. */
    ivr_run *run = calloc(1, sizeof *run);
    ivr_err err = {0};
    int failed = options_parse(argc, argv, &run->opt, &err) != 0, provided;
    MPI_Init_thread(&argc, &argv, series_thread_level(&run->opt), &provided);
    run->team.comm = run->frame.comm = MPI_COMM_WORLD;
    run->frame.peers = MPI_COMM_NULL;
    run->frame.pattern_axis = -1;
    MPI_Comm_rank(MPI_COMM_WORLD, &run->team.rank);
    MPI_Comm_size(MPI_COMM_WORLD, &run->team.ranks);
    if (!run->opt.serve) /* --serve ends on SIGINT and SIGTERM by itself (serve.h) */
        stop_install();  /* after MPI_Init: ivr's handlers, not the runtime's */
    node_share share = node_share_cores(MPI_COMM_WORLD);
    run->team.rank_on_node = share.rank_on_node;
    run->stats.node_ranks = (uint64_t)share.node_ranks;
    run->stats.pocl_threads = (uint64_t)share.threads;
    memcpy(run->stats.cores, share.cores, sizeof run->stats.cores);
    /* A browser's frames differ in cost by design (a 64x64 preview, then an
     * 8192x8192 frame within --serve-max-samples): --serve keeps the fixed
     * limit, so that a large frame after small ones is not taken for a
     * silent peer (docs/cluster.md: When a node fails). */
    int adaptive = !run->opt.stage_timeout_set && !run->opt.serve;
    watchdog_start(run->opt.stage_timeout, adaptive, run->team.rank);
    watchdog_stage("options");
    int status = ivr_agree(&run->team, failed, &err);
    if (status == 0 && ivr_informational(run, &err, &failed))
        status = ivr_agree(&run->team, failed, &err);
    else if (status == 0)
        status = ivr_run_pipeline(run, &err);
    watchdog_stage("finalize");
    ivr_cleanup(run);
    MPI_Finalize();
    watchdog_stop();
    int stopped = run->team.stopped;
    free(run);
    return status == 0 ? 0 : stopped ? 128 + stopped : 1;
}
