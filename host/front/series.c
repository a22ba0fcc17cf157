/* Time-varying volumes (series.h; docs/design.md: Time series): the steps,
 * the reader thread that loads step t + 1 while step t is drawn, the frame
 * loop with its PNG or movie output, and the statistics per step. */
#include "front/series.h"

#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "base/clock.h"
#include "output/image.h"
#include "load/load.h"
#include "output/movie.h"
#include "render/render.h"
#include "base/stop.h"
#include "base/textfile.h"
#include "base/watchdog.h"

/* A list of volumes is a few lines a step; anything larger is the wrong file. */
#define SERIES_LIST_MAX_BYTES ((size_t)64 << 20)

/* One step being loaded, in the reader thread or in the main thread. */
typedef struct {
    series *s;
    const series_context *c;
    MPI_Comm comm;
    int index;
    series_step step;
    load_stats ls;
    double started, finished; /* ivr_now() */
    int failed;
    ivr_err err;
} series_job;

struct series {
    int count;
    char **path;
    long *number;
    int frames, per_step;
    volume_request request; /* --spacing, --origin, --volume: every step's */
    movie *movie;
    /* the reader */
    MPI_Comm comm;        /* a duplicate of MPI_COMM_WORLD for the reader's collectives */
    int threaded;         /* MPI_THREAD_MULTIPLE and --prefetch on */
    const char *prefetch; /* how the next step was loaded, for the statistics */
    char why[128];
    pthread_t thread;
    int running; /* a reader thread is to be joined */
    series_job job;
    /* statistics: this rank's seconds per step, rank 0's spreads */
    double *mine;
    stats_spread *spread;
    stats_series summary;
    int have_summary;
};

int series_thread_level(const ivr_options *opt) {
    int series = opt->volume && (opt->steps_text || options_is_list(opt->volume));
    return series && opt->prefetch ? MPI_THREAD_MULTIPLE : MPI_THREAD_SINGLE;
}

/* ---- the steps ---- */

static void series_free_list(int count, char **paths, long *numbers) {
    for (int k = 0; paths && k < count; k++)
        free(paths[k]);
    free(paths);
    free(numbers);
}

static int series_alloc_list(int count, char ***paths, long **numbers, ivr_err *err) {
    *paths = calloc((size_t)count, sizeof **paths);
    *numbers = calloc((size_t)count, sizeof **numbers);
    if (*paths && *numbers)
        return 0;
    series_free_list(0, *paths, *numbers);
    *paths = NULL, *numbers = NULL;
    return ivr_fail(err, "out of memory for the %d steps of the series", count);
}

/* The pattern expanded for --steps. */
static int series_from_pattern(const ivr_options *opt, int *count, char ***paths, long **numbers,
                               ivr_err *err) {
    if (step_pattern_check(opt->volume, err))
        return ivr_fail_prefix(err, "--steps %s", opt->steps_text);
    *count = (int)step_range_count(&opt->steps);
    if (series_alloc_list(*count, paths, numbers, err))
        return -1;
    for (int k = 0; k < *count; k++) {
        char path[IVR_PATH_LEN];
        long n = step_range_at(&opt->steps, k);
        (*numbers)[k] = n;
        if (step_pattern_format(opt->volume, n, path, sizeof path) ||
            !((*paths)[k] = strdup(path))) {
            series_free_list(*count, *paths, *numbers);
            *paths = NULL, *numbers = NULL;
            return ivr_fail(err, "%s: step %ld makes too long a path", opt->volume, n);
        }
    }
    return 0;
}

/* Lines of a list: a volume each, white space around it dropped; blank
 * lines and lines starting with '#' skipped. Cuts the text into them in
 * place; lines has room for one more than the text's newlines. */
static int series_split_lines(char *text, char **lines) {
    int n = 0;
    for (char *p = text; *p;) {
        char *end = p + strcspn(p, "\n");
        int last = *end == '\0';
        *end = '\0';
        while (*p == ' ' || *p == '\t')
            p++;
        char *q = p + strlen(p);
        while (q > p && (q[-1] == ' ' || q[-1] == '\t' || q[-1] == '\r'))
            *--q = '\0';
        if (*p && *p != '#')
            lines[n++] = p;
        if (last)
            break;
        p = end + 1;
    }
    return n;
}

