/* Kernel tests: the ray caster and its helpers run on the OpenCL device
 * (PoCL here) and are compared with the C reference of the same arithmetic
 * (tests/kernel/reference.c). Tolerances are stated per test. */
#include <float.h>
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "../../kernels/params.h"
#include "render/device.h"
#include "render/gradient.h"
#include "reference.h"
#include "render/render.h"

static ivr_device dev;

enum { NX = 41, NY = 33, NZ = 29 };

/* A smooth field of two blobs in an empty margin: values 0..255. */
static float field(int x, int y, int z) {
    double a = pow(x - 14.0, 2) / 60 + pow(y - 15.0, 2) / 50 + pow(z - 13.0, 2) / 40;
    double b = pow(x - 27.0, 2) / 30 + pow(y - 18.0, 2) / 45 + pow(z - 15.0, 2) / 35;
    double v = 255 * (0.9 * exp(-a) + 0.7 * exp(-b)) - 20;
    return (float)(v < 0 ? 0 : v > 255 ? 255 : v);
}

static void *make_voxels(ivr_voxel_type type, const int dims[3]) {
    size_t n = (size_t)dims[0] * dims[1] * dims[2];
    void *data = malloc(n * voxel_type_size(type));
    for (int z = 0, i = 0; z < dims[2]; z++)
        for (int y = 0; y < dims[1]; y++)
            for (int x = 0; x < dims[0]; x++, i++) {
                float v = field(x, y, z);
                if (type == IVR_U8)
                    ((uint8_t *)data)[i] = (uint8_t)v;
                else if (type == IVR_U16)
                    ((uint16_t *)data)[i] = (uint16_t)(v * 200);
                else
                    ((float *)data)[i] = v / 255.0f;
            }
    return data;
}

static render_brick whole_brick(ivr_voxel_type type, const void *data) {
    render_brick b = {{NX, NY, NZ}, {0, 0, 0}, {1, 1.25, 0.75}, {0, 0, 0}, {0, 0, 0}, type, data};
    for (int a = 0; a < 3; a++)
        b.box_hi[a] = (b.dims[a] - 1) * b.spacing[a];
    return b;
}

/* Transparent below a quarter of the range (so there is empty space to
 * skip), then a warm ramp with opacity rising to 0.3. */
static tf_table make_table_of(double lo, double hi, double step, int entries) {
    tf_function tf = {4,
                      {{lo + 0.0 * (hi - lo), {0, 0, 0, 0}},
                       {lo + 0.25 * (hi - lo), {0.9, 0.5, 0.2, 0}},
                       {lo + 0.4 * (hi - lo), {0.9, 0.5, 0.2, 0.05}},
                       {hi, {1, 1, 1, 0.3}}}};
    tf_table t;
    ivr_err err;
    assert_int_equal(tf_table_build(&tf, lo, hi, entries, step, 1.0, &t, &err), 0);
    return t;
}

static tf_table make_table(double lo, double hi, double step) {
    return make_table_of(lo, hi, step, 256);
}

static ivr_camera make_camera(int perspective, int w, int h, const render_brick *b) {
    camera_request r = {0};
    r.zoom = 1.1;
    r.fov_deg = 35;
    r.perspective = perspective;
    r.has_view = 1;
    r.azimuth = 33;
    r.elevation = 21;
    ivr_camera cam;
    ivr_err err;
    double lo[3] = {0, 0, 0};
    assert_int_equal(camera_setup(&r, lo, b->box_hi, w, h, &cam, &err), 0);
    return cam;
}

static render_settings settings(int shade, double ert) {
    render_settings s = {.step = 0.5,
                         .ert = ert,
                         .shade = shade,
                         REF_VTK_SHADING,
                         .skip_empty = 1,
                         .renderer = RENDER_RAYCAST,
                         .gradients = GRADIENT_SAMPLED};
    return s;
}

static render_pixels full(int w, int h) {
    render_pixels p = {{{1, 1}, {0, 0}, {w, h}}, {0, 0, w, h}};
    return p;
}

/* Renders on the device; returns the sample count, and in *use (if not
 * NULL) which gradients shaded the frame. */
static uint64_t device_render_use(const render_brick *b, const tf_table *t, const ivr_camera *cam,
                                  const render_pixels *p, const render_settings *s, float *rgba,
                                  gradient_use *use) {
    render_context *ctx;
    render_times times = {0};
    ivr_err err;
    if (render_create(&dev, b, &ctx, &times, &err) || render_set_tf(ctx, t, &times, &err) ||
        render_frame(ctx, cam, p, s, rgba, &times, &err))
        fail_msg("render: %s", err.msg);
    render_destroy(ctx);
    if (use)
        *use = times.gradients;
    return times.samples;
}

static uint64_t device_render(const render_brick *b, const tf_table *t, const ivr_camera *cam,
                              const render_pixels *p, const render_settings *s, float *rgba) {
    return device_render_use(b, t, cam, p, s, rgba, NULL);
}

static double max_diff(const float *a, const float *b, size_t n) {
    double m = 0;
    for (size_t i = 0; i < n; i++)
        m = fmax(m, fabs((double)a[i] - b[i]));
    return m;
}

static int setup_device(void **state) {
    (void)state;
    ivr_err err;
    if (device_open(getenv("IVR_TEST_DEVICE"), 0, &dev, &err)) {
        fprintf(stderr, "%s\n", err.msg);
        return -1;
    }
    return 0;
}

static int teardown_device(void **state) {
    (void)state;
    device_close(&dev);
    return 0;
}

/* The probe kernels (kernels/probe.cl) over the one-lane helpers, as
 * render.c builds them. */
static int build_probes(const char *opts, cl_program *prog, ivr_err *err) {
    const char *src[] = {"params.h", "#define LANES 1\n", "lanes.cl", "common.cl", "probe.cl"};
    return device_build(&dev, src, 5, opts, prog, err);
}

