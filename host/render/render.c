#include "render/render.h"

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <pthread.h>
#include <time.h>

#include "../../kernels/params.h"
#include "base/clock.h"
#include "render/gradient.h"
#include "render/preintegrate.h"
#include "base/hugepage.h"

struct render_context {
    ivr_device *dev;
    cl_program program;
    cl_kernel kernel;   /* the ray caster */
    cl_kernel slices;   /* the slice renderer */
    int packet;         /* kernel is raycast (a tile of rays per work item), else raycast_scalar */
    int lanes, tile_w;  /* rays per packet and tile width in pixels (tile_w x lanes/tile_w) */
    int in_place;       /* the volume buffer uses the caller's voxels (CPU devices) */
    render_brick brick; /* geometry only; data belongs to the caller */
    cl_mem volume, table, occupancy, image, samples;
    cl_mem gradients;      /* packed gradients (host/render/gradient.h), or a placeholder word */
    size_t gradient_bytes; /* of the packed gradients; 0 for the placeholder */
    int have_gradients;    /* 0 not tried for this volume, 1 built, -1 refused */
    int gradient_refused;  /* gradient_refusal: why not, once tried */
    int use_gradients;     /* this frame reads them (kernels/params.h: gradients) */
    uint32_t *gradient_host;
    int occ_dims[3], blocks;
    float *block_min, *block_max; /* value range of each block's voxels */
    unsigned char *occ_host;
    int table_entries;
    float table_lo, table_scale;
    tf_table tf;         /* the render table, kept to rebuild the device's copy */
    int classification;  /* what the device's copy holds: RENDER_POST or RENDER_PREINTEGRATED */
    int pre_entries;     /* nodes a side of the pre-integration table; 0 without one */
    float pre_scale;     /* its nodes per unit of value */
    size_t table_bytes;  /* of the device's copy */
    int occ_margin;      /* render table entries the classification widens a block by */
    size_t image_pixels; /* capacity of image/samples */
    uint32_t *samples_host;
    uint64_t device_bytes;
};

static const char *render_voxel_cl_type(ivr_voxel_type type) {
    return type == IVR_U8 ? "uchar" : type == IVR_U16 ? "ushort" : "float";
}

/* Voxels row (y, z) of the brick as float. */
static void render_row(const render_brick *b, int y, int z, float *out) {
    size_t first = ((size_t)z * b->dims[1] + y) * b->dims[0];
    int n = b->dims[0];
    if (b->type == IVR_U8) {
        const uint8_t *v = (const uint8_t *)b->data + first;
        for (int x = 0; x < n; x++)
            out[x] = v[x];
    } else if (b->type == IVR_U16) {
        const uint16_t *v = (const uint16_t *)b->data + first;
        for (int x = 0; x < n; x++)
            out[x] = v[x];
    } else {
        memcpy(out, (const float *)b->data + first, sizeof(float) * (size_t)n);
    }
}

/* Plain comparisons compile to min/max instructions (fminf's NaN rules
 * keep the compiler from using them) and, as fminf did, ignore a NaN voxel
 * (always the second operand here). */
static inline float render_min(float a, float b) {
    return b < a ? b : a;
}
static inline float render_max(float a, float b) {
    return b > a ? b : a;
}

/* The host threads this rank may use: its PoCL share (the driver sets
 * POCL_MAX_PTHREAD_COUNT from the node's cores and ranks), else 1. */
static int render_threads(void) {
    const char *text = getenv("POCL_MAX_PTHREAD_COUNT");
    int n = text ? atoi(text) : 1;
    return n > 0 ? n : 1;
}

/* Block bk along an axis of n voxels covers voxels bk*B .. bk*B + B (its far
 * face included, since trilinear interpolation reads it), clipped. */
static int render_block_last(int bk, int n) {
    int last = (bk + 1) * RENDER_BLOCK;
    return last < n ? last : n - 1;
}

void render_block_grid(const int dims[3], int occ_dims[3]) {
    for (int a = 0; a < 3; a++)
        occ_dims[a] = dims[a] > 1 ? (dims[a] - 2) / RENDER_BLOCK + 1 : 1;
}

size_t render_block_count(const int dims[3]) {
    int occ[3];
    render_block_grid(dims, occ);
    return (size_t)occ[0] * occ[1] * occ[2];
}

/* One thread's share of the block ranges: the block planes bz0 .. bz1 - 1. */
typedef struct {
    const render_brick *b;
    int occ[3], bz0, bz1;
    float *block_min, *block_max;
    int failed;
} render_ranges_job;

/* Min and max of the voxels each block's cells touch, separably: per row the
 * x-runs of each block, then per plane the rows of each block, then the
 * planes of each block. A face plane shared by two block planes is folded
 * into both. */
