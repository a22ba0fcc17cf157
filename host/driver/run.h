/* The driver's state and its stages (docs/design.md: Pipeline), shared by
 * the modules that run them: host/driver/run.c (agreement and teardown),
 * host/driver/run_setup.c (once per run: plan, device, load, transfer function),
 * host/driver/run_frame.c (per frame: render, composite, gather, write),
 * host/driver/run_series.c (time series) and host/driver/run_serve.c (--serve);
 * host/driver/main.c lists the stages in order. Every stage that can fail returns
 * -1 with err set; the caller agrees on it across ranks (ivr_agree). The
 * state is an aggregate of named parts (docs/design.md: Code layout): the
 * stages from ivr_plan to ivr_frame take the parts they read as const
 * pointers and those they write as pointers; the series' and the server's
 * stages, whose callbacks need most of the run, take all of it. */
#ifndef IVR_RUN_H
#define IVR_RUN_H

#include <mpi.h>

#include "plan/camera.h"
#include "composite/composite.h"
#include "render/device.h"
#include "plan/filter.h"
#include "output/gather.h"
#include "plan/layout.h"
#include "load/load.h"
#include "run/memory.h"
#include "run/options.h"
#include "input/range.h"
#include "render/render.h"
#include "front/serve.h"
#include "front/series.h"
#include "run/stats.h"
#include "input/tf.h"
#include "input/volume.h"

/* This rank among the run's ranks, and the signal all of them agreed to
 * stop on (stop.h), or 0: what every agreement (ivr_agree) reads and
 * writes. */
typedef struct {
    MPI_Comm comm; /* the run's ranks: MPI_COMM_WORLD, or the library's duplicate */
    int rank, ranks, rank_on_node;
    int stopped;
    /* The library's: where every rank keeps the agreed failure's message
     * (IVR_ERR_LEN bytes), which is then not printed; NULL: rank 0 prints
     * it (the program). */
    char *message;
} ivr_team;

/* The volume's header and its source data's range: ivr_plan writes the
 * header, ivr_scan_range the range (and the header's missing values). */
typedef struct {
    ivr_volume_info info;
    range_result range; /* the source data's range the presets stretch over */
} ivr_source;

/* The plan of the current options: ivr_make_layout alone writes it (at
 * start, and when --serve changes the size); every later stage reads it. */
typedef struct {
    ivr_layout lay;
    composite_schedule schedule; /* the layout's compositing rounds, planned once */
    int group, local;
    ivr_brick brick;
    ivr_member member;
    double world_lo[3], world_hi[3];
    double step; /* this member's sample step (world units) */
} ivr_plan_state;

/* What ivr_load read: the member-lattice filter every step loads with, the
 * voxels (until the device holds its copy) and the render brick over them. */
typedef struct {
    filter_spec filter;
    void *voxels;
    render_brick rbrick;
    double first_load;    /* seconds the first volume's load took */
    int collective_reads; /* the first load's reads (--read) */
} ivr_loaded;

/* The device and the renderer on it, with the render table it holds. */
typedef struct {
    ivr_device dev;
    int dev_open;
    render_context *render;
    tf_table table;
    double gradient_limit; /* --gradients packed: brick + gradients within it (0: any) */
} ivr_renderer;

/* A frame's compositing and gathering state, kept from frame to frame while
 * the pixel pattern holds. */
typedef struct {
    MPI_Comm comm;  /* the team's (not owned) */
    MPI_Comm peers; /* the ranks with this rank's local ID, ordered by group */
    composite_ctx comp;
    gather_ctx gath;
    int pattern_axis; /* first axis of the pixel pattern the contexts were made for */
    float *rgba;      /* the partial image: composite_image's memory, or rgba_own */
    int rgba_own;     /* rgba was allocated here */
    /* --serve: this frame's render in so many pieces of rows, between which
     * the ranks agree whether to stop (docs/design.md: Serving); 0: in one
     * piece, with no agreement (the batch). */
    int chunks;
    serve_server *server; /* --serve, rank 0: whether a stop was asked for */
} ivr_frame_state;

/* One run of the pipeline on this rank: its named parts, each written by
 * the stages that say so in their signatures. */
typedef struct {
    ivr_options opt;
    ivr_team team;
    ivr_source source;
    ivr_plan_state plan;
    ivr_loaded loaded;
    ivr_renderer renderer;
    ivr_frame_state frame;
    stats_rank stats;   /* this rank's statistics, the memory model among them */
    double start;       /* when the pipeline began: time to first frame counts from here */
    series *series;     /* a time series or a movie (host/front/series.h), else NULL */
    serve_frame served; /* --serve: the frame the contexts and the table were set up for */
    int shown_step;     /* --serve: the series' step the renderer holds */
} ivr_run;

/* host/driver/run.c */

/* Every rank reports whether it failed; all fail together, rank 0 printing
 * one message. A signal caught by any rank (stop.h) fails them all too,
 * with the stop message and team->stopped set. Returns 0 if no rank failed
 * and none was signalled, else -1. Collective. */