/* The list's volume as a path: relative ones are taken from the list's folder. */
static char *series_list_path(const char *list, const char *entry) {
    const char *slash = strrchr(list, '/');
    int dir = entry[0] == '/' || !slash ? 0 : (int)(slash - list) + 1;
    size_t size = (size_t)dir + strlen(entry) + 1;
    char *path = malloc(size);
    if (path)
        snprintf(path, size, "%.*s%s", dir, list, entry);
    return path;
}

static int series_read_list(const char *list, char **text, ivr_err *err) {
    int errnum = 0;
    textfile_status st = textfile_read(list, SERIES_LIST_MAX_BYTES, text, NULL, &errnum);
    if (st == TEXTFILE_OK)
        return 0;
    if (st == TEXTFILE_OPEN || st == TEXTFILE_READ)
        return ivr_fail(err, "%s: cannot read the list of volumes: %s", list,
                        errnum ? strerror(errnum) : "short read");
    return ivr_fail(err, "%s: not a list of volumes (%s)", list,
                    st == TEXTFILE_NOT_REGULAR ? "not a regular file"
                    : st == TEXTFILE_TOO_LARGE ? "too large"
                    : st == TEXTFILE_BINARY    ? "binary data"
                                               : "out of memory");
}

/* A .txt list, all of it or the lines --steps picks (0-based among its volumes). */
static int series_from_list(const ivr_options *opt, int *count, char ***paths, long **numbers,
                            ivr_err *err) {
    char *text = NULL;
    if (series_read_list(opt->volume, &text, err))
        return -1;
    size_t newlines = 0;
    for (const char *p = text; (p = strchr(p, '\n')); p++)
        newlines++;
    char **lines = calloc(newlines + 1, sizeof *lines);
    int rc = lines ? 0 : ivr_fail(err, "out of memory for the list of volumes");
    int n = lines ? series_split_lines(text, lines) : 0;
    step_range r = {0, n - 1, 1};
    if (rc == 0 && n == 0)
        rc = ivr_fail(err, "%s: the list names no volume (one path a line)", opt->volume);
    else if (rc == 0 && opt->steps_text && (r = opt->steps).last >= n)
        rc = ivr_fail(err, "--steps %s: %s lists %d volumes (steps 0 to %d)", opt->steps_text,
                      opt->volume, n, n - 1);
    *count = rc == 0 ? (int)step_range_count(&r) : 0;
    if (rc == 0)
        rc = series_alloc_list(*count, paths, numbers, err);
    for (int k = 0; rc == 0 && k < *count; k++) {
        long at = step_range_at(&r, k);
        (*numbers)[k] = at;
        if (!((*paths)[k] = series_list_path(opt->volume, lines[at])))
            rc = ivr_fail(err, "out of memory for the list of volumes");
    }
    if (rc && *paths) {
        series_free_list(*count, *paths, *numbers);
        *paths = NULL, *numbers = NULL;
    }
    free(lines);
    free(text);
    return rc;
}

int series_list(const ivr_options *opt, int *count, char ***paths, long **numbers, ivr_err *err) {
    *count = 0, *paths = NULL, *numbers = NULL;
    if (options_is_list(opt->volume))
        return series_from_list(opt, count, paths, numbers, err);
    if (opt->steps_text)
        return series_from_pattern(opt, count, paths, numbers, err);
    if (!options_is_movie(opt->output))
        return 0;
    *count = 1; /* a movie of one volume */
    if (series_alloc_list(1, paths, numbers, err))
        return -1;
    if (!((*paths)[0] = strdup(opt->volume)))
        return ivr_fail(err, "out of memory");
    return 0;
}

/* --frames: a multiple of the steps (each step the same number of frames),
 * by default one a step; --orbit then needs two frames at least. */
static int series_frames(series *s, ivr_options *opt, ivr_err *err) {
    int frames = opt->frames_set ? opt->frames : s->count;
    if (frames % s->count)
        return ivr_fail(err,
                        "--frames %d is not a multiple of the series' %d steps (every step gets "
                        "the same number of frames)",
                        frames, s->count);
    if (opt->orbit != 0 && frames < 2)
        return ivr_fail(err,
                        "--orbit turns the camera over the frames: it needs --frames F with F of "
                        "2 or more (the series has %d frame)",
                        frames);
    s->frames = opt->frames = frames;
    s->per_step = frames / s->count;
    return 0;
}