static void *render_ranges_run(void *arg) {
    render_ranges_job *j = arg;
    const int *n = j->b->dims, *od = j->occ;
    size_t plane_blocks = (size_t)od[0] * od[1];
    float *row = malloc(sizeof(float) * (size_t)n[0]);
    float *rmin = malloc(sizeof(float) * (size_t)n[1] * od[0]); /* per row and x-block */
    float *rmax = malloc(sizeof(float) * (size_t)n[1] * od[0]);
    float *pmin = malloc(sizeof(float) * plane_blocks); /* per (x, y)-block of one plane */
    float *pmax = malloc(sizeof(float) * plane_blocks);
    j->failed = !(row && rmin && rmax && pmin && pmax);
    for (size_t i = (size_t)j->bz0 * plane_blocks; i < (size_t)j->bz1 * plane_blocks; i++)
        j->block_min[i] = FLT_MAX, j->block_max[i] = -FLT_MAX;
    int z_end = j->bz1 > j->bz0 ? render_block_last(j->bz1 - 1, n[2]) : -1;
    for (int z = j->bz0 * RENDER_BLOCK; !j->failed && z <= z_end; z++) {
        for (int y = 0; y < n[1]; y++) {
            render_row(j->b, y, z, row);
            for (int bx = 0; bx < od[0]; bx++) {
                float lo = FLT_MAX, hi = -FLT_MAX;
                for (int x = bx * RENDER_BLOCK; x <= render_block_last(bx, n[0]); x++)
                    lo = render_min(lo, row[x]), hi = render_max(hi, row[x]);
                rmin[(size_t)y * od[0] + bx] = lo, rmax[(size_t)y * od[0] + bx] = hi;
            }
        }
        for (int by = 0; by < od[1]; by++)
            for (int bx = 0; bx < od[0]; bx++) {
                float lo = FLT_MAX, hi = -FLT_MAX;
                for (int y = by * RENDER_BLOCK; y <= render_block_last(by, n[1]); y++)
                    lo = render_min(lo, rmin[(size_t)y * od[0] + bx]),
                    hi = render_max(hi, rmax[(size_t)y * od[0] + bx]);
                pmin[(size_t)by * od[0] + bx] = lo, pmax[(size_t)by * od[0] + bx] = hi;
            }
        /* Plane z belongs to block plane z / B, and to the one below on a face. */
        int bz1 = z / RENDER_BLOCK < od[2] ? z / RENDER_BLOCK : od[2] - 1;
        int bz0 = z > 0 && z % RENDER_BLOCK == 0 ? z / RENDER_BLOCK - 1 : bz1;
        for (int bz = bz0 > j->bz0 ? bz0 : j->bz0; bz <= bz1 && bz < j->bz1; bz++) {
            float *bmin = j->block_min + (size_t)bz * plane_blocks;
            float *bmax = j->block_max + (size_t)bz * plane_blocks;
            for (size_t i = 0; i < plane_blocks; i++)
                bmin[i] = render_min(bmin[i], pmin[i]), bmax[i] = render_max(bmax[i], pmax[i]);
        }
    }
    free(row), free(rmin), free(rmax), free(pmin), free(pmax);
    return NULL;
}

/* The threads the block-range scan runs on: 1 .. 64, no more than block planes. */
static int render_scan_threads(int threads, const int occ[3]) {
    return threads < 1 ? 1 : threads > occ[2] ? occ[2] : threads > 64 ? 64 : threads;
}

int render_block_ranges(const render_brick *b, int threads, float *block_min, float *block_max) {
    int occ[3];
    render_block_grid(b->dims, occ);
    threads = render_scan_threads(threads, occ);
    render_ranges_job jobs[64];
    pthread_t ids[64];
    int started[64] = {0};
    for (int t = 0; t < threads; t++) {
        jobs[t] = (render_ranges_job){b,
                                      {occ[0], occ[1], occ[2]},
                                      occ[2] * t / threads,
                                      occ[2] * (t + 1) / threads,
                                      block_min,
                                      block_max,
                                      0};
        started[t] = t > 0 && pthread_create(&ids[t], NULL, render_ranges_run, &jobs[t]) == 0;
    }
    /* This thread takes job 0, and any job whose thread did not start. */
    for (int t = 0; t < threads; t++)
        if (!started[t])
            render_ranges_run(&jobs[t]);
    int failed = 0;
    for (int t = 0; t < threads; t++) {
        if (started[t])
            pthread_join(ids[t], NULL);
        failed |= jobs[t].failed;
    }
    return failed ? -1 : 0;
}

/* render_classify with `margin` entries either side of a block's values. */
static void render_classify_margin(const float *block_min, const float *block_max, int blocks,
                                   const tf_table *table, int margin, unsigned char *occupancy) {
    /* visible[e] counts the entries below e with non-zero opacity, so that a
     * value range is tested in constant time. */
    int n = table->entries;
    int *visible = malloc(sizeof(int) * (size_t)(n + 1));
    visible[0] = 0;
    for (int e = 0; e < n; e++)
        visible[e + 1] = visible[e] + (table->rgba[4 * e + 3] > 0.0f);
    double scale = (n - 1) / (double)(table->hi - table->lo);
    for (int i = 0; i < blocks; i++) {
        double x0 = floor((block_min[i] - table->lo) * scale) - margin;
        double x1 = ceil((block_max[i] - table->lo) * scale) + margin;
        int e0 = (int)fmax(0, fmin(n - 1, x0)), e1 = (int)fmax(0, fmin(n - 1, x1));
        occupancy[i] = visible[e1 + 1] - visible[e0] > 0;
    }
    free(visible);
}

void render_classify(const float *block_min, const float *block_max, int blocks,
                     const tf_table *table, unsigned char *occupancy) {
    /* One entry of margin either side covers the kernel's float rounding. */
    render_classify_margin(block_min, block_max, blocks, table, 1, occupancy);
}

/* Rays per packet: two vector registers of floats (CL_DEVICE_NATIVE_VECTOR_
 * WIDTH_FLOAT is 8 with AVX2, 16 with AVX-512), 4 to 16. Two independent
 * halves hide the gathers' latency: on AVX2 (AMD EPYC, Zen 3) 16 lanes beat
 * 8 by ~15% in spite of the spilled registers (docs/design.md: Performance).
 * IVR_PACKET_LANES=4|8|16 overrides it, for comparisons. */
static int render_packet_lanes(const ivr_device *dev) {
    const char *env = getenv("IVR_PACKET_LANES");
    int n = env && *env ? atoi(env) : 2 * (int)dev->float_width;
    return n >= 16 ? 16 : n >= 8 ? 8 : 4;
}

