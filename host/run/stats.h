/* Statistics: each rank measures its own seconds per stage and counts; the
 * reduction gives min / mean / max over ranks (docs/design.md:
 * Statistics), written as one JSON object or printed as a table. */
#ifndef IVR_STATS_H
#define IVR_STATS_H

#include <mpi.h>
#include <stdint.h>
#include <stdio.h>

#include "base/error.h"
#include "render/gradient.h"
#include "plan/layout.h"
#include "base/node.h"
#include "input/tf.h"
#include "run/memory.h"

typedef enum {
    STAGE_LOAD,
    STAGE_UPLOAD,
    STAGE_RENDER,
    STAGE_READBACK,
    STAGE_COMPOSITE,
    STAGE_CONVERT,
    STAGE_GATHER,
    STAGE_REARRANGE,
    STAGE_WRITE,
    STAGE_TOTAL,
    STAGE_COUNT
} stats_stage;

typedef struct {
    double seconds[STAGE_COUNT]; /* wall seconds, per-frame stages summed over frames */
    double cpu_seconds;          /* process CPU time of the rank */
    uint64_t samples;
    uint64_t bytes_composite, bytes_gather;
    uint64_t bytes_composite_bound; /* what the strategy may send at most (composite.h), summed */
    uint64_t composite_frames, composite_in_place; /* frames composited, of them read in place */
    uint64_t voxels, volume_bytes;                 /* held by this rank */
    double first_frame;          /* seconds from start until the first image was written */
    uint64_t node_ranks;         /* ranks on this rank's node (MPI_COMM_TYPE_SHARED) */
    uint64_t pocl_threads;       /* POCL_MAX_PTHREAD_COUNT as this rank set or found it */
    char cores[NODE_CORES_TEXT]; /* the cores it runs on, a cpu list (node.h) */
    uint64_t bytes_read;         /* read from the volume file by the load (load.h) */
    gradient_use gradients;      /* what shaded the frames, summed (render.h: render_times) */
    memory_model memory;         /* what the model says the rank allocates (memory.h) */
    uint64_t load_staging;       /* what the load allocated besides the voxels (measured) */
    uint64_t frame_bytes;        /* the frame buffers the rank holds at the end (measured) */
} stats_rank;

typedef struct {
    double min, mean, max;
} stats_spread;

/* A time series' seconds per step (host/front/series.h; docs/design.md: Time
 * series): load (the step's header and share, wherever it ran), hidden (the
 * part of it that ran while the main thread worked on the step before),
 * upload (the new volume buffer and empty-space grid), render (with
 * readback), composite, gather (convert, gather, rearrange), write, and
 * wall (the main thread, from the end of the step before to this step's
 * last frame written, waits included). */
enum {
    SERIES_LOAD,
    SERIES_HIDDEN,
    SERIES_UPLOAD,
    SERIES_RENDER,
    SERIES_COMPOSITE,
    SERIES_GATHER,
    SERIES_WRITE,
    SERIES_WALL,
    SERIES_METRICS
};

typedef struct {
    int steps, frames_per_step;
    const char *prefetch;               /* "thread", "off", or why it ran in the main thread */
    const long *number;                 /* each step's number (the pattern's, or the list line) */
    const char *const *path;            /* each step's volume */
    const stats_spread *step;           /* steps x SERIES_METRICS, over ranks */
    stats_spread total[SERIES_METRICS]; /* each rank's sum over the steps, over ranks */
    double steps_per_second;            /* steps over the slowest rank's summed wall seconds */
    double hidden_percent;              /* hidden over load seconds of the steps after the first */
} stats_series;

const char *stats_series_metric_name(int metric);