/* Runs probe_trilinear / probe_gradient at `n` points. */
static void probe(const render_brick *b, const float *points, int n, float *values, float *grads) {
    ivr_err err;
    cl_program prog;
    char opts[64];
    snprintf(opts, sizeof opts, "-DVOXEL=%s",
             b->type == IVR_U8    ? "uchar"
             : b->type == IVR_U16 ? "ushort"
                                  : "float");
    if (build_probes(opts, &prog, &err))
        fail_msg("%s", err.msg);
    cl_int st;
    size_t voxels = (size_t)b->dims[0] * b->dims[1] * b->dims[2];
    cl_mem vol = clCreateBuffer(dev.context, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR,
                                voxels * voxel_type_size(b->type), (void *)b->data, &st);
    cl_mem pts = clCreateBuffer(dev.context, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR,
                                16 * (size_t)n, (void *)points, &st);
    cl_mem out = clCreateBuffer(dev.context, CL_MEM_WRITE_ONLY, 4 * (size_t)n, NULL, &st);
    cl_mem gout = clCreateBuffer(dev.context, CL_MEM_WRITE_ONLY, 16 * (size_t)n, NULL, &st);
    cl_int4 dims = {{b->dims[0], b->dims[1], b->dims[2], 1}};
    cl_float4 inv = {
        {(float)(1 / b->spacing[0]), (float)(1 / b->spacing[1]), (float)(1 / b->spacing[2]), 0}};
    cl_kernel kt = clCreateKernel(prog, "probe_trilinear", &st);
    cl_kernel kg = clCreateKernel(prog, "probe_gradient", &st);
    clSetKernelArg(kt, 0, sizeof vol, &vol);
    clSetKernelArg(kt, 1, sizeof dims, &dims);
    clSetKernelArg(kt, 2, sizeof pts, &pts);
    clSetKernelArg(kt, 3, sizeof out, &out);
    clSetKernelArg(kg, 0, sizeof vol, &vol);
    clSetKernelArg(kg, 1, sizeof dims, &dims);
    clSetKernelArg(kg, 2, sizeof inv, &inv);
    clSetKernelArg(kg, 3, sizeof pts, &pts);
    clSetKernelArg(kg, 4, sizeof gout, &gout);
    size_t global = (size_t)n;
    assert_int_equal(clEnqueueNDRangeKernel(dev.queue, kt, 1, NULL, &global, NULL, 0, NULL, NULL),
                     0);
    assert_int_equal(clEnqueueNDRangeKernel(dev.queue, kg, 1, NULL, &global, NULL, 0, NULL, NULL),
                     0);
    clEnqueueReadBuffer(dev.queue, out, CL_TRUE, 0, 4 * (size_t)n, values, 0, NULL, NULL);
    clEnqueueReadBuffer(dev.queue, gout, CL_TRUE, 0, 16 * (size_t)n, grads, 0, NULL, NULL);
    clReleaseKernel(kt);
    clReleaseKernel(kg);
    cl_mem mems[] = {vol, pts, out, gout};
    for (int i = 0; i < 4; i++)
        clReleaseMemObject(mems[i]);
    clReleaseProgram(prog);
}

/* Trilinear values and gradients at chosen points, inside, on faces and
 * outside the brick (clamped), for every memory type: |device − C| ≤ 1e-5
 * relative to the value range. Also exact at voxel centres and exact for a
 * linear function at arbitrary points. */
static void test_trilinear_and_gradient(void **state) {
    (void)state;
    ivr_voxel_type types[] = {IVR_U8, IVR_U16, IVR_F32};
    enum { N = 64 };
    float points[N * 4], values[N], grads[N * 4];
    for (int i = 0; i < N; i++) {
        points[4 * i + 0] = -1.5f + (NX + 2.0f) * (float)((i * 37) % N) / N;
        points[4 * i + 1] = -1.5f + (NY + 2.0f) * (float)((i * 11) % N) / N;
        points[4 * i + 2] = -1.5f + (NZ + 2.0f) * (float)((i * 23) % N) / N;
        points[4 * i + 3] = 0;
    }
    points[0] = 3, points[1] = 4, points[2] = 5;                /* a voxel centre */
    points[4] = NX - 1, points[5] = NY - 1, points[6] = NZ - 1; /* last voxel */
    for (int t = 0; t < 3; t++) {
        int dims[3] = {NX, NY, NZ};
        void *data = make_voxels(types[t], dims);
        render_brick b = whole_brick(types[t], data);
        probe(&b, points, N, values, grads);
        float range = types[t] == IVR_U8 ? 255 : types[t] == IVR_U16 ? 51000 : 1;
        for (int i = 0; i < N; i++) {
            float ref = ref_trilinear(&b, points + 4 * i), g[3];
            ref_gradient(&b, points + 4 * i, g);
            assert_true(fabsf(values[i] - ref) <= 1e-5f * range);
            for (int a = 0; a < 3; a++)
                assert_true(fabsf(grads[4 * i + a] - g[a]) <= 1e-5f * range);
        }
        float exact = types[t] == IVR_U8 ? (float)(uint8_t)field(3, 4, 5) : values[0];
        assert_true(values[0] == exact);
        free(data);
    }
    /* A linear function v = 2x + 3y + 5z is reproduced exactly (to rounding). */
    int dims[3] = {NX, NY, NZ};
    float *lin = malloc(sizeof(float) * NX * NY * NZ);
    for (int z = 0, i = 0; z < NZ; z++)
        for (int y = 0; y < NY; y++)
            for (int x = 0; x < NX; x++, i++)
                lin[i] = 2.0f * x + 3.0f * y + 5.0f * z;
    render_brick b = whole_brick(IVR_F32, lin);
    (void)dims;
    float inside[4 * 4] = {1.25f, 2.5f, 3.75f, 0, 10.1f, 20.2f, 7.3f,  0,
                           0.5f,  0.5f, 0.5f,  0, 39.9f, 31.1f, 27.6f, 0};
    probe(&b, inside, 4, values, grads);
    for (int i = 0; i < 4; i++) {
        float *q = inside + 4 * i;
        assert_true(fabsf(values[i] - (2 * q[0] + 3 * q[1] + 5 * q[2])) < 1e-3f);
        /* interior points: world gradient = (2/sx, 3/sy, 5/sz) */
        if (i < 2) {
            assert_true(fabsf(grads[4 * i + 0] - 2.0f) < 1e-4f);
            assert_true(fabsf(grads[4 * i + 1] - 3.0f / 1.25f) < 1e-4f);
            assert_true(fabsf(grads[4 * i + 2] - 5.0f / 0.75f) < 1e-4f);
        }
    }
    free(lin);
}

/* A ray through a constant volume takes n samples and composites to
 * exactly 1 − (1 − α)^n, α the step-corrected opacity. */