int series_open(ivr_options *opt, int rank, series **out, ivr_err *err) {
    *out = NULL;
    int count;
    char **paths;
    long *numbers;
    if (series_list(opt, &count, &paths, &numbers, err))
        return -1;
    if (!paths)
        return 0;
    series *s = calloc(1, sizeof *s);
    if (!s) {
        series_free_list(count, paths, numbers);
        return ivr_fail(err, "out of memory for the series");
    }
    s->count = count, s->path = paths, s->number = numbers;
    s->request = opt->request;
    s->comm = MPI_COMM_NULL;
    s->mine = calloc((size_t)count * SERIES_METRICS, sizeof *s->mine);
    *out = s;
    if (!s->mine)
        return ivr_fail(err, "out of memory for the statistics of %d steps", count);
    if (series_frames(s, opt, err))
        return -1;
    if (rank == 0 && options_is_movie(opt->output) && !opt->serve)
        return movie_check_encoder(opt->output, err);
    return 0;
}

int series_steps(const series *s) {
    return s->count;
}

const long *series_numbers(const series *s) {
    return s->number;
}

const char *series_path(const series *s, int index) {
    return s->path[index];
}

/* ---- the header check ---- */

static int series_differs(double a, double b) {
    return fabs(a - b) > 1e-9 * fmax(1.0, fmax(fabs(a), fabs(b)));
}

int series_check_header(const ivr_volume_info *first, const ivr_volume_info *step,
                        const char *first_path, ivr_err *err) {
    char was[160] = "", now[160] = "";
    const char *what = NULL;
    const int *d = first->dims, *e = step->dims;
    const double *a = first->spacing, *b = step->spacing;
    if (memcmp(d, e, sizeof first->dims)) {
        what = "dims";
        snprintf(was, sizeof was, "%dx%dx%d", d[0], d[1], d[2]);
        snprintf(now, sizeof now, "%dx%dx%d", e[0], e[1], e[2]);
    } else if (first->type != step->type) {
        what = "voxel type";
        snprintf(was, sizeof was, "%s", voxel_type_name(first->type));
        snprintf(now, sizeof now, "%s", voxel_type_name(step->type));
    } else if (series_differs(a[0], b[0]) || series_differs(a[1], b[1]) ||
               series_differs(a[2], b[2])) {
        what = "spacing";
        snprintf(was, sizeof was, "%g,%g,%g", a[0], a[1], a[2]);
        snprintf(now, sizeof now, "%g,%g,%g", b[0], b[1], b[2]);
    } else {
        a = first->origin, b = step->origin;
        if (!series_differs(a[0], b[0]) && !series_differs(a[1], b[1]) &&
            !series_differs(a[2], b[2]))
            return 0;
        what = "origin";
        snprintf(was, sizeof was, "%g,%g,%g", a[0], a[1], a[2]);
        snprintf(now, sizeof now, "%g,%g,%g", b[0], b[1], b[2]);
    }
    return ivr_fail(err,
                    "%s: %s %s, not the first step's %s (%s): every step of a series needs "
                    "the first step's dims, voxel type, spacing and origin",
                    step->data_path, what, now, was, first_path);
}

/* ---- the reader ---- */

static void series_step_free(series_step *step) {
    free(step->voxels);
    free(step->block_min);
    free(step->block_max);
    step->voxels = NULL, step->block_min = step->block_max = NULL;
}

/* The step's empty-space grid, here rather than in the main thread's upload
 * (one thread: the renderer has the cores). */
static int series_grid(series_job *j, ivr_err *err) {
    const ivr_member *m = j->c->member;
    render_brick b = {.type = voxel_memory_type(j->step.info.type), .data = j->step.voxels};
    memcpy(b.dims, m->held_dims, sizeof b.dims);
    size_t blocks = render_block_count(b.dims);
    j->step.block_min = malloc(sizeof(float) * blocks);
    j->step.block_max = malloc(sizeof(float) * blocks);
    if (!j->step.block_min || !j->step.block_max ||
        render_block_ranges(&b, 1, j->step.block_min, j->step.block_max))
        return ivr_fail(err, "out of memory for the empty-space grid");
    return 0;
}

/* Header, check, agreement on the header over the reader's communicator
 * (so that no rank starts the collective reads alone), the share, its grid. */