/* Tile width in pixels: the squarest tile of `lanes` pixels, 4 wide from 8
 * lanes on (4x2, 4x4), 2x2 for 4. IVR_PACKET_TILE_W overrides it when it
 * divides the lanes. */
static int render_tile_width(int lanes) {
    const char *env = getenv("IVR_PACKET_TILE_W");
    int w = env && *env ? atoi(env) : 0;
    if (w > 0 && lanes % w == 0)
        return w;
    return lanes >= 8 ? 4 : 2;
}

static int render_build(render_context *ctx, ivr_err *err) {
    ctx->lanes = render_packet_lanes(ctx->dev);
    ctx->tile_w = render_tile_width(ctx->lanes);
    char options[160];
    const char *gather = getenv("IVR_HW_GATHER");
    snprintf(options, sizeof options, "-DVOXEL=%s -DIVR_PACKET_LANES=%d -DRAYCAST_TILE_W=%d%s",
             render_voxel_cl_type(ctx->brick.type), ctx->lanes, ctx->tile_w,
             gather && !strcmp(gather, "0") ? " -DIVR_NO_HW_GATHER" : "");
    /* lanes.cl twice: one-lane helpers for the scalar code, then the packet's. */
    const char *sources[] = {"params.h",
                             "#define LANES 1\n",
                             "lanes.cl",
                             "common.cl",
                             "#undef LANES\n#define LANES IVR_PACKET_LANES\n",
                             "lanes.cl",
                             "raycast.cl",
                             "slices.cl"};
    char cache[4096];
    int cached = ctx->dev->build_report ? device_kernel_cache(ctx->dev, cache, sizeof cache) : -1;
    if (device_build(ctx->dev, sources, (int)(sizeof sources / sizeof sources[0]), options,
                     &ctx->program, err))
        return -1;
    /* A new cache entry means this build compiled from source, which PoCL
     * finishes at the first render (seconds, once per voxel type and kernel
     * version); say so, since that render is slow. A note on standard
     * output, not an error: another process filling the same cache at the
     * same time can make it appear when the cache was warm. */
    if (cached >= 0 && device_kernel_cache(ctx->dev, cache, sizeof cache) > cached) {
        printf("note: building the OpenCL kernels for %s (kernel cache was cold; cached in %s)\n",
               voxel_type_name(ctx->brick.type), cache);
        fflush(stdout);
    }
    /* raycast marches a packet of rays per work item in vector types, ~10x
     * faster on CPU OpenCL, which does not vectorise a per-pixel loop;
     * raycast_scalar, one ray per work item, gives the same image and suits
     * GPUs. IVR_SCALAR_KERNEL=1 (or 0) forces the choice, for comparisons. */
    const char *scalar = getenv("IVR_SCALAR_KERNEL");
    if (scalar && *scalar)
        ctx->packet = strcmp(scalar, "0") == 0;
    else
        ctx->packet = (ctx->dev->type & CL_DEVICE_TYPE_CPU) != 0;
    const char *name = ctx->packet ? "raycast" : "raycast_scalar";
    cl_int st;
    ctx->kernel = clCreateKernel(ctx->program, name, &st);
    char what[64];
    snprintf(what, sizeof what, "clCreateKernel(%s)", name);
    if (device_check(st, what, err))
        return -1;
    /* The slice renderer has the same pair: slices (tiles) and slices_scalar. */
    name = ctx->packet ? "slices" : "slices_scalar";
    ctx->slices = clCreateKernel(ctx->program, name, &st);
    snprintf(what, sizeof what, "clCreateKernel(%s)", name);
    return device_check(st, what, err);
}

static cl_mem render_buffer(render_context *ctx, cl_mem_flags flags, size_t bytes, void *host,
                            const char *what, ivr_err *err) {
    cl_int st;
    cl_mem m = clCreateBuffer(ctx->dev->context, flags, bytes ? bytes : 1, host, &st);
    if (device_check(st, what, err))
        return NULL;
    ctx->device_bytes += bytes;
    return m;
}

int render_create(ivr_device *dev, const render_brick *brick, render_context **out,
                  render_times *times, ivr_err *err) {
    render_context *ctx = calloc(1, sizeof *ctx);
    if (!ctx)
        return ivr_fail(err, "render: out of memory");
    ctx->dev = dev;
    ctx->brick = *brick;
    double t = ivr_now();
    if (render_build(ctx, err))
        goto fail;
    render_block_grid(brick->dims, ctx->occ_dims);
    ctx->blocks = ctx->occ_dims[0] * ctx->occ_dims[1] * ctx->occ_dims[2];
    ctx->block_min = malloc(sizeof(float) * (size_t)ctx->blocks);
    ctx->block_max = malloc(sizeof(float) * (size_t)ctx->blocks);
    ctx->occ_host = malloc((size_t)ctx->blocks);
    if (!ctx->block_min || !ctx->block_max || !ctx->occ_host) {
        ivr_fail(err, "render: out of memory for the empty-space grid");
        goto fail;
    }
    if (render_block_ranges(brick, render_threads(), ctx->block_min, ctx->block_max)) {
        ivr_fail(err, "render: out of memory for the empty-space grid");
        goto fail;
    }
    size_t voxels = (size_t)brick->dims[0] * brick->dims[1] * brick->dims[2];
    /* A CPU device reads the host's bytes in place: no second copy of the
     * volume (memory per rank stays at S/N) and no upload time. */
    ctx->in_place = (dev->type & CL_DEVICE_TYPE_CPU) != 0;
    ctx->volume = render_buffer(
        ctx, CL_MEM_READ_ONLY | (ctx->in_place ? CL_MEM_USE_HOST_PTR : CL_MEM_COPY_HOST_PTR),
        voxels * voxel_type_size(brick->type), (void *)brick->data, "clCreateBuffer(volume)", err);
    if (!ctx->volume)
        goto fail;
    ctx->occupancy = render_buffer(ctx, CL_MEM_READ_ONLY, (size_t)ctx->blocks, NULL,
                                   "clCreateBuffer(occupancy)", err);
    if (!ctx->occupancy)
        goto fail;
    /* The packed gradients are built at the first shaded frame. */
    ctx->gradients =
        render_buffer(ctx, CL_MEM_READ_ONLY, 4, NULL, "clCreateBuffer(gradients)", err);
    if (!ctx->gradients)
        goto fail;
    if (times)
        times->upload += ivr_now() - t;
    *out = ctx;
    return 0;
fail:
    render_destroy(ctx);
    return -1;
}