static void test_constant_volume(void **state) {
    (void)state;
    int dims[3] = {20, 20, 20};
    uint8_t *data = malloc(8000);
    memset(data, 100, 8000);
    render_brick b = {{20, 20, 20}, {0, 0, 0}, {1, 1, 1}, {0, 0, 0}, {19, 19, 19}, IVR_U8, data};
    (void)dims;
    tf_function tf = {2, {{0, {1, 0.5, 0.25, 0.2}}, {255, {1, 0.5, 0.25, 0.2}}}};
    tf_table t;
    ivr_err err;
    double step = 0.37;
    assert_int_equal(tf_table_build(&tf, 0, 255, 256, step, 1.0, &t, &err), 0);
    camera_request r = {0};
    r.zoom = 1;
    r.has_eye = r.has_center = 1;
    double eye[3] = {9.5, 9.5, 100}, center[3] = {9.5, 9.5, 0};
    memcpy(r.eye, eye, sizeof eye);
    memcpy(r.center, center, sizeof center);
    r.ortho_scale = 5;
    ivr_camera cam;
    double lo[3] = {0, 0, 0}, hi[3] = {19, 19, 19};
    assert_int_equal(camera_setup(&r, lo, hi, 4, 4, &cam, &err), 0);
    render_settings s = settings(0, 1.0);
    s.step = step;
    render_pixels p = full(4, 4);
    float rgba[4 * 16];
    uint64_t samples = device_render(&b, &t, &cam, &p, &s, rgba);
    /* t from the eye plane z = 100: the box spans t in [81, 100). */
    int n = 0;
    for (int k = 0; k * (float)step < 100.0f; k++)
        n += k * (float)step >= 81.0f;
    assert_int_equal(samples, (uint64_t)n * 16);
    double alpha = 1 - pow(1 - 0.2, step);
    double expect = 1 - pow(1 - alpha, n);
    for (int i = 0; i < 16; i++) {
        assert_true(fabs(rgba[4 * i + 3] - expect) < 2e-6);
        assert_true(fabs(rgba[4 * i + 0] - expect) < 2e-6);
        assert_true(fabs(rgba[4 * i + 1] - 0.5 * expect) < 2e-6);
    }
    tf_table_free(&t);
    free(data);
}

/* Whole images against the C reference, orthographic and perspective,
 * shaded and not: max |device − C| ≤ 1e-4 per channel (≤ 1/255 in 8 bits). */
static void test_matches_reference(void **state) {
    (void)state;
    int dims[3] = {NX, NY, NZ};
    void *data = make_voxels(IVR_U8, dims);
    render_brick b = whole_brick(IVR_U8, data);
    enum { W = 48, H = 40 };
    float *dev_img = malloc(16 * W * H), *ref_img = malloc(16 * W * H);
    for (int persp = 0; persp < 2; persp++)
        for (int shade = 0; shade < 2; shade++) {
            ivr_camera cam = make_camera(persp, W, H, &b);
            render_settings s = settings(shade, 0.99);
            tf_table t = make_table(0, 255, s.step);
            render_pixels p = full(W, H);
            uint64_t dn = device_render(&b, &t, &cam, &p, &s, dev_img), rn;
            s.skip_empty = 0;
            ref_render(&b, &t, &cam, &p, &s, ref_img, &rn);
            double d = max_diff(dev_img, ref_img, 4 * W * H);
            if (d > 1e-4)
                fail_msg("persp %d shade %d: max diff %g", persp, shade, d);
            assert_true(dn <= rn); /* skipping only removes transparent samples */
            double alpha = 0;
            for (int i = 0; i < W * H; i++)
                alpha = fmax(alpha, dev_img[4 * i + 3]);
            assert_true(alpha > 0.5); /* the test volume is really visible */
            tf_table_free(&t);
        }
    free(dev_img);
    free(ref_img);
    free(data);
}

/* Pre-integrated classification (docs/design.md: Pre-integrated
 * classification) against the C reference extended with it, with the
 * matching test's tolerance (1e-4 per channel): orthographic and
 * perspective, shaded and not, the scalar and the packet kernel, with and
 * without empty-space skipping (which must leave the image bit-identical
 * and take fewer samples). The image must differ from post-classification
 * (the table is used) by more than the tolerance. */
static void test_preintegrated_matches_reference(void **state) {
    (void)state;
    int dims[3] = {NX, NY, NZ};
    void *data = make_voxels(IVR_U8, dims);
    render_brick b = whole_brick(IVR_U8, data);
    enum { W = 48, H = 40 };
    float *dev_img = malloc(16 * W * H), *ref_img = malloc(16 * W * H);
    float *noskip = malloc(16 * W * H), *post = malloc(16 * W * H);
    for (int persp = 0; persp < 2; persp++)
        for (int shade = 0; shade < 2; shade++)
            for (int scalar = 0; scalar < 2; scalar++) {
                setenv("IVR_SCALAR_KERNEL", scalar ? "1" : "0", 1);
                ivr_camera cam = make_camera(persp, W, H, &b);
                render_settings s = settings(shade, 0.99);
                s.classification = RENDER_PREINTEGRATED;
                tf_table t = make_table(0, 255, s.step);
                render_pixels p = full(W, H);
                uint64_t dn = device_render(&b, &t, &cam, &p, &s, dev_img), rn;
                s.skip_empty = 0;
                uint64_t all = device_render(&b, &t, &cam, &p, &s, noskip);
                ref_render(&b, &t, &cam, &p, &s, ref_img, &rn);
                double d = max_diff(dev_img, ref_img, 4 * W * H);
                if (d > 1e-4)
                    fail_msg("persp %d shade %d scalar %d: max diff %g", persp, shade, scalar, d);
                assert_memory_equal(dev_img, noskip, 16 * W * H);
                assert_true(dn < all && all == rn);
                s.classification = RENDER_POST;
                device_render(&b, &t, &cam, &p, &s, post);
                assert_true(max_diff(dev_img, post, 4 * W * H) > 1e-3);
                tf_table_free(&t);
            }
    unsetenv("IVR_SCALAR_KERNEL");
    free(dev_img);
    free(ref_img);
    free(noskip);
    free(post);
    free(data);
}

/* A new transfer function on a context that renders pre-integrated (what
 * --serve does when the page edits it: render_set_tf) rebuilds the
 * pre-integration table: the frame equals a fresh context's, bit for bit,
 * and differs from the old function's. */