static void series_fetch(series_job *j) {
    const series_context *c = j->c;
    ivr_err *err = &j->err;
    j->started = ivr_now();
    j->step.index = j->index;
    const char *path = j->s->path[j->index];
    int bad = volume_read_header_as(path, &j->s->request, &j->step.info, err) ||
              series_check_header(c->first, &j->step.info, j->s->path[0], err);
    /* Every step's missing voxels map as the first's (docs/design.md:
     * Missing values): the table's fade is the first step's. */
    j->step.info.missing = c->first->missing;
    int any = bad;
    MPI_Allreduce(&bad, &any, 1, MPI_INT, MPI_MAX, j->comm);
    if (any && !bad) {
        ivr_fail(err, "%s: not loaded: another rank could not use its header", path);
        err->echo = 1;
    }
    bad = any ||
          load_member(j->comm, &j->step.info, c->lay, c->member, c->filter, &j->step.voxels, &j->ls,
                      err) ||
          series_grid(j, err);
    if (bad) {
        series_step_free(&j->step);
        ivr_fail_prefix(err, "step %ld", j->s->number[j->index]);
    }
    j->failed = bad;
    j->finished = ivr_now();
}

static void *series_reader(void *arg) {
    series_fetch(arg);
    return NULL;
}

/* Starts loading step index: in the reader thread when it can run, else
 * (serially) when series_wait asks for it. */
static void series_start(series *s, const series_context *c, int index) {
    series_job *j = &s->job;
    memset(j, 0, sizeof *j);
    j->s = s, j->c = c, j->comm = s->comm, j->index = index;
    s->running = s->threaded && pthread_create(&s->thread, NULL, series_reader, j) == 0;
}

/* Step index's share, loaded by now; agreed. *waited: the main thread's
 * seconds spent waiting for it. */
static int series_wait(series *s, int index, double *waited, series_job **out,
                       const series_pipeline *p, ivr_err *err) {
    series_job *j = &s->job;
    double t0 = ivr_now();
    watchdog_stage("load");
    if (s->running) {
        pthread_join(s->thread, NULL);
        s->running = 0;
    } else {
        j->index = index;
        series_fetch(j);
    }
    *waited = ivr_now() - t0;
    *out = j;
    if (j->failed)
        *err = j->err;
    return p->agree(p->user, j->failed, err);
}

/* ---- statistics ---- */

static double *series_row(series *s, int k) {
    return s->mine + (size_t)k * SERIES_METRICS;
}

/* The stage seconds a step's metrics are differences of. */
static void series_stage_now(const stats_rank *st, double v[SERIES_METRICS]) {
    const double *t = st->seconds;
    memset(v, 0, sizeof(double) * SERIES_METRICS);
    v[SERIES_UPLOAD] = t[STAGE_UPLOAD];
    v[SERIES_RENDER] = t[STAGE_RENDER] + t[STAGE_READBACK];
    v[SERIES_COMPOSITE] = t[STAGE_COMPOSITE];
    v[SERIES_GATHER] = t[STAGE_CONVERT] + t[STAGE_GATHER] + t[STAGE_REARRANGE];
    v[SERIES_WRITE] = t[STAGE_WRITE];
}

/* Collective: min, mean and max over ranks of one step's (or the totals')
 * metrics, into out on rank 0 (out may be NULL elsewhere). */
static void series_reduce(const double v[SERIES_METRICS], stats_spread *out, int ranks) {
    double lo[SERIES_METRICS], hi[SERIES_METRICS], sum[SERIES_METRICS];
    MPI_Reduce(v, lo, SERIES_METRICS, MPI_DOUBLE, MPI_MIN, 0, MPI_COMM_WORLD);
    MPI_Reduce(v, hi, SERIES_METRICS, MPI_DOUBLE, MPI_MAX, 0, MPI_COMM_WORLD);
    MPI_Reduce(v, sum, SERIES_METRICS, MPI_DOUBLE, MPI_SUM, 0, MPI_COMM_WORLD);
    for (int i = 0; out && i < SERIES_METRICS; i++)
        out[i] = (stats_spread){lo[i], sum[i] / ranks, hi[i]};
}

/* One line on rank 0 after each step: the slowest rank's seconds, the
 * rate so far and the time left at that rate. */
static void series_progress(const series *s, int k, const stats_spread *v, double elapsed) {
    double rate = (k + 1) / elapsed, left = (s->count - k - 1) / rate;
    printf("step %ld (%d/%d): %.3f s; load %.3f s (%.3f s hidden), render %.3f s, composite "
           "%.3f s, gather %.3f s, write %.3f s; %.2f steps/s, %.1f s left\n",
           s->number[k], k + 1, s->count, v[SERIES_WALL].max, v[SERIES_LOAD].max,
           v[SERIES_HIDDEN].min, v[SERIES_RENDER].max, v[SERIES_COMPOSITE].max,
           v[SERIES_GATHER].max, v[SERIES_WRITE].max, rate, left);
    fflush(stdout);
}