/* Classifies the blocks against table and uploads the occupancy. */
static int render_occupancy(render_context *ctx, const tf_table *table, ivr_err *err) {
    render_classify_margin(ctx->block_min, ctx->block_max, ctx->blocks, table,
                           ctx->occ_margin > 0 ? ctx->occ_margin : 1, ctx->occ_host);
    return device_check(clEnqueueWriteBuffer(ctx->dev->queue, ctx->occupancy, CL_TRUE, 0,
                                             (size_t)ctx->blocks, ctx->occ_host, 0, NULL, NULL),
                        "clEnqueueWriteBuffer(occupancy)", err);
}

/* Releases the packed gradients (a new volume needs its own), leaving the
 * placeholder word the kernels' argument needs. */
static void render_drop_gradients(render_context *ctx) {
    ctx->have_gradients = 0;
    if (!ctx->gradient_bytes)
        return;
    cl_int st;
    cl_mem word = clCreateBuffer(ctx->dev->context, CL_MEM_READ_ONLY, 4, NULL, &st);
    if (st != CL_SUCCESS)
        return; /* keeps the old buffer as the placeholder, unread */
    clReleaseMemObject(ctx->gradients);
    ctx->gradients = word;
    ctx->device_bytes -= ctx->gradient_bytes;
    ctx->gradient_bytes = 0;
    free(ctx->gradient_host);
    ctx->gradient_host = NULL;
}

int render_set_volume(render_context *ctx, const render_brick *brick, const float *block_min,
                      const float *block_max, const tf_table *table, render_times *times,
                      ivr_err *err) {
    const render_brick *was = &ctx->brick;
    if (memcmp(brick->dims, was->dims, sizeof was->dims) || brick->type != was->type)
        return ivr_fail(err, "render: a new volume must have the brick's dims and type");
    double t = ivr_now();
    if (block_min && block_max) {
        memcpy(ctx->block_min, block_min, sizeof(float) * (size_t)ctx->blocks);
        memcpy(ctx->block_max, block_max, sizeof(float) * (size_t)ctx->blocks);
    } else if (render_block_ranges(brick, render_threads(), ctx->block_min, ctx->block_max)) {
        return ivr_fail(err, "render: out of memory for the empty-space grid");
    }
    size_t bytes =
        (size_t)brick->dims[0] * brick->dims[1] * brick->dims[2] * voxel_type_size(brick->type);
    cl_mem volume = render_buffer(
        ctx, CL_MEM_READ_ONLY | (ctx->in_place ? CL_MEM_USE_HOST_PTR : CL_MEM_COPY_HOST_PTR), bytes,
        (void *)brick->data, "clCreateBuffer(volume)", err);
    if (!volume)
        return -1;
    clReleaseMemObject(ctx->volume);
    ctx->device_bytes -= bytes;
    ctx->volume = volume;
    ctx->brick.data = brick->data;
    render_drop_gradients(ctx); /* rebuilt from the new voxels when shaded */
    if (render_occupancy(ctx, table, err))
        return -1;
    if (times)
        times->upload += ivr_now() - t;
    return 0;
}

size_t render_brick_bytes(const int dims[3]) {
    int occ[3];
    render_block_grid(dims, occ);
    size_t blocks = (size_t)occ[0] * occ[1] * occ[2], fl = sizeof(float);
    size_t per_thread = fl * ((size_t)dims[0] + 2 * (size_t)dims[1] * occ[0] +
                              2 * (size_t)occ[0] * occ[1]); /* render_ranges_run */
    size_t scan = per_thread * (size_t)render_scan_threads(render_threads(), occ);
    size_t grid = blocks * (2 * fl + 1) + blocks; /* min, max, occupancy; its device copy */
    return grid + scan;
}

size_t render_table_bytes(int entries) {
    /* the device copy and its staging, 8 floats an entry each; render_classify's counts;
     * the context's copy of the table (render_set_tf), 4 floats an entry */
    return (size_t)entries * 8 * sizeof(float) * 2 + ((size_t)entries + 1) * sizeof(int) +
           (size_t)entries * 4 * sizeof(float);
}

size_t render_preint_bytes(int entries) {
    size_t nodes = (size_t)preint_side(entries) * preint_side(entries);
    return nodes * 8 * sizeof(float) * 2 + preint_bytes(preint_side(entries)) +
           (size_t)entries * 5 * sizeof(double) + (size_t)preint_side(entries) * 4 * sizeof(double);
}

size_t render_frame_bytes(size_t pixels) {
    return pixels * (16 + 4 + 4); /* device image, sample counts and their host copy */
}

size_t render_held_frame_bytes(const render_context *ctx) {
    return ctx ? render_frame_bytes(ctx->image_pixels) : 0;
}

int render_uses_host_voxels(const render_context *ctx) {
    return ctx->in_place;
}