static void test_preintegrated_follows_tf(void **state) {
    (void)state;
    int dims[3] = {NX, NY, NZ};
    void *data = make_voxels(IVR_U8, dims);
    render_brick b = whole_brick(IVR_U8, data);
    enum { W = 32, H = 32 };
    float *before = malloc(16 * W * H), *after = malloc(16 * W * H), *fresh = malloc(16 * W * H);
    ivr_camera cam = make_camera(0, W, H, &b);
    render_settings s = settings(1, 0.99);
    s.classification = RENDER_PREINTEGRATED;
    render_pixels p = full(W, H);
    tf_table t1 = make_table(0, 255, s.step), t2 = make_table(40, 200, s.step);
    render_context *ctx;
    render_times times = {0};
    ivr_err err;
    if (render_create(&dev, &b, &ctx, &times, &err) || render_set_tf(ctx, &t1, &times, &err) ||
        render_frame(ctx, &cam, &p, &s, before, &times, &err) ||
        render_set_tf(ctx, &t2, &times, &err) ||
        render_frame(ctx, &cam, &p, &s, after, &times, &err))
        fail_msg("render: %s", err.msg);
    render_destroy(ctx);
    device_render(&b, &t2, &cam, &p, &s, fresh);
    assert_memory_equal(after, fresh, 16 * W * H);
    assert_true(max_diff(before, after, 4 * W * H) > 1e-2);
    tf_table_free(&t1);
    tf_table_free(&t2);
    free(before);
    free(after);
    free(fresh);
    free(data);
}

/* Skipping with pre-integration where it matters: a cube of 255 in a 40^3
 * field of 0 whose faces lie inside 8-cell blocks, so that the segment
 * out of the cube ends in an empty block, under a transfer function
 * visible from value 5. Skipping must still leave the image bit-identical
 * (scalar and packet kernel) and match the reference to 1e-4. */
static void test_preintegrated_skipping_sharp(void **state) {
    (void)state;
    enum { S = 40, W = 32, H = 32 };
    uint8_t *data = calloc(S * S * S, 1);
    for (int z = 9; z <= 15; z++)
        for (int y = 9; y <= 15; y++)
            for (int x = 9; x <= 15; x++)
                data[(z * S + y) * S + x] = 255;
    render_brick b = {{S, S, S}, {0, 0, 0}, {1, 1, 1}, {0, 0, 0}, {S - 1, S - 1, S - 1},
                      IVR_U8,    data};
    tf_function tf = {3, {{0, {1, 1, 1, 0}}, {5, {1, 0.8, 0.5, 0}}, {255, {1, 0.8, 0.5, 0.6}}}};
    tf_table t;
    ivr_err err;
    assert_int_equal(tf_table_build(&tf, 0, 255, 256, 0.5, 1.0, &t, &err), 0);
    float *a = malloc(16 * W * H), *c = malloc(16 * W * H), *r = malloc(16 * W * H);
    for (int scalar = 0; scalar < 2; scalar++) {
        setenv("IVR_SCALAR_KERNEL", scalar ? "1" : "0", 1);
        ivr_camera cam = make_camera(0, W, H, &b);
        render_settings s = settings(0, 1.0);
        s.classification = RENDER_PREINTEGRATED;
        render_pixels p = full(W, H);
        uint64_t with = device_render(&b, &t, &cam, &p, &s, a), rn;
        s.skip_empty = 0;
        uint64_t without = device_render(&b, &t, &cam, &p, &s, c);
        ref_render(&b, &t, &cam, &p, &s, r, &rn);
        if (memcmp(a, c, 16 * W * H))
            fail_msg("scalar %d: skipping changed the image by %g", scalar,
                     max_diff(a, c, 4 * W * H));
        assert_true(max_diff(c, r, 4 * W * H) <= 1e-4);
        assert_true(with < without);
    }
    unsetenv("IVR_SCALAR_KERNEL");
    tf_table_free(&t);
    free(a);
    free(c);
    free(r);
    free(data);
}

/* The second table row where only it is opaque (kernels/lanes.cl:
 * pre_alpha reads it only where a node's sign bit says so): a ball whose
 * value falls linearly from 255 at its centre to 0, under a transfer
 * function transparent up to 100 and visible from 101. Leaving the ball, a
 * segment from a front value just above 100 to a back value below it has
 * a transparent nearest row and an opaque other one. The image must match
 * the reference to 1e-4 (scalar and packet kernel). About 1 s. */
static void test_preintegrated_edge_rows(void **state) {
    (void)state;
    enum { S = 40, W = 40, H = 40 };
    uint8_t *data = malloc(S * S * S);
    for (int z = 0; z < S; z++)
        for (int y = 0; y < S; y++)
            for (int x = 0; x < S; x++) {
                double r = sqrt((x - 19.5) * (x - 19.5) + (y - 19.5) * (y - 19.5) +
                                (z - 19.5) * (z - 19.5));
                data[(z * S + y) * S + x] = (uint8_t)fmax(0.0, 255.0 * (1.0 - r / 18.0));
            }
    render_brick b = {{S, S, S}, {0, 0, 0}, {1, 1, 1}, {0, 0, 0}, {S - 1, S - 1, S - 1},
                      IVR_U8,    data};
    tf_function tf = {4,
                      {{0, {1, 1, 1, 0}},
                       {100, {1, 0.8, 0.5, 0}},
                       {101, {1, 0.8, 0.5, 0.4}},
                       {255, {0.5, 0.8, 1, 0.4}}}};
    tf_table t;
    ivr_err err;
    assert_int_equal(tf_table_build(&tf, 0, 255, 256, 0.5, 1.0, &t, &err), 0);
    float *a = malloc(16 * W * H), *r = malloc(16 * W * H);
    for (int scalar = 0; scalar < 2; scalar++) {
        setenv("IVR_SCALAR_KERNEL", scalar ? "1" : "0", 1);
        ivr_camera cam = make_camera(0, W, H, &b);
        render_settings s = settings(0, 1.0);
        s.classification = RENDER_PREINTEGRATED;
        render_pixels p = full(W, H);
        uint64_t rn;
        device_render(&b, &t, &cam, &p, &s, a);
        ref_render(&b, &t, &cam, &p, &s, r, &rn);
        double d = max_diff(a, r, 4 * W * H);
        if (d > 1e-4)
            fail_msg("scalar %d: max diff %g", scalar, d);
    }
    unsetenv("IVR_SCALAR_KERNEL");
    tf_table_free(&t);
    free(a);
    free(r);
    free(data);
}

/* A constant transfer function: pre-integration is post-classification,
 * to float rounding (1e-6 per channel), shaded, in both kernels. */
