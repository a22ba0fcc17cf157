/* Time-varying volumes (docs/design.md: Time series): `ivr 'run_%04d.nrrd'
 * --steps A:B[:STRIDE]`, or a VOLUME ending .txt that lists one volume per
 * line. The driver loads and uploads the first step as it loads a single
 * volume; from then on every rank reads its share of step t + 1 in a
 * reader thread (load_member on a communicator of its own, so that its
 * collective reads and group exchange run beside the main thread's
 * compositing and gathering; needs MPI_THREAD_MULTIPLE) while the main
 * thread renders, composites, gathers and writes step t's frames. A step's
 * header is read and checked against the first step's before any of its
 * voxels; a step that cannot be used ends every rank with one message
 * naming it, after every frame before it has been written. The value range
 * (--range) is the first step's, so colours mean the same in every frame.
 * Frames go to PNG files or, with -o NAME.mp4 or NAME.webm, to ffmpeg
 * (movie.h); a movie of one volume is a series of one step. */
#ifndef IVR_SERIES_H
#define IVR_SERIES_H

#include <mpi.h>
#include <stdint.h>

#include "plan/camera.h"
#include "base/error.h"
#include "plan/filter.h"
#include "plan/layout.h"
#include "run/options.h"
#include "run/stats.h"
#include "input/volume.h"

typedef struct series series;

/* One step's share as the reader left it. */
typedef struct {
    int index;            /* position in the series, 0 .. steps - 1 */
    ivr_volume_info info; /* its header */
    void *voxels;         /* the member's lattice (load_member); whoever takes it frees it */
    float *block_min, *block_max; /* its empty-space grid (render_block_ranges) */
} series_step;

/* What the series asks of the driver. */
typedef struct {
    void *user;
    /* Collective: agrees on a failure over every rank (one message). */
    int (*agree)(void *user, int failed, ivr_err *err);
    /* Collective, failures agreed inside: renders, composites and gathers
     * one frame with camera cam; on rank 0 *rgb is the image. */
    int (*frame)(void *user, const ivr_camera *cam, const uint8_t **rgb, ivr_err *err);
    /* Local: hands step's voxels (and grid) to the renderer, taking
     * step->voxels; the series agrees on the outcome. */
    int (*volume)(void *user, series_step *step, ivr_err *err);
} series_pipeline;

/* What the driver set up (pointers stay the driver's). */
typedef struct {
    const ivr_options *opt;
    const ivr_volume_info *first; /* the first step's header */
    const ivr_layout *lay;
    const ivr_member *member;
    const double *world_lo, *world_hi;
    stats_rank *stats; /* the rank's statistics: the series adds its loads and writes */
    int rank, ranks;
    double start;              /* the pipeline's start (first_frame counts from it) */
    double first_load;         /* seconds the driver's load of the first step took */
    const filter_spec *filter; /* the first step's (a series keeps one range and one TF) */
} series_context;

/* The MPI thread level the command line needs: MPI_THREAD_MULTIPLE for a
 * series with --prefetch on, else MPI_THREAD_SINGLE. */
int series_thread_level(const ivr_options *opt);

/* *out NULL when opt names neither a series nor a movie. Otherwise the
 * steps (the pattern with --steps, the lines of a .txt list, or for a movie
 * of one volume that volume), opt->frames set to one frame a step unless
 * --frames gave a multiple of the steps, and on rank 0 with a movie output
 * the encoder checked. Local; the caller agrees. */
int series_open(ivr_options *opt, int rank, series **out, ivr_err *err);

int series_steps(const series *s);
const long *series_numbers(const series *s); /* each step's number */
const char *series_path(const series *s, int index);

/* Collective: the frames of every step, the next step loaded while this
 * one's frames are made, one progress line a step on rank 0. Returns with
 * no reader running, on success and on failure alike (c may then end). */
int series_render(series *s, const series_context *c, const series_pipeline *p, ivr_err *err);

/* Collective (--serve's time slider): loads step index now and hands it
 * to the driver. */
int series_show_step(series *s, const series_context *c, const series_pipeline *p, int index,
                     ivr_err *err);

/* After series_render, on rank 0: the statistics for --stats (else NULL). */
const stats_series *series_stats(const series *s);

/* Joins a reader still running, frees the steps in memory, the loader's
 * communicator (collective: every rank calls it before MPI_Finalize) and s. */
void series_free(series *s);

/* ---- pure parts, for the tests ---- */

/* Refuses a step whose dims, voxel type, spacing or origin differ from the
 * first step's, naming what differs. */
int series_check_header(const ivr_volume_info *first, const ivr_volume_info *step,
                        const char *first_path, ivr_err *err);

/* The steps a command line names, without reading any volume (a .txt list
 * is read): count, paths and numbers; NULL *paths for a plain volume. */
int series_list(const ivr_options *opt, int *count, char ***paths, long **numbers, ivr_err *err);

#endif