/* The totals: each rank's sums over the steps, over ranks; the rate and
 * the share of the load (steps after the first) that was hidden. */
static void series_summarise(series *s, const series_context *c) {
    double sum[SERIES_METRICS] = {0}, later[2] = {0, 0}, later_all[2] = {0, 0};
    for (int k = 0; k < s->count; k++)
        for (int m = 0; m < SERIES_METRICS; m++)
            sum[m] += series_row(s, k)[m];
    for (int k = 1; k < s->count; k++)
        later[0] += series_row(s, k)[SERIES_LOAD], later[1] += series_row(s, k)[SERIES_HIDDEN];
    stats_series *t = &s->summary;
    series_reduce(sum, c->rank == 0 ? t->total : NULL, c->ranks);
    MPI_Reduce(later, later_all, 2, MPI_DOUBLE, MPI_SUM, 0, MPI_COMM_WORLD);
    if (c->rank != 0)
        return;
    t->steps = s->count, t->frames_per_step = s->per_step, t->prefetch = s->prefetch;
    t->number = s->number, t->path = (const char *const *)s->path, t->step = s->spread;
    t->steps_per_second = t->total[SERIES_WALL].max > 0 ? s->count / t->total[SERIES_WALL].max : 0;
    t->hidden_percent = later_all[0] > 0 ? 100.0 * later_all[1] / later_all[0] : 0;
    s->have_summary = s->spread != NULL;
}

const stats_series *series_stats(const series *s) {
    return s && s->have_summary ? &s->summary : NULL;
}

/* ---- frames ---- */

/* Rank 0 writes frame f: a PNG of its own, or the movie's next frame. */
static int series_write(series *s, const series_context *c, int f, const uint8_t *rgb,
                        ivr_err *err) {
    if (c->rank != 0)
        return 0;
    double t = ivr_now();
    int rc;
    if (s->movie) {
        rc = movie_frame(s->movie, rgb, err);
    } else {
        char path[4096];
        image_frame_path(c->opt->output, f, s->frames, path, sizeof path);
        rc = image_write_png(path, rgb, c->opt->width, c->opt->height, err);
        if (rc == 0)
            stop_frame_done(path);
    }
    c->stats->seconds[STAGE_WRITE] += ivr_now() - t;
    return rc;
}

/* Step k's frames: the camera turns by orbit / frames before every frame
 * but the first, as in a single volume's orbit. */
static int series_frames_of(series *s, const series_context *c, const series_pipeline *p, int k,
                            ivr_camera *cam, ivr_err *err) {
    const ivr_options *o = c->opt;
    double center[3];
    for (int a = 0; a < 3; a++)
        center[a] = 0.5 * (c->world_lo[a] + c->world_hi[a]);
    for (int j = 0; j < s->per_step; j++) {
        int f = k * s->per_step + j;
        if (f > 0)
            camera_orbit(cam, center, o->orbit / s->frames);
        if (f < o->first_frame) /* --first-frame: the camera turns as it did */
            continue;
        const uint8_t *rgb = NULL;
        if (p->frame(p->user, cam, &rgb, err))
            return -1;
        if (f == o->first_frame)
            c->stats->first_frame = ivr_now() - c->start;
        if (p->agree(p->user, series_write(s, c, f, rgb, err) != 0, err))
            return -1;
    }
    return 0;
}

/* Step k (k > 0) into the renderer: the share the reader loaded, its
 * seconds and bytes in the statistics. */
static int series_take(series *s, const series_context *c, const series_pipeline *p, int k,
                       ivr_err *err) {
    double waited = 0;
    series_job *j;
    if (series_wait(s, k, &waited, &j, p, err))
        return -1;
    double *row = series_row(s, k), load = j->finished - j->started;
    row[SERIES_LOAD] = load;
    row[SERIES_HIDDEN] = load - waited > 0 ? load - waited : 0;
    c->stats->seconds[STAGE_LOAD] += load;
    c->stats->bytes_read += j->ls.bytes_read;
    int failed = p->volume(p->user, &j->step, err) != 0;
    series_step_free(&j->step);
    return p->agree(p->user, failed, err);
}