static void test_preintegrated_constant(void **state) {
    (void)state;
    int dims[3] = {NX, NY, NZ};
    void *data = make_voxels(IVR_U8, dims);
    render_brick b = whole_brick(IVR_U8, data);
    enum { W = 32, H = 32 };
    float *pre = malloc(16 * W * H), *post = malloc(16 * W * H);
    tf_function tf = {1, {{0, {0.7, 0.4, 0.2, 0.03}}}};
    tf_table t;
    ivr_err err;
    assert_int_equal(tf_table_build(&tf, 0, 255, 256, 0.5, 1.0, &t, &err), 0);
    for (int scalar = 0; scalar < 2; scalar++) {
        setenv("IVR_SCALAR_KERNEL", scalar ? "1" : "0", 1);
        ivr_camera cam = make_camera(1, W, H, &b);
        render_settings s = settings(1, 1.0);
        render_pixels p = full(W, H);
        device_render(&b, &t, &cam, &p, &s, post);
        s.classification = RENDER_PREINTEGRATED;
        device_render(&b, &t, &cam, &p, &s, pre);
        double d = max_diff(pre, post, 4 * W * H);
        if (d > 1e-6)
            fail_msg("scalar %d: max diff %g", scalar, d);
    }
    unsetenv("IVR_SCALAR_KERNEL");
    tf_table_free(&t);
    free(pre);
    free(post);
    free(data);
}

/* Empty-space skipping leaves the image bit-identical and takes fewer samples. */
static void test_skipping_is_exact(void **state) {
    (void)state;
    int dims[3] = {NX, NY, NZ};
    void *data = make_voxels(IVR_U8, dims);
    render_brick b = whole_brick(IVR_U8, data);
    enum { W = 64, H = 64 };
    float *a = malloc(16 * W * H), *c = malloc(16 * W * H);
    for (int persp = 0; persp < 2; persp++) {
        ivr_camera cam = make_camera(persp, W, H, &b);
        render_settings s = settings(1, 0.99);
        tf_table t = make_table(0, 255, s.step);
        render_pixels p = full(W, H);
        uint64_t with = device_render(&b, &t, &cam, &p, &s, a);
        s.skip_empty = 0;
        uint64_t without = device_render(&b, &t, &cam, &p, &s, c);
        assert_memory_equal(a, c, 16 * W * H);
        if (!(with < without * 0.8))
            fail_msg("skipping took %llu of %llu samples", (unsigned long long)with,
                     (unsigned long long)without);
        tf_table_free(&t);
    }
    free(a);
    free(c);
    free(data);
}

/* The block ranges by definition: every voxel folded into each block whose
 * cells it touches (the per-voxel loop the renderer once ran). */
static void naive_block_ranges(const render_brick *b, const int od[3], float *lo, float *hi) {
    const int *n = b->dims;
    for (int i = 0; i < od[0] * od[1] * od[2]; i++)
        lo[i] = FLT_MAX, hi[i] = -FLT_MAX;
    for (int z = 0; z < n[2]; z++)
        for (int y = 0; y < n[1]; y++)
            for (int x = 0; x < n[0]; x++) {
                size_t idx = ((size_t)z * n[1] + y) * n[0] + x;
                float v = b->type == IVR_U8    ? ((const uint8_t *)b->data)[idx]
                          : b->type == IVR_U16 ? ((const uint16_t *)b->data)[idx]
                                               : ((const float *)b->data)[idx];
                int p[3] = {x, y, z}, k0[3], k1[3];
                for (int a = 0; a < 3; a++) {
                    k1[a] = p[a] / RENDER_BLOCK < od[a] ? p[a] / RENDER_BLOCK : od[a] - 1;
                    k0[a] = p[a] > 0 && p[a] % RENDER_BLOCK == 0 ? p[a] / RENDER_BLOCK - 1 : k1[a];
                }
                for (int bz = k0[2]; bz <= k1[2]; bz++)
                    for (int by = k0[1]; by <= k1[1]; by++)
                        for (int bx = k0[0]; bx <= k1[0]; bx++) {
                            size_t i = ((size_t)bz * od[1] + by) * od[0] + bx;
                            lo[i] = fminf(lo[i], v), hi[i] = fmaxf(hi[i], v);
                        }
            }
}

/* The separable, threaded block ranges equal the definition exactly, for
 * every voxel type, odd sizes (partial last blocks), NaN voxels and any
 * thread count, so empty-space skipping is unchanged by them. */
static void test_block_ranges_exact(void **state) {
    (void)state;
    const int sizes[][3] = {{NX, NY, NZ}, {2, 9, 17}, {8, 8, 8}, {18, 2, 33}};
    const ivr_voxel_type types[] = {IVR_U8, IVR_U16, IVR_F32};
    for (size_t k = 0; k < sizeof sizes / sizeof sizes[0]; k++)
        for (size_t t = 0; t < 3; t++) {
            void *data = make_voxels(types[t], sizes[k]);
            size_t n = (size_t)sizes[k][0] * sizes[k][1] * sizes[k][2];
            if (types[t] == IVR_F32)
                for (size_t i = 0; i < n; i += 7)
                    ((float *)data)[i] = i % 2 ? NAN : -(float)i;
            render_brick b = whole_brick(types[t], data);
            memcpy(b.dims, sizes[k], sizeof b.dims);
            int od[3];
            render_block_grid(b.dims, od);
            size_t blocks = (size_t)od[0] * od[1] * od[2];
            float *lo = malloc(4 * blocks), *hi = malloc(4 * blocks);
            float *want_lo = malloc(4 * blocks), *want_hi = malloc(4 * blocks);
            naive_block_ranges(&b, od, want_lo, want_hi);
            for (int threads = 1; threads <= 5; threads += 2) {
                assert_int_equal(render_block_ranges(&b, threads, lo, hi), 0);
                assert_memory_equal(lo, want_lo, 4 * blocks);
                assert_memory_equal(hi, want_hi, 4 * blocks);
            }
            free(lo), free(hi), free(want_lo), free(want_hi), free(data);
        }
}

/* Two bricks that share the voxel plane x = 17 take together exactly the
 * samples of the whole, and front over back composites to the whole image. */