int ivr_agree(ivr_team *team, int failed, const ivr_err *err);
/* The volume's finest voxel spacing: the unit of --step and the opacity. */
double ivr_finest_spacing(const ivr_volume_info *info);
/* The layout's request for this run's ranks and interleaving at a
 * width x height image (the command line's, or a served frame's). */
layout_request ivr_layout_request(const ivr_options *opt, int ranks, int width, int height);
/* The memory model's request for this run over lay (the run's own layout,
 * or a served frame's of another size with the same groups), with or
 * without packed gradients. */
memory_request ivr_memory_request(const ivr_run *run, const ivr_layout *lay, int gradients);
/* Frees the compositing and gathering contexts of the current pixel
 * pattern, if any; the next frame builds new ones. */
void ivr_release_contexts(ivr_frame_state *fs);
/* Frees everything the run holds (not run itself). */
void ivr_cleanup(ivr_run *run);

/* host/driver/run_setup.c: the stages before the first frame */

/* Header, layout and output checks: all that is refused before data is
 * read. Opens the series (NULL for one volume), reads the header into
 * source->info and makes the plan. */
int ivr_plan(ivr_options *opt, const ivr_team *team, series **series, ivr_source *source,
             ivr_plan_state *plan, ivr_err *err);
/* The plan for the current options (also when --serve changes the size);
 * sets the camera's orbit and anatomical frame in opt->camera. */
int ivr_make_layout(ivr_options *opt, const ivr_volume_info *info, const ivr_team *team,
                    ivr_plan_state *plan, ivr_err *err);
/* Opens the OpenCL device and checks that this rank's share (member) fits
 * it. */
int ivr_open_device(const ivr_options *opt, const ivr_volume_info *info, const ivr_member *member,
                    const ivr_team *team, ivr_renderer *r, ivr_err *err);
/* This rank's memory model (host/run/memory.h) of mem, every rank's against
 * --mem-limit, before the value-range scan and the load allocate; sets the
 * budget of the packed gradients. Collective. */
int ivr_check_memory(const ivr_options *opt, const memory_request *mem, const ivr_team *team,
                     memory_model *model, double *gradient_limit, ivr_err *err);
/* The value range the presets stretch over (--range), and the header's
 * missing values it finds. Collective. */
int ivr_scan_range(const ivr_options *opt, const ivr_team *team, ivr_source *source, ivr_err *err);
/* Reads, filters and exchanges this member's share of its group's brick.
 * Collective. */
int ivr_load(const ivr_options *opt, const ivr_team *team, const ivr_source *source,
             const ivr_plan_state *plan, ivr_loaded *loaded, stats_rank *stats, ivr_err *err);
/* The --tf the command line names (IVR_DEFAULT_TF without one). */
#define IVR_DEFAULT_TF "auto"
static inline const char *ivr_tf_name(const ivr_options *opt) {
    return opt->tf ? opt->tf : IVR_DEFAULT_TF;
}
/* The auto preset's spec: the scan's marks (source->range.marks) and the
 * opacity for the volume's mean extent in opacity units. */
void ivr_auto_spec(const ivr_options *opt, const ivr_source *source, tf_auto_spec *a);
/* The command line's transfer function (a new tf_function), or NULL. */
tf_function *ivr_load_tf(const ivr_options *opt, const ivr_source *source, ivr_err *err);
/* The render table of tf for a member's sample step. */
int ivr_build_table(const ivr_options *opt, const ivr_volume_info *info, double step,
                    const tf_function *tf, tf_table *table, ivr_err *err);
/* The table, the renderer and the voxels on the device. */
int ivr_prepare_device(const ivr_options *opt, const ivr_source *source, const ivr_plan_state *plan,
                       ivr_loaded *loaded, ivr_renderer *r, stats_rank *stats, ivr_err *err);

/* host/driver/run_frame.c */

/* One frame of plan by r: render, composite, gather; rank 0 writes it to
 * path (NULL: leaves it in fs->gath.screen). Collective; every failure is
 * agreed. Returns 0, -1 on a failure, or IVR_FRAME_CANCELLED on every rank
 * alike when fs->chunks > 0 and rank 0's server asked to stop
 * (nothing was then composited). */
#define IVR_FRAME_CANCELLED 1
int ivr_frame(ivr_team *team, const ivr_options *opt, const ivr_plan_state *plan,
              const ivr_renderer *r, ivr_frame_state *fs, stats_rank *stats, const ivr_camera *cam,
              const char *path, ivr_err *err);
/* The batch: --frames frames along the --orbit, written as -o says; the
 * time to the first frame counts from start. */
int ivr_render_frames(ivr_team *team, const ivr_options *opt, const ivr_plan_state *plan,
                      const ivr_renderer *r, ivr_frame_state *fs, stats_rank *stats, double start,
                      ivr_err *err);

/* host/driver/run_series.c */

/* Renders every step of run->series. Collective. */
int ivr_series(ivr_run *run, ivr_err *err);
/* Loads step `step` of run->series on every rank and hands it to the
 * renderer. Collective, agreed. */
int ivr_show_step(ivr_run *run, int step, ivr_err *err);

/* host/driver/run_serve.c */

/* --serve: renders what the browser asks for until it quits. Collective. */
int ivr_serve(ivr_run *run, ivr_err *err);

#endif