typedef struct {
    int ranks, interleave, groups, members, frames;
    int width, height;
    int dims[3];
    const char *type;
    const char *source; /* where the voxels came from (volume.h: source_note) */
    const char *reads;  /* how the load read them: "collective", "independent" (--read) */
    const char *device;
    const char *renderer;        /* "raycast" or "slices" */
    const char *composite;       /* the strategy that ran: "bswap", "radix-k", "direct-send" */
    const char *filter;          /* the member-lattice filter: "opacity", "tent", "none" */
    const char *composite_bound; /* whose bound: "Ma et al. 1994", "Peterka et al. 2009" */
    const char *gradients_asked; /* --gradients: "sampled" or "packed" */
    gradient_use gradients;      /* frames summed over ranks, the largest refusal */
    stats_spread stage[STAGE_COUNT];
    stats_spread cpu_seconds;
    uint64_t samples;
    uint64_t composite_total, composite_max, gather_total, gather_max;
    uint64_t composite_bound_total, composite_bound_max; /* over ranks of their bounds */
    int composite_in_place; /* 1: every rank read every frame's pieces in place */
    uint64_t voxels_min, voxels_max, volume_bytes_min, volume_bytes_max;
    uint64_t node_ranks_min, node_ranks_max, pocl_threads_min, pocl_threads_max;
    char *rank_cores; /* each rank's cores, NODE_CORES_TEXT bytes a rank (stats_free) */
    uint64_t peak_rss_min, peak_rss_max; /* bytes of resident memory at its peak, per rank */
    double load_imbalance;               /* (max - mean) / max of render seconds */
    double first_frame;                  /* the slowest rank's seconds to the first image */
    const ivr_layout_summary *layout;    /* the layout for the first view, or NULL */
    uint64_t bytes_read_min, bytes_read_max, bytes_read_total;
    /* The value range (range.h): what the presets stretched over, how it was
     * chosen ("auto", "full", "fixed"), and the data's finite min/max. */
    const char *range_mode;
    double range_lo, range_hi, data_min, data_max;
    uint64_t non_finite;
    uint64_t counted; /* the finite voxels not missing: those the range counted */
    /* Missing voxels (docs/design.md: Missing values): NaN (of non_finite)
     * and those equal to --fill (has_fill) VALUE. */
    uint64_t nan, fill;
    int has_fill;
    double fill_value;
    /* The transfer function the frames used (--tf, or the default "auto")
     * and, for "auto", the background its marks left out ("none", "low",
     * "high") and the edge of it. */
    const char *tf_name;
    const tf_function *tf; /* NULL: not reported */
    const char *tf_background;
    double tf_edge;
    const stats_series *series; /* a time series, or NULL */
    /* The memory model per rank: each part's min and max, and the peak's
     * (index MEMORY_PARTS); the measured load staging and frame buffers;
     * --mem-limit (0: none). */
    uint64_t memory_min[MEMORY_PARTS + 1], memory_max[MEMORY_PARTS + 1];
    uint64_t load_staging_min, load_staging_max, frame_bytes_min, frame_bytes_max;
    uint64_t file_rss_min, file_rss_max; /* resident file-backed pages at the end: code */
    double mem_limit;
} stats_summary;

const char *stats_stage_name(stats_stage stage);

/* Collective over comm: fills the spreads and totals of summary (the run
 * description fields are the caller's) on every rank. */
int stats_reduce(MPI_Comm comm, const stats_rank *mine, stats_summary *summary, ivr_err *err);

/* Frees what stats_reduce allocated. */
void stats_free(stats_summary *summary);

/* Writes the JSON object to path (temporary name, then renamed). */
int stats_write_json(const char *path, const stats_summary *s, ivr_err *err);

/* The same as a short table. */
void stats_print_table(FILE *out, const stats_summary *s);

/* The process's CPU seconds (wall seconds: clock.h). */
double stats_cpu_seconds(void);
/* The process's peak resident memory so far (getrusage), bytes. */
uint64_t stats_peak_rss_bytes(void);
/* Its resident file-backed pages now (RssFile in /proc/self/status: the
 * libraries' code and read-only data, shared by the ranks of a node; 0
 * where there is no such file), bytes. */
uint64_t stats_file_rss_bytes(void);

#endif