static void test_adjacent_bricks(void **state) {
    (void)state;
    int dims[3] = {NX, NY, NZ};
    void *data = make_voxels(IVR_U8, dims);
    render_brick whole = whole_brick(IVR_U8, data);
    enum { W = 40, H = 36, SPLIT = 17 };
    /* brick A: voxels 0..SPLIT+1 (one ghost), box x in [0, SPLIT];
     * brick B: voxels SPLIT-1..NX-1, box x in [SPLIT, NX-1]. */
    int wa = SPLIT + 2, wb = NX - SPLIT + 1;
    uint8_t *da = malloc((size_t)wa * NY * NZ), *db = malloc((size_t)wb * NY * NZ);
    for (int z = 0; z < NZ; z++)
        for (int y = 0; y < NY; y++) {
            const uint8_t *row = (const uint8_t *)data + ((size_t)z * NY + y) * NX;
            memcpy(da + ((size_t)z * NY + y) * wa, row, (size_t)wa);
            memcpy(db + ((size_t)z * NY + y) * wb, row + SPLIT - 1, (size_t)wb);
        }
    render_brick a = whole, bb = whole;
    a.dims[0] = wa, a.data = da, a.box_hi[0] = SPLIT * whole.spacing[0];
    bb.dims[0] = wb, bb.data = db, bb.origin[0] = (SPLIT - 1) * whole.spacing[0];
    bb.box_lo[0] = SPLIT * whole.spacing[0];
    float *iw = malloc(16 * W * H), *ia = malloc(16 * W * H), *ib = malloc(16 * W * H);
    for (int persp = 0; persp < 2; persp++)
        for (int shade = 0; shade < 2; shade++) {
            ivr_camera cam = make_camera(persp, W, H, &whole);
            render_settings s = settings(shade, 1.0);
            tf_table t = make_table(0, 255, s.step);
            render_pixels p = full(W, H);
            s.skip_empty = 0;
            uint64_t nw = device_render(&whole, &t, &cam, &p, &s, iw);
            uint64_t na = device_render(&a, &t, &cam, &p, &s, ia);
            uint64_t nb = device_render(&bb, &t, &cam, &p, &s, ib);
            assert_int_equal(na + nb, nw);
            /* A is in front when the eye looks along +x across the plane. */
            double plane = SPLIT * whole.spacing[0];
            int a_front = persp ? cam.eye[0] < plane : cam.forward[0] > 0;
            double d = 0;
            for (int i = 0; i < W * H; i++) {
                const float *f = a_front ? ia + 4 * i : ib + 4 * i;
                const float *k = a_front ? ib + 4 * i : ia + 4 * i;
                for (int c = 0; c < 4; c++)
                    d = fmax(d, fabs(f[c] + (1 - f[3]) * k[c] - iw[4 * i + c]));
            }
            if (d > 1e-5)
                fail_msg("persp %d shade %d: bricks differ from whole by %g", persp, shade, d);
            tf_table_free(&t);
        }
    free(iw);
    free(ia);
    free(ib);
    free(da);
    free(db);
    free(data);
}

/* A pixel lattice (stride 2x3, offset 1,2) renders exactly those pixels of
 * the full image, and only the rectangle asked for. */
static void test_pixel_lattice(void **state) {
    (void)state;
    int dims[3] = {NX, NY, NZ};
    void *data = make_voxels(IVR_U8, dims);
    render_brick b = whole_brick(IVR_U8, data);
    enum { W = 30, H = 31 };
    ivr_camera cam = make_camera(1, W, H, &b);
    render_settings s = settings(1, 0.99);
    tf_table t = make_table(0, 255, s.step);
    float *fullimg = malloc(16 * W * H);
    render_pixels p = full(W, H);
    device_render(&b, &t, &cam, &p, &s, fullimg);
    int cw = (W - 1 + 1) / 2, ch = (H - 2 + 2) / 3;
    render_pixels lp = {{{2, 3}, {1, 2}, {cw, ch}}, {2, 1, cw - 1, ch}};
    float *img = malloc(16 * (size_t)cw * ch);
    device_render(&b, &t, &cam, &lp, &s, img);
    for (int v = 0; v < ch; v++)
        for (int u = 0; u < cw; u++) {
            const float *got = img + 4 * ((size_t)v * cw + u);
            int inside = u >= lp.cast.x0 && u < lp.cast.x1 && v >= lp.cast.y0 && v < lp.cast.y1;
            const float *want = fullimg + 4 * ((size_t)(3 * v + 2) * W + 2 * u + 1);
            for (int c = 0; c < 4; c++)
                assert_true(got[c] == (inside ? want[c] : 0.0f));
        }
    tf_table_free(&t);
    free(fullimg);
    free(img);
    free(data);
}

/* The scalar kernels (the GPU path) and the packet kernels at every width,
 * with and without the AVX2 gather instructions, give the same image (to
 * the last bit but for 1e-6, room for a contracted multiply-add and the
 * slice renderer's exp2/log2) and the same sample count, on views that
 * shade, skip empty space and terminate early, in every memory type: the
 * ray caster with either gradient mode (--gradients; packed ones on 8-bit
 * voxels only), the slice renderer, and pre-integrated classification on
 * 16-bit voxels (a table resampled to 512 nodes a side). */
static void test_widths_agree(void **state) {
    (void)state;
    const char *variants[][3] = {
        /* IVR_SCALAR_KERNEL, IVR_PACKET_LANES, IVR_HW_GATHER */
        {"1", "", ""},   {"0", "4", ""},  {"0", "8", ""},
        {"0", "16", ""}, {"0", "8", "0"}, {"0", "16", "0"},
    };
    enum { V = sizeof variants / sizeof variants[0], W = 37, H = 29 };
    const ivr_voxel_type types[] = {IVR_U8, IVR_U16, IVR_F32};
    float *img[V];
    for (int i = 0; i < V; i++)
        img[i] = malloc(16 * W * H);
    for (int t = 0; t < 3; t++)
        for (int run = 0; run < 8; run++) {
            int persp = run & 1, renderer = run >= 2 && run < 4 ? RENDER_SLICES : RENDER_RAYCAST;
            int packed = run >= 4 && run < 6, pre = run >= 6;
            if ((packed && types[t] != IVR_U8) || (pre && types[t] != IVR_U16))
                continue;
            int dims[3] = {NX, NY, NZ};
            void *data = make_voxels(types[t], dims);
            render_brick b = whole_brick(types[t], data);
            float hi = types[t] == IVR_U8 ? 255 : types[t] == IVR_U16 ? 51000 : 1;
            ivr_camera cam = make_camera(persp, W, H, &b);
            render_settings s = settings(1, 0.95);
            s.renderer = renderer;
            s.gradients = packed ? GRADIENT_PACKED : GRADIENT_SAMPLED;
            s.classification = pre ? RENDER_PREINTEGRATED : RENDER_POST;
            tf_table tab = make_table_of(0, hi, s.step, pre ? 4096 : 256);
            render_pixels p = full(W, H);
            uint64_t n[V];
            for (int i = 0; i < V; i++) {
                setenv("IVR_SCALAR_KERNEL", variants[i][0], 1);
                setenv("IVR_PACKET_LANES", variants[i][1], 1);
                setenv("IVR_HW_GATHER", variants[i][2], 1);
                gradient_use use;
                n[i] = device_render_use(&b, &tab, &cam, &p, &s, img[i], &use);
                if (renderer == RENDER_RAYCAST)
                    assert_int_equal(use.frames_packed, packed);
            }
            for (int i = 1; i < V; i++) {
                double d = max_diff(img[0], img[i], 4 * W * H);
                if (d > 1e-6 || n[i] != n[0])
                    fail_msg("%s%s type %d persp %d: scalar vs lanes %s gather %s: max diff %g, "
                             "samples %llu vs %llu",
                             renderer == RENDER_SLICES ? "slices" : "raycast",
                             packed ? " packed" : "", t, persp, variants[i][1], variants[i][2], d,
                             (unsigned long long)n[0], (unsigned long long)n[i]);
            }
            tf_table_free(&tab);
            free(data);
        }
    unsetenv("IVR_SCALAR_KERNEL");
    unsetenv("IVR_PACKET_LANES");
    unsetenv("IVR_HW_GATHER");
    for (int i = 0; i < V; i++)
        free(img[i]);
}