void render_destroy(render_context *ctx) {
    if (!ctx)
        return;
    cl_mem mems[] = {ctx->volume, ctx->table,   ctx->occupancy,
                     ctx->image,  ctx->samples, ctx->gradients};
    for (size_t i = 0; i < sizeof mems / sizeof mems[0]; i++)
        if (mems[i])
            clReleaseMemObject(mems[i]);
    if (ctx->kernel)
        clReleaseKernel(ctx->kernel);
    if (ctx->slices)
        clReleaseKernel(ctx->slices);
    if (ctx->program)
        clReleaseProgram(ctx->program);
    free(ctx->block_min);
    free(ctx->block_max);
    free(ctx->occ_host);
    free(ctx->samples_host);
    free(ctx->gradient_host);
    tf_table_free(&ctx->tf);
    free(ctx);
}

/* The table as the kernels read it (kernels/lanes.cl: tf_alpha): per entry
 * e, the pairs (a, r, g, b of e and e+1), 8 floats; the last entry repeats
 * itself. NULL when out of memory. */
static float *render_tf_pairs(const tf_table *table) {
    int n = table->entries;
    float *pairs = malloc(sizeof(float) * 8 * (size_t)n);
    static const int channel[4] = {3, 0, 1, 2}; /* a first */
    for (int e = 0; pairs && e < n; e++) {
        const float *here = table->rgba + 4 * (size_t)e;
        const float *next = e + 1 < n ? here + 4 : here;
        for (int c = 0; c < 4; c++) {
            pairs[8 * (size_t)e + 2 * c] = here[channel[c]];
            pairs[8 * (size_t)e + 2 * c + 1] = next[channel[c]];
        }
    }
    return pairs;
}

/* Whether the opacity of node (i, j) or (i, j + 1) of the table is not 0
 * (the last node's j + 1 is itself, as in the pairs). */
static int render_pre_opaque(const preint_table *pre, int i, int j) {
    int jn = j + 1 < pre->side ? j + 1 : j;
    return pre->rgba[4 * ((size_t)i * pre->side + j) + 3] != 0.0f ||
           pre->rgba[4 * ((size_t)i * pre->side + jn) + 3] != 0.0f;
}

/* Sets the sign bit of node (i, j)'s first opacity in the pairs `out` where
 * row i - 1 or i + 1 is not transparent at j or j + 1, so that the kernels
 * read a second row only where the bilinear opacity may not be 0
 * (kernels/lanes.cl: pre_alpha). Opacities are >= 0, so the bit is free. */
static void render_pre_flag_rows(const preint_table *pre, float *out) {
    int side = pre->side;
    for (int i = 0; i < side; i++)
        for (int j = 0; j < side; j++) {
            int near = (i > 0 && render_pre_opaque(pre, i - 1, j)) ||
                       (i + 1 < side && render_pre_opaque(pre, i + 1, j));
            /* The table holds -0 for some transparent segments: the sign set or cleared. */
            float *a = &out[8 * ((size_t)i * side + j)];
            *a = near ? -fabsf(*a) : fabsf(*a);
        }
}

/* The pre-integration table of ctx->tf after the render table's pairs, in
 * the same layout along the back value (kernels/lanes.cl: pre_alpha); the
 * last node of a row repeats itself. */
static float *render_pre_pairs(render_context *ctx, float *pairs, ivr_err *err) {
    int n = ctx->tf.entries;
    preint_table pre;
    if (preint_build(&ctx->tf, preint_side(n), &pre, err))
        return NULL;
    int side = pre.side;
    float *all = realloc(pairs, sizeof(float) * 8 * ((size_t)n + (size_t)side * side));
    if (!all) {
        preint_free(&pre);
        ivr_fail(err, "render: out of memory (pre-integration table)");
        return NULL;
    }
    static const int channel[4] = {3, 0, 1, 2}; /* a first */
    float *out = all + 8 * (size_t)n;
    for (size_t node = 0; node < (size_t)side * side; node++) {
        const float *here = pre.rgba + 4 * node;
        const float *next = (int)(node % side) + 1 < side ? here + 4 : here;
        for (int c = 0; c < 4; c++) {
            out[8 * node + 2 * c] = here[channel[c]];
            out[8 * node + 2 * c + 1] = next[channel[c]];
        }
    }
    render_pre_flag_rows(&pre, out);
    ctx->pre_entries = side;
    ctx->pre_scale = (float)((side - 1) / (double)(pre.hi - pre.lo));
    ctx->occ_margin = preint_margin(n, side);
    preint_free(&pre);
    return all;
}

/* Uploads ctx->tf as `classification` needs it and re-classifies empty space. */
static int render_upload_table(render_context *ctx, int classification, ivr_err *err) {
    const tf_table *table = &ctx->tf;
    if (ctx->table) {
        clReleaseMemObject(ctx->table);
        ctx->device_bytes -= ctx->table_bytes;
        ctx->table = NULL;
    }
    ctx->pre_entries = 0;
    ctx->occ_margin = 1;
    float *pairs = render_tf_pairs(table);
    if (!pairs)
        return ivr_fail(err, "render: out of memory");
    if (classification == RENDER_PREINTEGRATED && !(pairs = render_pre_pairs(ctx, pairs, err)))
        return -1;
    size_t bytes =
        sizeof(float) * 8 * ((size_t)table->entries + (size_t)ctx->pre_entries * ctx->pre_entries);
    ctx->table = render_buffer(ctx, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, bytes, pairs,
                               "clCreateBuffer(transfer function)", err);
    free(pairs);
    if (!ctx->table)
        return -1;
    ctx->table_bytes = bytes;
    ctx->classification = classification;
    ctx->table_entries = table->entries;
    ctx->table_lo = table->lo;
    ctx->table_scale = (float)((table->entries - 1) / (double)(table->hi - table->lo));
    return render_occupancy(ctx, table, err);
}

