/* The driver's state and its stages (docs/design.md: Pipeline), shared by
 * the modules that run them: host/driver/run.c (agreement and teardown),
 * host/driver/run_setup.c (once per run: plan, device, load, transfer function),
 * host/driver/run_frame.c (per frame: render, composite, gather, write),
 * host/driver/run_series.c (time series) and host/driver/run_serve.c (--serve);
 * host/driver/main.c lists the stages in order. Every stage that can fail returns
 * -1 with err set; the caller agrees on it across ranks (ivr_agree). */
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

/* One run of the pipeline on this rank: the options, the plan, what was
 * loaded, the device and the frame contexts. */
typedef struct {
    ivr_options opt;
    ivr_volume_info info;
    int rank, ranks, rank_on_node;
    ivr_layout lay;
    composite_schedule schedule; /* the layout's compositing rounds, planned once */
    int group, local;
    ivr_brick brick;
    ivr_member member;
    filter_spec filter; /* the member-lattice filter every step loads with */
    void *voxels;
    render_brick rbrick;
    double world_lo[3], world_hi[3];
    range_result range;    /* the source data's range the presets stretch over */
    double step;           /* this member's sample step (world units) */
    double gradient_limit; /* --gradients packed: brick + gradients within it (0: any) */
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
    series *series;     /* a time series or a movie (host/front/series.h), else NULL */
    double first_load;  /* seconds the first volume's load took */
    int shown_step;     /* --serve: the series' step the renderer holds */
    int stopped;        /* the signal all ranks agreed to stop on (stop.h), or 0 */
    /* --serve: this frame's render in so many pieces of rows, between which
     * the ranks agree whether to stop (docs/design.md: Serving); 0: in one
     * piece, with no agreement (the batch). */
    int frame_chunks;
    serve_server *server; /* --serve, rank 0: whether a stop was asked for */
} ivr_run;

/* host/driver/run.c */

/* Every rank reports whether it failed; all fail together, rank 0 printing
 * one message. A signal caught by any rank (stop.h) fails them all too,
 * with the stop message and run->stopped set. Returns 0 if no rank failed
 * and none was signalled, else -1. Collective. */
int ivr_agree(ivr_run *run, int failed, const ivr_err *err);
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
void ivr_release_contexts(ivr_run *run);
/* Frees everything the run holds (not run itself). */
void ivr_cleanup(ivr_run *run);

/* host/driver/run_setup.c: the stages before the first frame */

/* Header, layout and output checks: all that is refused before data is read. */
int ivr_plan(ivr_run *run, ivr_err *err);
/* The layout for the current options (also when --serve changes the size). */
int ivr_make_layout(ivr_run *run, ivr_err *err);
/* Opens the OpenCL device and checks that this rank's share fits it. */
int ivr_open_device(ivr_run *run, ivr_err *err);
/* Every rank's memory model (host/run/memory.h) against --mem-limit, before
 * the value-range scan and the load allocate. Collective. */
int ivr_check_memory(ivr_run *run, ivr_err *err);
/* The value range the presets stretch over (--range). Collective. */
int ivr_scan_range(ivr_run *run, ivr_err *err);
/* Reads, filters and exchanges this member's share of its group's brick.
 * Collective. */
int ivr_load(ivr_run *run, ivr_err *err);
/* The --tf the command line names (IVR_DEFAULT_TF without one). */
#define IVR_DEFAULT_TF "auto"
static inline const char *ivr_tf_name(const ivr_run *run) {
    return run->opt.tf ? run->opt.tf : IVR_DEFAULT_TF;
}
/* The auto preset's spec: the scan's marks (run->range.marks) and the
 * opacity for the volume's mean extent in opacity units. */
void ivr_auto_spec(const ivr_run *run, tf_auto_spec *a);
/* The command line's transfer function (a new tf_function), or NULL. */
tf_function *ivr_load_tf(ivr_run *run, ivr_err *err);
/* The render table of tf for this member's step. */
int ivr_build_table(ivr_run *run, const tf_function *tf, ivr_err *err);
/* The table, the renderer and the voxels on the device. */
int ivr_prepare_device(ivr_run *run, ivr_err *err);

/* host/driver/run_frame.c */

/* One frame: render, composite, gather; rank 0 writes it to path (NULL:
 * leaves it in run->gath.screen). Collective; every failure is agreed.
 * Returns 0, -1 on a failure, or IVR_FRAME_CANCELLED on every rank alike
 * when run->frame_chunks > 0 and rank 0's server asked to stop (nothing
 * was then composited). */
#define IVR_FRAME_CANCELLED 1
int ivr_frame(ivr_run *run, const ivr_camera *cam, const char *path, ivr_err *err);
/* The batch: --frames frames along the --orbit, written as -o says. */
int ivr_render_frames(ivr_run *run, ivr_err *err);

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