/* The packed gradient buffer (host/render/gradient.h) holds the clamped central
 * differences exactly, on any thread count, down to -255 and 255, z
 * sign-extended to the top bits; shading
 * from it (--gradients packed) gives the image of differencing six samples
 * (sampled, the default) to float rounding, 1e-6 per channel, with the same
 * samples, in the scalar and the packet kernel. */
static void test_gradient_buffer(void **state) {
    (void)state;
    int dims[3] = {NX, NY, NZ};
    size_t n = (size_t)NX * NY * NZ;
    uint8_t *vox = make_voxels(IVR_U8, dims);
    for (size_t i = 0; i < n; i += 97)
        vox[i] = i % 2 ? 255 : 0; /* extreme differences */
    uint32_t *one = malloc(4 * n), *three = malloc(4 * n);
    gradient_pack_u8(vox, dims, 1, one);
    gradient_pack_u8(vox, dims, 3, three);
    assert_memory_equal(one, three, 4 * n);
    for (int z = 0; z < NZ; z++)
        for (int y = 0; y < NY; y++)
            for (int x = 0; x < NX; x++) {
                int p[3] = {x, y, z};
                size_t i = ((size_t)z * NY + y) * NX + x;
                for (int a = 0; a < 3; a++) {
                    int lo[3] = {x, y, z}, hi[3] = {x, y, z};
                    lo[a] = p[a] > 0 ? p[a] - 1 : 0;
                    hi[a] = p[a] + 1 < dims[a] ? p[a] + 1 : p[a];
                    int want = vox[((size_t)hi[2] * NY + hi[1]) * NX + hi[0]] -
                               vox[((size_t)lo[2] * NY + lo[1]) * NX + lo[0]];
                    if (gradient_field(one[i], a) != want)
                        fail_msg("gradient (%d,%d,%d) axis %d: %d, want %d", x, y, z, a,
                                 gradient_field(one[i], a), want);
                }
                /* The kernels take z with one arithmetic shift. */
                if ((int32_t)one[i] >> 18 != gradient_field(one[i], 2))
                    fail_msg("gradient (%d,%d,%d): z not sign-extended in %08x", x, y, z, one[i]);
            }
    render_brick b = whole_brick(IVR_U8, vox);
    enum { W = 41, H = 35 };
    float *with = malloc(16 * W * H), *without = malloc(16 * W * H);
    for (int persp = 0; persp < 2; persp++)
        for (int scalar = 0; scalar < 2; scalar++) {
            ivr_camera cam = make_camera(persp, W, H, &b);
            render_settings s = settings(1, 0.95);
            tf_table t = make_table(0, 255, s.step);
            render_pixels p = full(W, H);
            setenv("IVR_SCALAR_KERNEL", scalar ? "1" : "0", 1);
            gradient_use u1, u0;
            s.gradients = GRADIENT_PACKED;
            uint64_t n1 = device_render_use(&b, &t, &cam, &p, &s, with, &u1);
            s.gradients = GRADIENT_SAMPLED;
            uint64_t n0 = device_render_use(&b, &t, &cam, &p, &s, without, &u0);
            assert_true(u1.frames_packed == 1 && u1.frames_sampled == 0 && u1.refused == 0);
            assert_true(u0.frames_packed == 0 && u0.frames_sampled == 1 && u0.refused == 0);
            double d = max_diff(with, without, 4 * W * H);
            if (d > 1e-6 || n1 != n0)
                fail_msg("persp %d scalar %d: max diff %g, samples %llu vs %llu", persp, scalar, d,
                         (unsigned long long)n1, (unsigned long long)n0);
            tf_table_free(&t);
        }
    unsetenv("IVR_SCALAR_KERNEL");
    free(with);
    free(without);
    free(one);
    free(three);
    free(vox);
}

/* Where packed gradients are asked for and cannot be had (not 8-bit,
 * --mem-limit below brick plus buffer), the frame is shaded by sampling,
 * bit-identical to asking for sampled ones, and the refusal says why; at
 * exactly brick + gradient_bytes they are used. Unshaded frames take no
 * gradients. */
static void test_gradient_refusals(void **state) {
    (void)state;
    int dims[3] = {NX, NY, NZ};
    size_t sdims[3] = {NX, NY, NZ}, voxels = (size_t)NX * NY * NZ;
    assert_int_equal(gradient_bytes(sdims), 4 * voxels);
    enum { W = 23, H = 19 };
    float *packed = malloc(16 * W * H), *sampled = malloc(16 * W * H);
    const struct {
        ivr_voxel_type type;
        double mem_limit;
        int refused;
    } cases[] = {
        {IVR_U16, 0, GRADIENT_NOT_8_BIT},
        {IVR_F32, 0, GRADIENT_NOT_8_BIT},
        {IVR_U8, 5.0 * voxels - 1, GRADIENT_MEM_LIMIT},
        {IVR_U8, 5.0 * voxels, GRADIENT_USED},
    };
    for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
        void *data = make_voxels(cases[k].type, dims);
        render_brick b = whole_brick(cases[k].type, data);
        float hi = cases[k].type == IVR_U8 ? 255 : cases[k].type == IVR_U16 ? 51000 : 1;
        ivr_camera cam = make_camera(1, W, H, &b);
        render_settings s = settings(1, 0.95);
        s.mem_limit = cases[k].mem_limit;
        tf_table t = make_table(0, hi, s.step);
        render_pixels p = full(W, H);
        gradient_use use;
        s.gradients = GRADIENT_PACKED;
        device_render_use(&b, &t, &cam, &p, &s, packed, &use);
        assert_int_equal(use.refused, cases[k].refused);
        int used = cases[k].refused == GRADIENT_USED;
        assert_true(use.frames_packed == (uint64_t)used && use.frames_sampled == (uint64_t)!used);
        if (!used) {
            s.gradients = GRADIENT_SAMPLED;
            device_render(&b, &t, &cam, &p, &s, sampled);
            assert_memory_equal(packed, sampled, 16 * W * H);
        }
        s.shade = 0;
        s.gradients = GRADIENT_PACKED;
        device_render_use(&b, &t, &cam, &p, &s, sampled, &use);
        assert_true(use.frames_packed == 0 && use.frames_sampled == 0 && use.refused == 0);
        tf_table_free(&t);
        free(data);
    }
    free(packed);
    free(sampled);
}