int render_set_tf(render_context *ctx, const tf_table *table, render_times *times, ivr_err *err) {
    double t = ivr_now();
    if (table->entries < 2 || !(table->hi > table->lo))
        return ivr_fail(err, "render: transfer-function table needs 2 entries and hi > lo");
    float *copy = malloc(sizeof(float) * 4 * (size_t)table->entries);
    if (!copy)
        return ivr_fail(err, "render: out of memory");
    memcpy(copy, table->rgba, sizeof(float) * 4 * (size_t)table->entries);
    tf_table_free(&ctx->tf);
    ctx->tf = *table;
    ctx->tf.rgba = copy;
    if (render_upload_table(ctx, ctx->classification, err))
        return -1;
    if (times)
        times->upload += ivr_now() - t;
    return 0;
}

void render_release_frame(render_context *ctx) {
    if (!ctx)
        return;
    if (ctx->image)
        clReleaseMemObject(ctx->image);
    if (ctx->samples)
        clReleaseMemObject(ctx->samples);
    ctx->device_bytes -= ctx->image_pixels * 20;
    free(ctx->samples_host);
    ctx->image_pixels = 0;
    ctx->image = ctx->samples = NULL;
    ctx->samples_host = NULL;
}

static int render_reserve_image(render_context *ctx, size_t pixels, ivr_err *err) {
    if (pixels <= ctx->image_pixels)
        return 0;
    render_release_frame(ctx);
    ctx->image = render_buffer(ctx, CL_MEM_WRITE_ONLY, pixels * 16, NULL,
                               "clCreateBuffer(partial image)", err);
    if (!ctx->image)
        return -1;
    ctx->samples = render_buffer(ctx, CL_MEM_WRITE_ONLY, pixels * 4, NULL,
                                 "clCreateBuffer(sample counts)", err);
    ctx->samples_host = malloc(pixels * 4);
    if (!ctx->samples || !ctx->samples_host)
        return ctx->samples ? ivr_fail(err, "render: out of memory") : -1;
    ctx->image_pixels = pixels;
    return 0;
}

static cl_float4 f4(const double v[3]) {
    cl_float4 r = {{(float)v[0], (float)v[1], (float)v[2], 0.0f}};
    return r;
}

static ivr_brick_params render_brick_params(const render_brick *b) {
    double inv[3];
    for (int a = 0; a < 3; a++)
        inv[a] = 1.0 / b->spacing[a];
    ivr_brick_params p = {
        .dims = {{b->dims[0], b->dims[1], b->dims[2], 1}},
        .origin = f4(b->origin),
        .spacing = f4(b->spacing),
        .inv_spacing = f4(inv),
        .box_lo = f4(b->box_lo),
        .box_hi = f4(b->box_hi),
    };
    return p;
}

static ivr_view_params render_view_params(const ivr_camera *cam, const render_pixels *px) {
    ivr_view_params v = {
        .eye = f4(cam->eye),
        .forward = f4(cam->forward),
        .right = f4(cam->right),
        .up = f4(cam->up),
        .lattice = {{px->lattice.stride[0], px->lattice.stride[1], px->lattice.offset[0],
                     px->lattice.offset[1]}},
        .rect = {{px->cast.x0, px->cast.y0, px->cast.x1, px->cast.y1}},
        .half_w = (float)(cam->half_height * cam->width / cam->height),
        .half_h = (float)cam->half_height,
        .width = cam->width,
        .height = cam->height,
        .perspective = cam->perspective,
        .compact_width = px->lattice.compact[0],
    };
    return v;
}

/* The slice axis is the one most nearly parallel to the view; the brick
 * draws its held planes whose coordinate lies in [box_lo, box_hi), and the
 * plane on box_hi only when no held plane lies beyond it (the volume's
 * face), so that neighbouring bricks draw every plane once. */
static int render_slice_range(const render_brick *b, const ivr_camera *cam, int *k0, int *k1) {
    int a = 0;
    for (int i = 1; i < 3; i++)
        if (fabs(cam->forward[i]) > fabs(cam->forward[a]))
            a = i;
    double tiny = 1e-6 * b->spacing[a];
    *k0 = b->dims[a];
    *k1 = 0;
    for (int k = 0; k < b->dims[a]; k++) {
        double c = b->origin[a] + k * b->spacing[a];
        int last = k == b->dims[a] - 1;
        if (c >= b->box_lo[a] - tiny &&
            (c < b->box_hi[a] - tiny || (last && c <= b->box_hi[a] + tiny))) {
            *k0 = k < *k0 ? k : *k0;
            *k1 = k + 1;
        }
    }
    return a;
}

static ivr_march_params render_march_params(const render_context *ctx, const ivr_camera *cam,
                                            const render_settings *s) {
    ivr_march_params m = {
        .occ_dims = {{ctx->occ_dims[0], ctx->occ_dims[1], ctx->occ_dims[2], 1}},
        .shading = {{(float)s->ambient, (float)s->diffuse, (float)s->specular,
                     (float)s->specular_power}},
        .step = (float)s->step,
        .ert = (float)s->ert,
        .shade = s->shade,
        .occ_block = s->skip_empty ? RENDER_BLOCK : 0,
        .gradients = ctx->use_gradients,
    };
    if (s->renderer == RENDER_SLICES) {
        m.axis = render_slice_range(&ctx->brick, cam, &m.k0, &m.k1);
        /* The table's opacity is for one step; a plane stands for spacing/|d| of ray. */
        m.slab_units = (float)(ctx->brick.spacing[m.axis] / s->step);
    }
    return m;
}

/* The kernels' arguments: (volume, table, occupancy, gradients, params, image,
 * samples). */
