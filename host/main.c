/* ivr: the driver. Parses the options, agrees on errors across ranks, and
 * runs the pipeline of DESIGN.md: load once, then per frame render,
 * composite, convert, gather, rearrange and write. */
#include <mpi.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "camera.h"
#include "device.h"
#include "image.h"
#include "options.h"
#include "render.h"
#include "stats.h"
#include "tf.h"
#include "volume.h"

#define IVR_VERSION "0.1.0"

typedef struct {
    ivr_options opt;
    ivr_volume_info info;
    int rank, ranks;
    void *voxels;
    render_brick brick;
    double world_lo[3], world_hi[3];
    double value_lo, value_hi; /* data range the presets stretch over */
    ivr_device dev;
    int dev_open;
    render_context *render;
    tf_table table;
    stats_rank stats;
    float *rgba;
    uint8_t *rgb;
} ivr_run;

/* Every rank reports whether it failed; all fail together so nobody waits
 * on a peer that has given up. Rank 0 prints the first message. */
static int ivr_agree(ivr_run *run, int failed, const ivr_err *err) {
    int any = 0, first = failed ? run->rank : run->ranks;
    MPI_Allreduce(&failed, &any, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
    if (!any)
        return 0;
    int who = 0;
    MPI_Allreduce(&first, &who, 1, MPI_INT, MPI_MIN, MPI_COMM_WORLD);
    char msg[IVR_ERR_LEN];
    if (run->rank == who)
        memcpy(msg, err->msg, sizeof msg);
    MPI_Bcast(msg, sizeof msg, MPI_CHAR, who, MPI_COMM_WORLD);
    if (run->rank == 0)
        fprintf(stderr, "ivr: %s\n", msg);
    return -1;
}

static double min3(const double v[3]) {
    double m = v[0] < v[1] ? v[0] : v[1];
    return m < v[2] ? m : v[2];
}

static int same_file(const char *a, const char *b) {
    struct stat sa, sb;
    return stat(a, &sa) == 0 && stat(b, &sb) == 0 && sa.st_dev == sb.st_dev &&
           sa.st_ino == sb.st_ino;
}

static int ivr_check_output(ivr_run *run, ivr_err *err) {
    const char *out = run->opt.output;
    if (same_file(out, run->opt.volume) || same_file(out, run->info.data_path))
        return ivr_fail(err, "%s: the output would overwrite the input", out);
    if (run->opt.stats && image_check_writable(run->opt.stats, err))
        return -1;
    return image_check_writable(out, err);
}

static void ivr_value_range(ivr_run *run, size_t voxels) {
    if (run->brick.type == IVR_U8) {
        run->value_lo = 0, run->value_hi = 255;
        return;
    }
    double lo = 1e300, hi = -1e300;
    for (size_t i = 0; i < voxels; i++) {
        double v = run->brick.type == IVR_U16 ? ((uint16_t *)run->voxels)[i]
                                              : ((float *)run->voxels)[i];
        lo = v < lo ? v : lo;
        hi = v > hi ? v : hi;
    }
    run->value_lo = lo;
    run->value_hi = hi > lo ? hi : lo + 1;
}

/* One rank holds the whole volume; every voxel is its own brick. */
static int ivr_load(ivr_run *run, ivr_err *err) {
    ivr_volume_info *info = &run->info;
    ivr_box3i box = {{0, 0, 0}, {info->dims[0], info->dims[1], info->dims[2]}};
    size_t voxels = box_voxels(&box);
    ivr_voxel_type mem = voxel_memory_type(info->type);
    run->voxels = malloc(voxels * voxel_type_size(mem));
    if (!run->voxels)
        return ivr_fail(err, "%s: out of memory for %zu voxels", run->opt.volume, voxels);
    if (volume_read_box(info, &box, run->voxels, err))
        return -1;
    render_brick *b = &run->brick;
    for (int a = 0; a < 3; a++) {
        b->dims[a] = info->dims[a];
        b->origin[a] = info->origin[a];
        b->spacing[a] = info->spacing[a];
        run->world_lo[a] = b->box_lo[a] = info->origin[a];
        run->world_hi[a] = b->box_hi[a] = info->origin[a] + (info->dims[a] - 1) * info->spacing[a];
    }
    b->type = mem;
    b->data = run->voxels;
    run->stats.voxels = voxels;
    run->stats.volume_bytes = voxels * voxel_type_size(mem);
    ivr_value_range(run, voxels);
    return 0;
}

/* The table covers the transfer function's control points (it is constant
 * outside them, as the clamped lookup is); 256 entries for 8-bit data. */
static int ivr_prepare_tf(ivr_run *run, double step, ivr_err *err) {
    tf_function *tf = malloc(sizeof *tf);
    if (!tf)
        return ivr_fail(err, "out of memory");
    const char *spec = run->opt.tf ? run->opt.tf : "grey";
    int rc = tf_load(spec, run->value_lo, run->value_hi, tf, err);
    if (rc == 0) {
        double lo = tf->points[0].value, hi = tf->points[tf->count - 1].value;
        int entries = 4096;
        if (run->brick.type == IVR_U8)
            lo = 0, hi = 255, entries = 256;
        if (!(hi > lo))
            hi = lo + 1;
        double unit = run->opt.opacity_unit > 0 ? run->opt.opacity_unit : min3(run->info.spacing);
        rc = tf_table_build(tf, lo, hi, entries, step, unit, &run->table, err);
    }
    free(tf);
    return rc;
}

static int ivr_setup(ivr_run *run, ivr_err *err) {
    double t0 = stats_now();
    if (volume_read_header(run->opt.volume, &run->info, err) || ivr_check_output(run, err) ||
        ivr_load(run, err))
        return -1;
    run->stats.seconds[STAGE_LOAD] = stats_now() - t0;
    double step = run->opt.step * min3(run->info.spacing);
    if (ivr_prepare_tf(run, step, err))
        return -1;
    if (device_open(run->opt.device, 0, &run->dev, err))
        return -1;
    run->dev_open = 1;
    render_times times = {0};
    if (render_create(&run->dev, &run->brick, &run->render, &times, err) ||
        render_set_tf(run->render, &run->table, &times, err))
        return -1;
    run->stats.seconds[STAGE_UPLOAD] = times.upload;
    size_t pixels = (size_t)run->opt.width * run->opt.height;
    run->rgba = malloc(pixels * 16);
    run->rgb = malloc(pixels * 3);
    if (!run->rgba || !run->rgb)
        return ivr_fail(err, "out of memory for a %dx%d image", run->opt.width, run->opt.height);
    return 0;
}

/* NAME.png, or NAME_0007.png for frame 7 of an orbit. */
static void ivr_frame_path(const char *output, int frame, int frames, char *path, size_t size) {
    if (frames == 1) {
        snprintf(path, size, "%s", output);
        return;
    }
    const char *dot = strrchr(output, '.');
    const char *slash = strrchr(output, '/');
    int stem = dot && (!slash || dot > slash) ? (int)(dot - output) : (int)strlen(output);
    snprintf(path, size, "%.*s_%04d%s", stem, output, frame, dot && stem < (int)strlen(output) ? dot : ".png");
}

static int ivr_render_frames(ivr_run *run, ivr_err *err) {
    const ivr_options *o = &run->opt;
    ivr_camera cam;
    if (camera_setup(&o->camera, run->world_lo, run->world_hi, o->width, o->height, &cam, err))
        return -1;
    double center[3];
    for (int a = 0; a < 3; a++)
        center[a] = 0.5 * (run->world_lo[a] + run->world_hi[a]);
    render_settings settings = {o->step * min3(run->info.spacing), o->ert, o->shade, o->ambient,
                                o->diffuse, o->specular, o->specular_power, o->skip_empty};
    render_pixels pixels = {1, 1, 0, 0, o->width, o->height, 0, 0, o->width, o->height};
    for (int f = 0; f < o->frames; f++) {
        double t0 = stats_now();
        if (f > 0)
            camera_orbit(&cam, center, o->orbit / o->frames);
        render_times times = {0};
        if (render_frame(run->render, &cam, &pixels, &settings, run->rgba, &times, err))
            return -1;
        run->stats.seconds[STAGE_RENDER] += times.render;
        run->stats.seconds[STAGE_READBACK] += times.readback;
        run->stats.samples += times.samples;
        double t1 = stats_now();
        image_to_rgb8(run->rgba, (size_t)o->width * o->height, o->bg, run->rgb);
        double t2 = stats_now();
        char path[4096];
        ivr_frame_path(o->output, f, o->frames, path, sizeof path);
        if (image_write_png(path, run->rgb, o->width, o->height, err))
            return -1;
        double t3 = stats_now();
        run->stats.seconds[STAGE_CONVERT] += t2 - t1;
        run->stats.seconds[STAGE_WRITE] += t3 - t2;
        if (o->frames > 1)
            printf("frame %d/%d: %.3f s, %.2f frames/s\n", f + 1, o->frames, t3 - t0,
                   1.0 / (t3 - t0));
    }
    return 0;
}

static int ivr_report(ivr_run *run, ivr_err *err) {
    stats_summary s = {0};
    if (stats_reduce(MPI_COMM_WORLD, &run->stats, &s, err))
        return -1;
    s.ranks = run->ranks, s.interleave = run->opt.interleave;
    s.groups = run->ranks, s.members = 1, s.frames = run->opt.frames;
    s.width = run->opt.width, s.height = run->opt.height;
    memcpy(s.dims, run->info.dims, sizeof s.dims);
    s.type = voxel_type_name(run->info.type);
    s.device = run->dev.name;
    if (run->rank != 0)
        return 0;
    if (run->opt.verbose)
        stats_print_table(stdout, &s);
    return run->opt.stats ? stats_write_json(run->opt.stats, &s, err) : 0;
}

static void ivr_cleanup(ivr_run *run) {
    render_destroy(run->render);
    if (run->dev_open)
        device_close(&run->dev);
    tf_table_free(&run->table);
    free(run->voxels);
    free(run->rgba);
    free(run->rgb);
}

/* Flags that print and stop; returns 1 when one was handled. */
static int ivr_informational(ivr_run *run, ivr_err *err, int *failed) {
    if (run->opt.help) {
        if (run->rank == 0)
            options_usage(stdout);
        return 1;
    }
    if (run->opt.version) {
        if (run->rank == 0)
            printf("ivr %s\n", IVR_VERSION);
        return 1;
    }
    if (run->opt.list_devices) {
        if (run->rank == 0)
            *failed = device_list(stdout, err) != 0;
        return 1;
    }
    return 0;
}

int main(int argc, char **argv) {
    MPI_Init(&argc, &argv);
    ivr_run *run = calloc(1, sizeof *run);
    ivr_err err = {{0}};
    MPI_Comm_rank(MPI_COMM_WORLD, &run->rank);
    MPI_Comm_size(MPI_COMM_WORLD, &run->ranks);
    int failed = options_parse(argc, argv, &run->opt, &err) != 0;
    int status = ivr_agree(run, failed, &err);
    double start = stats_now();
    if (status == 0 && !ivr_informational(run, &err, &failed)) {
        if (run->ranks > 1)
            failed = ivr_fail(&err, "parallel rendering is not built yet: run with -np 1") != 0;
        status = ivr_agree(run, failed, &err);
        if (status == 0)
            status = ivr_agree(run, ivr_setup(run, &err) != 0, &err);
        if (status == 0)
            status = ivr_agree(run, ivr_render_frames(run, &err) != 0, &err);
        run->stats.seconds[STAGE_TOTAL] = stats_now() - start;
        run->stats.cpu_seconds = stats_cpu_seconds();
        if (status == 0)
            status = ivr_agree(run, ivr_report(run, &err) != 0, &err);
    } else if (status == 0) {
        status = ivr_agree(run, failed, &err);
    }
    ivr_cleanup(run);
    free(run);
    MPI_Finalize();
    return status == 0 ? 0 : 1;
}