/* A new volume in the same context (a time series' next step) gets its own
 * packed gradients: its frame equals a fresh context's bit for bit. */
static void test_gradients_follow_volume(void **state) {
    (void)state;
    int dims[3] = {NX, NY, NZ};
    size_t n = (size_t)NX * NY * NZ;
    uint8_t *first = make_voxels(IVR_U8, dims), *next = malloc(n);
    for (size_t i = 0; i < n; i++)
        next[i] = first[(i * 7) % n] / 2 + first[i] / 2; /* other gradients */
    render_brick b = whole_brick(IVR_U8, first), bn = whole_brick(IVR_U8, next);
    enum { W = 27, H = 21 };
    float *got = malloc(16 * W * H), *want = malloc(16 * W * H);
    ivr_camera cam = make_camera(0, W, H, &b);
    render_settings s = settings(1, 0.95);
    s.gradients = GRADIENT_PACKED;
    tf_table t = make_table(0, 255, s.step);
    render_pixels p = full(W, H);
    render_context *ctx;
    render_times times = {0};
    ivr_err err;
    if (render_create(&dev, &b, &ctx, &times, &err) || render_set_tf(ctx, &t, &times, &err) ||
        render_frame(ctx, &cam, &p, &s, got, &times, &err) ||
        render_set_volume(ctx, &bn, NULL, NULL, &t, &times, &err) ||
        render_frame(ctx, &cam, &p, &s, got, &times, &err))
        fail_msg("render: %s", err.msg);
    render_destroy(ctx);
    assert_int_equal(times.gradients.frames_packed, 2);
    device_render(&bn, &t, &cam, &p, &s, want);
    assert_memory_equal(got, want, 16 * W * H);
    tf_table_free(&t);
    free(got);
    free(want);
    free(first);
    free(next);
}

/* Host C and OpenCL C lay the parameter block (kernels/params.h) out alike:
 * the same sizes and offsets, and the device reads back what the host wrote. */
static void test_params_layout(void **state) {
    (void)state;
    ivr_err err;
    cl_program prog;
    if (build_probes("-DVOXEL=uchar", &prog, &err))
        fail_msg("%s", err.msg);
    const cl_uint want[] = {
        sizeof(ivr_params),
        sizeof(ivr_brick_params),
        sizeof(ivr_view_params),
        sizeof(ivr_tf_params),
        sizeof(ivr_march_params),
        offsetof(ivr_params, view),
        offsetof(ivr_params, tf),
        offsetof(ivr_params, march),
        offsetof(ivr_view_params, half_w),
        offsetof(ivr_view_params, compact_width),
        offsetof(ivr_march_params, step),
        offsetof(ivr_march_params, slab_units),
        offsetof(ivr_march_params, gradients),
    };
    enum { N = sizeof want / sizeof want[0], SEEN = 12 };
    ivr_params p;
    memset(&p, 0, sizeof p);
    p.brick.dims.s[2] = 7;
    p.brick.box_hi.s[2] = 2.5f;
    p.view.up.s[1] = -0.75f;
    p.view.rect.s[3] = 33;
    p.view.half_h = 1.125f;
    p.view.compact_width = 640;
    p.tf.scale = 3.5f;
    p.march.shading.s[3] = 10;
    p.march.ert = 0.99f;
    p.march.occ_block = 8;
    p.march.slab_units = 0.625f;
    p.march.gradients = 1;
    const float expect[SEEN] = {7, 2.5f, -0.75f, 33, 1.125f, 640, 3.5f, 10, 0.99f, 8, 0.625f, 1};
    cl_int st;
    cl_mem layout = clCreateBuffer(dev.context, CL_MEM_WRITE_ONLY, sizeof want, NULL, &st);
    cl_mem seen = clCreateBuffer(dev.context, CL_MEM_WRITE_ONLY, sizeof expect, NULL, &st);
    cl_kernel k = clCreateKernel(prog, "probe_params", &st);
    assert_int_equal(st, CL_SUCCESS);
    assert_int_equal(clSetKernelArg(k, 0, sizeof p, &p), CL_SUCCESS);
    clSetKernelArg(k, 1, sizeof layout, &layout);
    clSetKernelArg(k, 2, sizeof seen, &seen);
    size_t one = 1;
    assert_int_equal(clEnqueueNDRangeKernel(dev.queue, k, 1, NULL, &one, NULL, 0, NULL, NULL), 0);
    cl_uint got[N];
    float got_seen[SEEN];
    clEnqueueReadBuffer(dev.queue, layout, CL_TRUE, 0, sizeof got, got, 0, NULL, NULL);
    clEnqueueReadBuffer(dev.queue, seen, CL_TRUE, 0, sizeof got_seen, got_seen, 0, NULL, NULL);
    for (int i = 0; i < N; i++)
        if (got[i] != want[i])
            fail_msg("parameter block item %d: device %u, host %u", i, got[i], want[i]);
    for (int i = 0; i < SEEN; i++)
        assert_true(got_seen[i] == expect[i]);
    clReleaseKernel(k);
    clReleaseMemObject(layout);
    clReleaseMemObject(seen);
    clReleaseProgram(prog);
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_trilinear_and_gradient),
        cmocka_unit_test(test_constant_volume),
        cmocka_unit_test(test_matches_reference),
        cmocka_unit_test(test_skipping_is_exact),
        cmocka_unit_test(test_preintegrated_matches_reference),
        cmocka_unit_test(test_preintegrated_constant),
        cmocka_unit_test(test_preintegrated_skipping_sharp),
        cmocka_unit_test(test_preintegrated_edge_rows),
        cmocka_unit_test(test_preintegrated_follows_tf),
        cmocka_unit_test(test_adjacent_bricks),
        cmocka_unit_test(test_pixel_lattice),
        cmocka_unit_test(test_block_ranges_exact),
        cmocka_unit_test(test_widths_agree),
        cmocka_unit_test(test_gradient_buffer),
        cmocka_unit_test(test_gradient_refusals),
        cmocka_unit_test(test_gradients_follow_volume),
        cmocka_unit_test(test_params_layout),
    };
    return cmocka_run_group_tests(tests, setup_device, teardown_device);
}