static int render_set_args(render_context *ctx, cl_kernel kernel, const ivr_camera *cam,
                           const render_pixels *px, const render_settings *s, ivr_err *err) {
    ivr_params p = {
        .brick = render_brick_params(&ctx->brick),
        .view = render_view_params(cam, px),
        .tf = {ctx->table_entries, ctx->table_lo, ctx->table_scale, ctx->pre_entries,
               ctx->pre_scale, 0, 0, 0},
        .march = render_march_params(ctx, cam, s),
    };
    const cl_mem *mems[] = {&ctx->volume, &ctx->table, &ctx->occupancy, &ctx->gradients};
    cl_uint n = 0;
    cl_int st = CL_SUCCESS;
    for (int i = 0; i < 4; i++)
        st = st ? st : clSetKernelArg(kernel, n++, sizeof(cl_mem), mems[i]);
    st = st ? st : clSetKernelArg(kernel, n++, sizeof p, &p);
    st = st ? st : clSetKernelArg(kernel, n++, sizeof(cl_mem), &ctx->image);
    st = st ? st : clSetKernelArg(kernel, n++, sizeof(cl_mem), &ctx->samples);
    return device_check(
        st, s->renderer == RENDER_SLICES ? "clSetKernelArg(slices)" : "clSetKernelArg(raycast)",
        err);
}

/* Why the packed gradients cannot serve this brick, or GRADIENT_USED: they
 * need 8-bit voxels, a buffer the device can allocate, and brick plus
 * buffer within mem_limit (if set). */
static gradient_refusal render_gradient_refusal(const render_context *ctx, double mem_limit) {
    if (ctx->brick.type != IVR_U8)
        return GRADIENT_NOT_8_BIT;
    const int *d = ctx->brick.dims;
    size_t dims[3] = {(size_t)d[0], (size_t)d[1], (size_t)d[2]};
    double bytes = (double)gradient_bytes(dims), voxels = (double)dims[0] * dims[1] * dims[2];
    cl_ulong max_alloc = 0;
    clGetDeviceInfo(ctx->dev->device, CL_DEVICE_MAX_MEM_ALLOC_SIZE, sizeof max_alloc, &max_alloc,
                    NULL);
    if (bytes > (double)max_alloc)
        return GRADIENT_DEVICE_LIMIT;
    return mem_limit > 0 && bytes + voxels > mem_limit ? GRADIENT_MEM_LIMIT : GRADIENT_USED;
}

/* Builds the packed gradients once per volume, at its first shaded frame
 * with --gradients packed (4 bytes per voxel: unshaded use costs nothing).
 * Where they cannot be had, the frame is shaded by sampling (the same image
 * to rounding) and ctx->gradient_refused says why. */
static void render_prepare_gradients(render_context *ctx, double mem_limit, render_times *times) {
    if (ctx->have_gradients)
        return;
    ctx->have_gradients = -1;
    ctx->gradient_refused = render_gradient_refusal(ctx, mem_limit);
    if (ctx->gradient_refused != GRADIENT_USED)
        return;
    const int *d = ctx->brick.dims;
    size_t dims[3] = {(size_t)d[0], (size_t)d[1], (size_t)d[2]}, bytes = gradient_bytes(dims);
    double t = ivr_now();
    ctx->gradient_refused = GRADIENT_OUT_OF_MEMORY;
    uint32_t *g = hugepage_alloc(bytes);
    if (!g)
        return;
    gradient_pack_u8(ctx->brick.data, d, render_threads(), g);
    cl_int st;
    cl_mem buf = clCreateBuffer(ctx->dev->context,
                                CL_MEM_READ_ONLY |
                                    (ctx->in_place ? CL_MEM_USE_HOST_PTR : CL_MEM_COPY_HOST_PTR),
                                bytes, g, &st);
    if (st != CL_SUCCESS) {
        free(g);
        return;
    }
    clReleaseMemObject(ctx->gradients);
    ctx->gradients = buf;
    ctx->device_bytes += bytes;
    ctx->gradient_bytes = bytes;
    if (ctx->in_place)
        ctx->gradient_host = g; /* the buffer reads it in place */
    else
        free(g);
    ctx->have_gradients = 1;
    ctx->gradient_refused = GRADIENT_USED;
    if (times)
        times->upload += ivr_now() - t;
}

/* Which gradients shade this frame (none when unshaded or slices), built
 * first where asked for; counted in times->gradients. */
static void render_choose_gradients(render_context *ctx, const render_settings *s,
                                    render_times *times) {
    ctx->use_gradients = 0;
    if (!s->shade || s->renderer != RENDER_RAYCAST)
        return;
    gradient_use frame = {1, 0, GRADIENT_USED};
    if (s->gradients == GRADIENT_PACKED) {
        render_prepare_gradients(ctx, s->mem_limit, times);
        ctx->use_gradients = ctx->have_gradients > 0;
        frame = (gradient_use){!ctx->use_gradients, ctx->use_gradients, ctx->gradient_refused};
    }
    if (times)
        gradient_use_add(&times->gradients, &frame);
}

/* The kernel's grid for the cast rectangle: work items of tw x th pixels
 * (1 x 1 for the scalar kernels, a tile for the packet kernels) in work
 * groups of local[0] x local[1]. */
typedef struct {
    cl_kernel kernel;
    size_t local[2], global[2];
} render_grid;

static void render_grid_for(const render_context *ctx, int slices, int w, int h, render_grid *g) {
    /* An explicit work-group beat PoCL's own choice (docs/design.md: Performance): 8x8 pixels
     * for the scalar kernels; 4x4 tiles for the packet kernels, whose work
     * item covers a tile_w x lanes/tile_w tile. */
    int packet = ctx->packet;
    size_t tw = packet ? (size_t)ctx->tile_w : 1,
           th = packet ? (size_t)(ctx->lanes / ctx->tile_w) : 1;
    size_t gw = ((size_t)w + tw - 1) / tw, gh = ((size_t)h + th - 1) / th;
    g->kernel = slices ? ctx->slices : ctx->kernel;
    g->local[0] = g->local[1] = packet ? 4 : 8;
    g->global[0] = (gw + g->local[0] - 1) / g->local[0] * g->local[0];
    g->global[1] = (gh + g->local[1] - 1) / g->local[1] * g->local[1];
}

