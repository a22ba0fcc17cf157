#include "run/stats.h"

#include <cjson/cJSON.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

static const char *const STAGE_NAMES[STAGE_COUNT] = {"load",      "upload",  "render", "readback",
                                                     "composite", "convert", "gather", "rearrange",
                                                     "write",     "total"};

static const char *const SERIES_NAMES[SERIES_METRICS] = {
    "load", "load_hidden", "upload", "render", "composite", "gather", "write", "wall"};

const char *stats_series_metric_name(int metric) {
    return SERIES_NAMES[metric];
}

const char *stats_stage_name(stats_stage stage) {
    return STAGE_NAMES[stage];
}

uint64_t stats_peak_rss_bytes(void) {
    struct rusage ru;
    return getrusage(RUSAGE_SELF, &ru) == 0 ? (uint64_t)ru.ru_maxrss * 1024u : 0; /* KiB */
}

uint64_t stats_file_rss_bytes(void) {
    FILE *f = fopen("/proc/self/status", "r");
    char line[256];
    unsigned long long kib = 0;
    while (f && fgets(line, sizeof line, f))
        if (sscanf(line, "RssFile: %llu kB", &kib) == 1)
            break;
    if (f)
        fclose(f);
    return (uint64_t)kib * 1024u;
}

double stats_cpu_seconds(void) {
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static int stats_mpi(int rc, const char *what, ivr_err *err) {
    return rc == MPI_SUCCESS ? 0 : ivr_fail(err, "MPI: %s failed", what);
}

/* The model's parts and peak, the measured staging and frame buffers: min
 * and max over ranks. */
static int stats_reduce_memory(MPI_Comm comm, const stats_rank *mine, stats_summary *s,
                               ivr_err *err) {
    enum { P = MEMORY_PARTS + 1, M = P + 3 };
    uint64_t v[M], lo[M], hi[M];
    memcpy(v, mine->memory.part, sizeof mine->memory.part);
    v[MEMORY_PARTS] = mine->memory.peak;
    v[P] = mine->load_staging, v[P + 1] = mine->frame_bytes, v[P + 2] = stats_file_rss_bytes();
    if (stats_mpi(MPI_Allreduce(v, lo, M, MPI_UINT64_T, MPI_MIN, comm), "stats min", err) ||
        stats_mpi(MPI_Allreduce(v, hi, M, MPI_UINT64_T, MPI_MAX, comm), "stats max", err))
        return -1;
    memcpy(s->memory_min, lo, sizeof s->memory_min);
    memcpy(s->memory_max, hi, sizeof s->memory_max);
    s->load_staging_min = lo[P], s->load_staging_max = hi[P];
    s->frame_bytes_min = lo[P + 1], s->frame_bytes_max = hi[P + 1];
    s->file_rss_min = lo[P + 2], s->file_rss_max = hi[P + 2];
    return 0;
}

int stats_reduce(MPI_Comm comm, const stats_rank *mine, stats_summary *s, ivr_err *err) {
    enum { N = STAGE_COUNT + 1 };
    double v[N], lo[N], hi[N], sum[N];
    memcpy(v, mine->seconds, sizeof mine->seconds);
    v[STAGE_COUNT] = mine->cpu_seconds;
    int ranks;
    MPI_Comm_size(comm, &ranks);
    if (stats_mpi(MPI_Allreduce(v, lo, N, MPI_DOUBLE, MPI_MIN, comm), "stats min", err) ||
        stats_mpi(MPI_Allreduce(v, hi, N, MPI_DOUBLE, MPI_MAX, comm), "stats max", err) ||
        stats_mpi(MPI_Allreduce(v, sum, N, MPI_DOUBLE, MPI_SUM, comm), "stats sum", err))
        return -1;
    for (int i = 0; i < STAGE_COUNT; i++)
        s->stage[i] = (stats_spread){lo[i], sum[i] / ranks, hi[i]};
    s->cpu_seconds = (stats_spread){lo[STAGE_COUNT], sum[STAGE_COUNT] / ranks, hi[STAGE_COUNT]};
    enum { C = 14 };
    const uint64_t all_in_place =
        mine->composite_frames > 0 && mine->composite_in_place == mine->composite_frames;
    uint64_t c[C] = {mine->samples,
                     mine->bytes_composite,
                     mine->bytes_gather,
                     mine->voxels,
                     mine->volume_bytes,
                     mine->node_ranks,
                     mine->pocl_threads,
                     stats_peak_rss_bytes(),
                     mine->bytes_read,
                     mine->bytes_composite_bound,
                     all_in_place,
                     mine->gradients.frames_sampled,
                     mine->gradients.frames_packed,
                     (uint64_t)mine->gradients.refused};
    uint64_t csum[C], cmax[C], cmin[C];
    if (stats_mpi(MPI_Allreduce(c, csum, C, MPI_UINT64_T, MPI_SUM, comm), "stats sum", err) ||
        stats_mpi(MPI_Allreduce(c, cmax, C, MPI_UINT64_T, MPI_MAX, comm), "stats max", err) ||
        stats_mpi(MPI_Allreduce(c, cmin, C, MPI_UINT64_T, MPI_MIN, comm), "stats min", err))
        return -1;
    s->samples = csum[0];
    s->composite_total = csum[1], s->composite_max = cmax[1];
    s->gather_total = csum[2], s->gather_max = cmax[2];
    s->voxels_min = cmin[3], s->voxels_max = cmax[3];
    s->volume_bytes_min = cmin[4], s->volume_bytes_max = cmax[4];
    if (stats_mpi(MPI_Allreduce(&mine->first_frame, &s->first_frame, 1, MPI_DOUBLE, MPI_MAX, comm),
                  "stats first frame", err))
        return -1;
    s->node_ranks_min = cmin[5], s->node_ranks_max = cmax[5];
    s->pocl_threads_min = cmin[6], s->pocl_threads_max = cmax[6];
    s->peak_rss_min = cmin[7], s->peak_rss_max = cmax[7];
    s->bytes_read_min = cmin[8], s->bytes_read_max = cmax[8], s->bytes_read_total = csum[8];
    s->composite_bound_total = csum[9], s->composite_bound_max = cmax[9];
    s->composite_in_place = cmin[10] == 1;
    s->gradients = (gradient_use){csum[11], csum[12], (int)cmax[13]};
    if (stats_reduce_memory(comm, mine, s, err))
        return -1;
    s->rank_cores = malloc((size_t)ranks * NODE_CORES_TEXT);
    if (!s->rank_cores)
        return ivr_fail(err, "out of memory for the statistics");
    if (stats_mpi(MPI_Allgather(mine->cores, NODE_CORES_TEXT, MPI_CHAR, s->rank_cores,
                                NODE_CORES_TEXT, MPI_CHAR, comm),
                  "stats cores", err))
        return -1;
    stats_spread r = s->stage[STAGE_RENDER];
    s->load_imbalance = r.max > 0 ? (r.max - r.mean) / r.max : 0;
    return 0;
}

/* Which gradients shaded the frames: "packed", "sampled", "both" (some
 * ranks or frames could not have the packed ones) or "none" (no shaded
 * ray-cast frame). */
static const char *stats_gradients_ran(const gradient_use *g) {
    return g->frames_packed && g->frames_sampled ? "both"
           : g->frames_packed                    ? "packed"
           : g->frames_sampled                   ? "sampled"
                                                 : "none";
}

/* {"asked", "ran", "frames_sampled", "frames_packed"} and, where packed
 * gradients were asked for and not used, "refused": why. */
static cJSON *stats_gradients_json(const stats_summary *s) {
    cJSON *o = cJSON_CreateObject();
    cJSON_AddStringToObject(o, "asked", s->gradients_asked);
    cJSON_AddStringToObject(o, "ran", stats_gradients_ran(&s->gradients));
    cJSON_AddNumberToObject(o, "frames_sampled", (double)s->gradients.frames_sampled);
    cJSON_AddNumberToObject(o, "frames_packed", (double)s->gradients.frames_packed);
    if (s->gradients.refused != GRADIENT_USED)
        cJSON_AddStringToObject(o, "refused", gradient_refusal_text(s->gradients.refused));
    return o;
}

static cJSON *stats_spread_json(stats_spread v) {
    cJSON *o = cJSON_CreateObject();
    cJSON_AddNumberToObject(o, "min", v.min);
    cJSON_AddNumberToObject(o, "mean", v.mean);
    cJSON_AddNumberToObject(o, "max", v.max);
    return o;
}

static cJSON *stats_pair(const char *a, double va, const char *b, double vb) {
    cJSON *o = cJSON_CreateObject();
    cJSON_AddNumberToObject(o, a, va);
    cJSON_AddNumberToObject(o, b, vb);
    return o;
}

/* parent[key] = {"min": lo, "max": hi}: a figure's spread over the ranks. */
static void stats_add_spread(cJSON *parent, const char *key, double lo, double hi) {
    cJSON_AddItemToObject(parent, key, stats_pair("min", lo, "max", hi));
}

/* The layout: lattice strides and pixel pattern, each listed member's
 * offsets and compact image size (docs/design.md: Volume interleaving,
 * Pixel interleaving). */
static cJSON *stats_layout_json(const ivr_layout_summary *l) {
    cJSON *o = cJSON_CreateObject();
    cJSON_AddNumberToObject(o, "volume_interleave", l->volume_interleave);
    cJSON_AddItemToObject(o, "lattice_stride", cJSON_CreateIntArray(l->lattice_stride, 3));
    cJSON_AddStringToObject(o, "pixel_first_axis", l->pixel_first_axis ? "rows" : "columns");
    cJSON_AddItemToObject(o, "pixel_stride", cJSON_CreateIntArray(l->pixel_stride, 2));
    cJSON *members = cJSON_AddArrayToObject(o, "members");
    for (int m = 0; m < l->listed; m++) {
        cJSON *one = cJSON_CreateObject();
        cJSON_AddItemToObject(one, "lattice_offset",
                              cJSON_CreateIntArray(l->member[m].lattice_offset, 3));
        cJSON_AddItemToObject(one, "pixel_offset",
                              cJSON_CreateIntArray(l->member[m].pixel_offset, 2));
        cJSON_AddItemToObject(one, "compact", cJSON_CreateIntArray(l->member[m].compact, 2));
        cJSON_AddItemToArray(members, one);
    }
    return o;
}

static cJSON *stats_series_metrics(const stats_spread *v) {
    cJSON *o = cJSON_CreateObject();
    for (int m = 0; m < SERIES_METRICS; m++)
        cJSON_AddItemToObject(o, SERIES_NAMES[m], stats_spread_json(v[m]));
    return o;
}

/* The series: totals, then one entry per step (docs/design.md: Time series). */
static cJSON *stats_series_json(const stats_series *t) {
    cJSON *o = cJSON_CreateObject();
    cJSON_AddNumberToObject(o, "steps", t->steps);
    cJSON_AddNumberToObject(o, "frames_per_step", t->frames_per_step);
    cJSON_AddStringToObject(o, "prefetch", t->prefetch ? t->prefetch : "");
    cJSON_AddNumberToObject(o, "steps_per_second", t->steps_per_second);
    cJSON_AddNumberToObject(o, "load_hidden_percent", t->hidden_percent);
    cJSON_AddItemToObject(o, "total", stats_series_metrics(t->total));
    cJSON *steps = cJSON_AddArrayToObject(o, "per_step");
    for (int k = 0; k < t->steps; k++) {
        cJSON *one = stats_series_metrics(t->step + (size_t)k * SERIES_METRICS);
        cJSON_AddNumberToObject(one, "step", (double)t->number[k]);
        cJSON_AddStringToObject(one, "path", t->path[k]);
        cJSON_AddItemToArray(steps, one);
    }
    return o;
}

/* The memory model (memory.h) and what the load and the frames measured. */
static void stats_memory_json(cJSON *root, const stats_summary *s) {
    cJSON *model = cJSON_AddObjectToObject(root, "memory_model_bytes_per_rank");
    stats_add_spread(model, "peak", s->memory_min[MEMORY_PARTS], s->memory_max[MEMORY_PARTS]);
    for (int p = 0; p < MEMORY_PARTS; p++)
        stats_add_spread(model, memory_part_name((memory_part)p), s->memory_min[p],
                         s->memory_max[p]);
    if (s->mem_limit > 0 && isfinite(s->mem_limit))
        cJSON_AddNumberToObject(root, "mem_limit_bytes", s->mem_limit);
    stats_add_spread(root, "load_staging_bytes_per_rank", s->load_staging_min, s->load_staging_max);
    stats_add_spread(root, "frame_buffer_bytes_per_rank", s->frame_bytes_min, s->frame_bytes_max);
    stats_add_spread(root, "file_backed_rss_bytes_per_rank", s->file_rss_min, s->file_rss_max);
}

/* {"name", "points": [[value, r, g, b, a], ...]} and for auto the
 * background its marks left out. */
static cJSON *stats_tf_json(const stats_summary *s) {
    cJSON *o = cJSON_CreateObject(), *points = cJSON_CreateArray();
    cJSON_AddStringToObject(o, "name", s->tf_name ? s->tf_name : "");
    if (s->tf_background) {
        cJSON_AddStringToObject(o, "background", s->tf_background);
        cJSON_AddNumberToObject(o, "edge", s->tf_edge);
    }
    for (int p = 0; p < s->tf->count; p++) {
        double v[5] = {s->tf->points[p].value};
        memcpy(v + 1, s->tf->points[p].rgba, sizeof s->tf->points[p].rgba);
        cJSON_AddItemToArray(points, cJSON_CreateDoubleArray(v, 5));
    }
    cJSON_AddItemToObject(o, "points", points);
    return o;
}

static cJSON *stats_json(const stats_summary *s) {
    cJSON *root = cJSON_CreateObject();
    cJSON_AddNumberToObject(root, "ranks", s->ranks);
    cJSON_AddNumberToObject(root, "interleave", s->interleave);
    cJSON_AddNumberToObject(root, "groups", s->groups);
    cJSON_AddNumberToObject(root, "members", s->members);
    cJSON_AddNumberToObject(root, "frames", s->frames);
    if (s->filter)
        cJSON_AddStringToObject(root, "filter", s->filter);
    int image[2] = {s->width, s->height};
    cJSON_AddItemToObject(root, "image", cJSON_CreateIntArray(image, 2));
    cJSON *vol = cJSON_AddObjectToObject(root, "volume");
    cJSON_AddItemToObject(vol, "dims", cJSON_CreateIntArray(s->dims, 3));
    cJSON_AddStringToObject(vol, "type", s->type ? s->type : "");
    if (s->source && s->source[0])
        cJSON_AddStringToObject(vol, "source", s->source);
    if (s->reads)
        cJSON_AddStringToObject(vol, "reads", s->reads);
    if (s->range_mode) {
        cJSON *range = cJSON_AddObjectToObject(vol, "value_range");
        cJSON_AddStringToObject(range, "mode", s->range_mode);
        cJSON_AddNumberToObject(range, "lo", s->range_lo);
        cJSON_AddNumberToObject(range, "hi", s->range_hi);
        cJSON_AddNumberToObject(range, "min", s->data_min);
        cJSON_AddNumberToObject(range, "max", s->data_max);
        cJSON_AddNumberToObject(range, "non_finite", (double)s->non_finite);
        cJSON_AddNumberToObject(range, "counted", (double)s->counted);
        cJSON_AddNumberToObject(range, "nan", (double)s->nan);
        cJSON_AddNumberToObject(range, "fill", (double)s->fill);
        if (s->has_fill)
            cJSON_AddNumberToObject(range, "fill_value", s->fill_value);
        cJSON_AddNumberToObject(range, "missing", (double)(s->nan + s->fill));
    }
    if (s->tf)
        cJSON_AddItemToObject(root, "transfer_function", stats_tf_json(s));
    if (s->device)
        cJSON_AddStringToObject(root, "device", s->device);
    if (s->renderer)
        cJSON_AddStringToObject(root, "renderer", s->renderer);
    if (s->composite)
        cJSON_AddStringToObject(root, "composite", s->composite);
    if (s->gradients_asked)
        cJSON_AddItemToObject(root, "gradients", stats_gradients_json(s));
    cJSON *stages = cJSON_AddObjectToObject(root, "stages");
    for (int i = 0; i < STAGE_COUNT; i++)
        cJSON_AddItemToObject(stages, STAGE_NAMES[i], stats_spread_json(s->stage[i]));
    cJSON_AddItemToObject(root, "cpu_seconds", stats_spread_json(s->cpu_seconds));
    cJSON *bytes = cJSON_AddObjectToObject(root, "bytes_sent");
    cJSON *composite = cJSON_AddObjectToObject(bytes, "composite");
    cJSON_AddNumberToObject(composite, "total", (double)s->composite_total);
    cJSON_AddNumberToObject(composite, "max_rank", (double)s->composite_max);
    cJSON_AddItemToObject(composite, "bound",
                          stats_pair("total", (double)s->composite_bound_total, "max_rank",
                                     (double)s->composite_bound_max));
    if (s->composite_bound)
        cJSON_AddStringToObject(composite, "bound_model", s->composite_bound);
    cJSON_AddStringToObject(composite, "transport",
                            s->composite_bound_max == 0 ? "none"
                            : s->composite_in_place     ? "in-place"
                                                        : "messages");
    cJSON_AddItemToObject(
        bytes, "gather",
        stats_pair("total", (double)s->gather_total, "max_rank", (double)s->gather_max));
    stats_add_spread(root, "voxels_per_rank", s->voxels_min, s->voxels_max);
    stats_add_spread(root, "volume_bytes_per_rank", s->volume_bytes_min, s->volume_bytes_max);
    stats_add_spread(root, "peak_rss_bytes_per_rank", s->peak_rss_min, s->peak_rss_max);
    stats_memory_json(root, s);
    stats_add_spread(root, "node_ranks", s->node_ranks_min, s->node_ranks_max);
    stats_add_spread(root, "pocl_threads", s->pocl_threads_min, s->pocl_threads_max);
    if (s->rank_cores) {
        cJSON *cores = cJSON_AddArrayToObject(root, "cores_per_rank");
        for (int r = 0; r < s->ranks; r++)
            cJSON_AddItemToArray(cores, cJSON_CreateString(s->rank_cores + r * NODE_CORES_TEXT));
    }
    cJSON *read = stats_pair("min", (double)s->bytes_read_min, "max", (double)s->bytes_read_max);
    cJSON_AddNumberToObject(read, "total", (double)s->bytes_read_total);
    cJSON_AddItemToObject(root, "bytes_read_per_rank", read);
    cJSON_AddNumberToObject(root, "samples", (double)s->samples);
    cJSON_AddNumberToObject(root, "load_imbalance", s->load_imbalance);
    cJSON_AddNumberToObject(root, "first_frame_seconds", s->first_frame);
    double render = s->stage[STAGE_RENDER].max;
    cJSON_AddNumberToObject(root, "samples_per_second", render > 0 ? s->samples / render : 0);
    if (s->layout)
        cJSON_AddItemToObject(root, "layout", stats_layout_json(s->layout));
    if (s->series)
        cJSON_AddItemToObject(root, "series", stats_series_json(s->series));
    return root;
}

void stats_free(stats_summary *s) {
    free(s->rank_cores);
    s->rank_cores = NULL;
}

int stats_write_json(const char *path, const stats_summary *s, ivr_err *err) {
    cJSON *root = stats_json(s);
    char *text = cJSON_Print(root);
    cJSON_Delete(root);
    if (!text)
        return ivr_fail(err, "%s: out of memory formatting statistics", path);
    char tmp[4096];
    snprintf(tmp, sizeof tmp, "%s.tmp.%ld", path, (long)getpid());
    FILE *f = fopen(tmp, "w");
    int bad = !f || fputs(text, f) < 0 || fputc('\n', f) < 0;
    if (f)
        bad |= fclose(f) != 0;
    free(text);
    if (bad || rename(tmp, path) != 0) {
        remove(tmp);
        return ivr_fail(err, "%s: cannot write the statistics", path);
    }
    return 0;
}

void stats_print_table(FILE *out, const stats_summary *s) {
    fprintf(out, "ivr: %d rank(s), interleave %d (%d groups x %d members), %d frame(s), %dx%d\n",
            s->ranks, s->interleave, s->groups, s->members, s->frames, s->width, s->height);
    fprintf(out, "  volume %dx%dx%d %s, renderer %s%s%s\n", s->dims[0], s->dims[1], s->dims[2],
            s->type ? s->type : "", s->renderer ? s->renderer : "raycast",
            s->device ? ", device " : "", s->device ? s->device : "");
    if (s->source && s->source[0])
        fprintf(out, "  source %s%s%s%s\n", s->source, s->reads ? ", " : "",
                s->reads ? s->reads : "", s->reads ? " reads" : "");
    if (s->gradients_asked)
        fprintf(out, "  gradients %s asked, %s ran (frames: %llu sampled, %llu packed)%s%s\n",
                s->gradients_asked, stats_gradients_ran(&s->gradients),
                (unsigned long long)s->gradients.frames_sampled,
                (unsigned long long)s->gradients.frames_packed,
                s->gradients.refused != GRADIENT_USED ? "; packed refused: " : "",
                s->gradients.refused != GRADIENT_USED ? gradient_refusal_text(s->gradients.refused)
                                                      : "");
    if (s->range_mode)
        fprintf(out, "  values %.6g..%.6g (--range %s; data %.6g..%.6g)\n", s->range_lo,
                s->range_hi, s->range_mode, s->data_min, s->data_max);
    if (s->tf && s->tf_background) {
        fprintf(out, "  tf %s: background %s", s->tf_name, s->tf_background);
        if (strcmp(s->tf_background, "none"))
            fprintf(out, " (%s %.6g)", strcmp(s->tf_background, "low") ? "above" : "below",
                    s->tf_edge);
        fprintf(out, ", points at");
        for (int p = 0; p < s->tf->count; p++)
            fprintf(out, " %.6g", s->tf->points[p].value);
        fprintf(out, "\n");
    }
    if (s->range_mode && s->nan + s->fill)
        fprintf(out, "  missing %llu voxels (NaN %llu, --fill %llu): transparent\n",
                (unsigned long long)(s->nan + s->fill), (unsigned long long)s->nan,
                (unsigned long long)s->fill);
    fprintf(out, "  %-10s %10s %10s %10s\n", "stage", "min s", "mean s", "max s");
    for (int i = 0; i < STAGE_COUNT; i++)
        fprintf(out, "  %-10s %10.4f %10.4f %10.4f\n", STAGE_NAMES[i], s->stage[i].min,
                s->stage[i].mean, s->stage[i].max);
    fprintf(out, "  %-10s %10.4f %10.4f %10.4f\n", "cpu", s->cpu_seconds.min, s->cpu_seconds.mean,
            s->cpu_seconds.max);
    double render = s->stage[STAGE_RENDER].max;
    fprintf(out, "  samples %llu (%.1f M/s over the slowest rank's render time)\n",
            (unsigned long long)s->samples, render > 0 ? s->samples / render / 1e6 : 0.0);
    fprintf(out, "  first frame %.3f s after start\n", s->first_frame);
    fprintf(out,
            "  bytes sent: composite %llu (max/rank %llu, bound %llu: %s; %s), gather %llu "
            "(max/rank %llu)\n",
            (unsigned long long)s->composite_total, (unsigned long long)s->composite_max,
            (unsigned long long)s->composite_bound_max,
            s->composite_bound ? s->composite_bound : "none",
            s->composite_in_place ? "read in place" : "messages",
            (unsigned long long)s->gather_total, (unsigned long long)s->gather_max);
    fprintf(out, "  held per rank: voxels %llu..%llu, bytes %llu..%llu; load imbalance %.3f\n",
            (unsigned long long)s->voxels_min, (unsigned long long)s->voxels_max,
            (unsigned long long)s->volume_bytes_min, (unsigned long long)s->volume_bytes_max,
            s->load_imbalance);
    fprintf(out, "  memory per rank: model peak %.1f..%.1f MiB, measured peak RSS %.1f..%.1f MiB\n",
            s->memory_min[MEMORY_PARTS] / 1048576.0, s->memory_max[MEMORY_PARTS] / 1048576.0,
            s->peak_rss_min / 1048576.0, s->peak_rss_max / 1048576.0);
    fprintf(out, "  volume bytes read per rank: %llu..%llu (total %llu)\n",
            (unsigned long long)s->bytes_read_min, (unsigned long long)s->bytes_read_max,
            (unsigned long long)s->bytes_read_total);
    if (s->rank_cores) {
        enum { SHOWN = 8 }; /* ranks listed; more are in the JSON */
        fprintf(out, "  cores per rank (PoCL threads %llu..%llu):",
                (unsigned long long)s->pocl_threads_min, (unsigned long long)s->pocl_threads_max);
        for (int r = 0; r < s->ranks && r < SHOWN; r++)
            fprintf(out, " %d: %s%s", r, s->rank_cores + r * NODE_CORES_TEXT,
                    r + 1 < s->ranks && r + 1 < SHOWN ? ";" : "");
        fprintf(out, "%s\n", s->ranks > SHOWN ? " ..." : "");
    }
    const stats_series *t = s->series;
    if (t) {
        fprintf(out,
                "  series: %d steps, %d frame(s) each, prefetch %s: %.3f steps/s, %.1f %% of "
                "the load hidden\n",
                t->steps, t->frames_per_step, t->prefetch, t->steps_per_second, t->hidden_percent);
        for (int m = 0; m < SERIES_METRICS; m++)
            fprintf(out, "  %-10s %10.4f %10.4f %10.4f (series, summed over steps)\n",
                    SERIES_NAMES[m], t->total[m].min, t->total[m].mean, t->total[m].max);
    }
}