/* How the next step is loaded: in the reader thread, or why not. */
static void series_choose_reader(series *s, const ivr_options *o) {
    int level = MPI_THREAD_SINGLE;
    MPI_Query_thread(&level);
    s->threaded = o->prefetch && level == MPI_THREAD_MULTIPLE;
    if (!o->prefetch)
        s->prefetch = "off";
    else if (s->threaded)
        s->prefetch = "thread";
    else {
        snprintf(s->why, sizeof s->why,
                 "main thread (MPI gave thread level %d, not MPI_THREAD_MULTIPLE)", level);
        s->prefetch = s->why;
    }
}

static int series_begin(series *s, const series_context *c, const series_pipeline *p,
                        ivr_camera *cam, ivr_err *err) {
    const ivr_options *o = c->opt;
    series_choose_reader(s, o);
    MPI_Comm_dup(MPI_COMM_WORLD, &s->comm);
    s->spread = c->rank == 0 ? calloc((size_t)s->count * SERIES_METRICS, sizeof *s->spread) : NULL;
    int failed = (c->rank == 0 && !s->spread && ivr_fail(err, "out of memory for statistics")) ||
                 camera_setup(&o->camera, c->world_lo, c->world_hi, o->width, o->height, cam, err);
    if (!failed && c->rank == 0 && options_is_movie(o->output))
        failed = movie_open(o->output, o->width, o->height, o->fps, &s->movie, err) != 0;
    return p->agree(p->user, failed, err);
}

/* The reader loading step index + 1 while step index renders is joined
 * before series_render returns on any path: its job points into the
 * caller's context, which ends with the call. */
static void series_settle(series *s) {
    if (s->running)
        pthread_join(s->thread, NULL);
    s->running = 0;
    series_step_free(&s->job.step);
}

static int series_render_all(series *s, const series_context *c, const series_pipeline *p,
                             ivr_err *err) {
    ivr_camera cam;
    if (series_begin(s, c, p, &cam, err))
        return -1;
    series_row(s, 0)[SERIES_LOAD] = c->first_load;
    double t0 = ivr_now(), step_start = t0;
    for (int k = 0; k < s->count; k++) {
        double before[SERIES_METRICS], after[SERIES_METRICS];
        series_stage_now(c->stats, before);
        if (k > 0 && series_take(s, c, p, k, err))
            return -1;
        if (k + 1 < s->count) /* without the reader thread: loaded when its turn comes */
            series_start(s, c, k + 1);
        if (series_frames_of(s, c, p, k, &cam, err))
            return -1;
        series_stage_now(c->stats, after);
        double *row = series_row(s, k), now = ivr_now();
        for (int m = SERIES_UPLOAD; m <= SERIES_WRITE; m++)
            row[m] = after[m] - before[m];
        row[SERIES_WALL] = now - step_start;
        step_start = now;
        stats_spread *v = s->spread ? s->spread + (size_t)k * SERIES_METRICS : NULL;
        series_reduce(row, v, c->ranks);
        if (v)
            series_progress(s, k, v, now - t0);
    }
    int failed = c->rank == 0 && movie_close(s->movie, 1, err) != 0;
    s->movie = NULL;
    if (p->agree(p->user, failed, err))
        return -1;
    series_summarise(s, c);
    return 0;
}

int series_render(series *s, const series_context *c, const series_pipeline *p, ivr_err *err) {
    int rc = series_render_all(s, c, p, err);
    series_settle(s);
    return rc;
}

int series_show_step(series *s, const series_context *c, const series_pipeline *p, int index,
                     ivr_err *err) {
    series_job *j = &s->job;
    memset(j, 0, sizeof *j);
    j->s = s, j->c = c, j->comm = MPI_COMM_WORLD, j->index = index;
    series_fetch(j);
    if (j->failed)
        *err = j->err;
    if (p->agree(p->user, j->failed, err))
        return -1;
    int failed = p->volume(p->user, &j->step, err) != 0;
    series_step_free(&j->step);
    return p->agree(p->user, failed, err);
}

void series_free(series *s) {
    if (!s)
        return;
    series_settle(s);
    movie_close(s->movie, 0, NULL);
    if (s->comm != MPI_COMM_NULL)
        MPI_Comm_free(&s->comm);
    series_free_list(s->count, s->path, s->number);
    free(s->mine);
    free(s->spread);
    free(s);
}