/* Rows of work groups [c, c+1) of n of the grid: the kernel reads its
 * pixel from the global ID, offset included, so any split of the rows
 * casts every ray exactly as the whole grid does (docs/design.md: Serving). */
static int render_rows(render_context *ctx, const render_grid *g, int c, int n, ivr_err *err) {
    size_t groups = g->global[1] / g->local[1];
    size_t g0 = groups * (size_t)c / (size_t)n, g1 = groups * (size_t)(c + 1) / (size_t)n;
    if (g1 == g0)
        return 0;
    size_t offset[2] = {0, g0 * g->local[1]}, global[2] = {g->global[0], (g1 - g0) * g->local[1]};
    return device_check(clEnqueueNDRangeKernel(ctx->dev->queue, g->kernel, 2, offset, global,
                                               g->local, 0, NULL, NULL),
                        "clEnqueueNDRangeKernel", err) ||
                   device_check(clFinish(ctx->dev->queue), "clFinish(raycast)", err)
               ? -1
               : 0;
}

/* The cast rectangle and the sample counts back to the host. */
static int render_read_back(render_context *ctx, const render_pixels *px, float *rgba,
                            uint64_t *taken, ivr_err *err) {
    int w = px->cast.x1 - px->cast.x0, h = px->cast.y1 - px->cast.y0;
    size_t origin[3] = {(size_t)px->cast.x0 * 16, (size_t)px->cast.y0, 0};
    size_t region[3] = {(size_t)w * 16, (size_t)h, 1};
    size_t row = (size_t)px->lattice.compact[0] * 16;
    cl_int st = clEnqueueReadBufferRect(ctx->dev->queue, ctx->image, CL_FALSE, origin, origin,
                                        region, row, 0, row, 0, rgba, 0, NULL, NULL);
    if (device_check(st, "clEnqueueReadBufferRect(partial image)", err))
        return -1;
    size_t sorigin[3] = {(size_t)px->cast.x0 * 4, (size_t)px->cast.y0, 0};
    size_t sregion[3] = {(size_t)w * 4, (size_t)h, 1};
    size_t srow = (size_t)px->lattice.compact[0] * 4;
    st = clEnqueueReadBufferRect(ctx->dev->queue, ctx->samples, CL_TRUE, sorigin, sorigin, sregion,
                                 srow, 0, srow, 0, ctx->samples_host, 0, NULL, NULL);
    if (device_check(st, "clEnqueueReadBufferRect(sample counts)", err))
        return -1;
    *taken = 0;
    for (int v = px->cast.y0; v < px->cast.y1; v++)
        for (int u = px->cast.x0; u < px->cast.x1; u++)
            *taken += ctx->samples_host[(size_t)v * px->lattice.compact[0] + u];
    return 0;
}

/* Prepares a frame: 1 when there is nothing to cast, 0 ready, -1 failed. */
static int render_prepare(render_context *ctx, const ivr_camera *cam, const render_pixels *px,
                          const render_settings *s, float *rgba, render_times *times,
                          render_grid *g, ivr_err *err) {
    if (!ctx->table)
        return ivr_fail(err, "render: no transfer function set");
    if (s->classification != ctx->classification) {
        double t = ivr_now();
        if (render_upload_table(ctx, s->classification, err))
            return -1;
        if (times)
            times->upload += ivr_now() - t;
    }
    render_choose_gradients(ctx, s, times);
    size_t pixels = (size_t)px->lattice.compact[0] * px->lattice.compact[1];
    memset(rgba, 0, pixels * 16);
    int w = px->cast.x1 - px->cast.x0, h = px->cast.y1 - px->cast.y0;
    if (w <= 0 || h <= 0)
        return 1;
    int slices = s->renderer == RENDER_SLICES;
    render_grid_for(ctx, slices, w, h, g);
    if (render_reserve_image(ctx, pixels, err) || render_set_args(ctx, g->kernel, cam, px, s, err))
        return -1;
    return 0;
}

int render_frame_chunked(render_context *ctx, const ivr_camera *cam, const render_pixels *px,
                         const render_settings *s, const render_chunks *chunks, float *rgba,
                         render_times *times, ivr_err *err) {
    render_grid g;
    int ready = render_prepare(ctx, cam, px, s, rgba, times, &g, err);
    int failed = ready < 0, n = chunks ? chunks->chunks : 1, stopped = 0;
    double t = ivr_now();
    for (int c = 0; c < n && !stopped; c++) {
        if (!failed && ready == 0)
            failed = render_rows(ctx, &g, c, n, err) != 0;
        if (chunks)
            stopped = chunks->boundary(chunks->user, failed) != 0;
        else if (failed)
            break;
    }
    double t2 = ivr_now();
    if (failed)
        return -1;
    if (stopped && chunks)
        return RENDER_STOPPED;
    if (ready == 1)
        return 0;
    uint64_t taken;
    if (render_read_back(ctx, px, rgba, &taken, err))
        return -1;
    if (times) {
        times->render += t2 - t;
        times->readback += ivr_now() - t2;
        times->samples += taken;
    }
    return 0;
}

int render_frame(render_context *ctx, const ivr_camera *cam, const render_pixels *px,
                 const render_settings *s, float *rgba, render_times *times, ivr_err *err) {
    return render_frame_chunked(ctx, cam, px, s, NULL, rgba, times, err);
}

uint64_t render_device_bytes(const render_context *ctx) {
    return ctx->device_bytes;
}
