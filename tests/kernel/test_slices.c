/* The slice renderer (--renderer slices) on the OpenCL device: for a view
 * along an axis it agrees with the ray caster stepping one voxel (the
 * samples then lie on the same planes), within 1e-4 per channel; at 45°,
 * where the slice axis switches, no slices go missing (the opacity of a
 * constant volume is continuous across the switch, and every pixel the ray
 * caster sees is covered); no lane of either renderer reads outside the
 * brick (guard pages around it). */
#define _DEFAULT_SOURCE /* MAP_ANONYMOUS */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cmocka.h>

#include "reference.h"
#include "render/device.h"
#include "render/render.h"

static ivr_device dev;
enum { NX = 33, NY = 29, NZ = 25 };

static uint8_t field(int x, int y, int z) {
    double r = sqrt(pow((x - 16.0) / 12, 2) + pow((y - 14.0) / 10, 2) + pow((z - 12.0) / 9, 2));
    double v = r < 1 ? 230 * (1 - r * r) + 20 * sin(x * 0.7) : 0;
    return (uint8_t)(v < 0 ? 0 : v);
}

static render_brick make_brick(uint8_t *data, int constant) {
    for (int z = 0, i = 0; z < NZ; z++)
        for (int y = 0; y < NY; y++)
            for (int x = 0; x < NX; x++, i++)
                data[i] = constant ? (uint8_t)constant : field(x, y, z);
    render_brick b = {{NX, NY, NZ}, {0, 0, 0}, {1, 1, 1}, {0, 0, 0}, {NX - 1, NY - 1, NZ - 1},
                      IVR_U8,       data};
    return b;
}

static tf_table make_table(double step, double a) {
    tf_function tf = {3, {{0, {0, 0, 0, 0}}, {60, {0.9, 0.4, 0.2, a}}, {255, {1, 1, 1, a}}}};
    tf_table t;
    ivr_err err;
    assert_int_equal(tf_table_build(&tf, 0, 255, 256, step, 1.0, &t, &err), 0);
    return t;
}

static uint64_t draw(const render_brick *b, const tf_table *t, const ivr_camera *cam,
                     const render_settings *s, float *rgba) {
    render_context *ctx;
    render_times times = {0};
    ivr_err err;
    render_pixels p = {{{1, 1}, {0, 0}, {cam->width, cam->height}},
                       {0, 0, cam->width, cam->height}};
    if (render_create(&dev, b, &ctx, &times, &err) || render_set_tf(ctx, t, &times, &err) ||
        render_frame(ctx, cam, &p, s, rgba, &times, &err))
        fail_msg("render: %s", err.msg);
    render_destroy(ctx);
    return times.samples;
}

static render_settings settings(int renderer, double step) {
    render_settings s = {.step = step,
                         .ert = 1.0,
                         .shade = 0,
                         REF_VTK_SHADING,
                         .renderer = renderer,
                         .gradients = GRADIENT_SAMPLED};
    return s;
}

static int setup(void **state) {
    (void)state;
    ivr_err err;
    return device_open(getenv("IVR_TEST_DEVICE"), 0, &dev, &err);
}

static int teardown(void **state) {
    (void)state;
    device_close(&dev);
    return 0;
}

/* Looking down -z from an integer eye plane with a step of one voxel, the
 * ray caster samples exactly the z planes the slice renderer draws. */
static void test_axis_view_matches_raycast(void **state) {
    (void)state;
    static uint8_t data[NX * NY * NZ];
    render_brick b = make_brick(data, 0);
    enum { W = 40, H = 36 };
    camera_request r = {0};
    r.zoom = 1;
    r.has_eye = r.has_center = 1;
    double eye[3] = {16, 14, 100}, center[3] = {16, 14, 0};
    memcpy(r.eye, eye, sizeof eye);
    memcpy(r.center, center, sizeof center);
    r.ortho_scale = 16;
    ivr_camera cam;
    ivr_err err;
    assert_int_equal(camera_setup(&r, b.box_lo, b.box_hi, W, H, &cam, &err), 0);
    tf_table t = make_table(1.0, 0.08);
    float *a = malloc(16 * W * H), *c = malloc(16 * W * H);
    render_settings rs = settings(RENDER_RAYCAST, 1.0), ss = settings(RENDER_SLICES, 1.0);
    assert_true(draw(&b, &t, &cam, &rs, a) > 0);
    assert_true(draw(&b, &t, &cam, &ss, c) > 0);
    double d = 0, alpha = 0;
    for (int i = 0; i < 4 * W * H; i++)
        d = fmax(d, fabs(a[i] - c[i]));
    for (int i = 0; i < W * H; i++)
        alpha = fmax(alpha, c[4 * i + 3]);
    if (d > 1e-4)
        fail_msg("slices differ from the ray caster by %g", d);
    assert_true(alpha > 0.5);
    free(a);
    free(c);
    tf_table_free(&t);
}

/* A constant volume seen at 44.9° and 45.1° about +y: the slice axis
 * switches from z to x. Where a ray's path through the box is cut into a
 * different number of planes (near the edges) the opacity may change by one
 * plane's opacity, no more; on average it stays within 0.01, and every pixel
 * that the ray caster sees through the volume is covered. A missing slice
 * would break all three. */
static void test_axis_switch_coverage(void **state) {
    (void)state;
    static uint8_t data[NX * NY * NZ];
    render_brick b = make_brick(data, 120);
    enum { W = 48, H = 48 };
    tf_table t = make_table(0.5, 0.05);
    float *img[2], *ray = malloc(16 * W * H);
    double az[2] = {44.9, 45.1};
    for (int v = 0; v < 2; v++) {
        camera_request r = {0};
        r.zoom = 1;
        r.has_view = 1;
        r.azimuth = az[v];
        r.elevation = 10;
        ivr_camera cam;
        ivr_err err;
        assert_int_equal(camera_setup(&r, b.box_lo, b.box_hi, W, H, &cam, &err), 0);
        img[v] = malloc(16 * W * H);
        render_settings ss = settings(RENDER_SLICES, 0.5);
        draw(&b, &t, &cam, &ss, img[v]);
        if (v == 0) {
            render_settings rs = settings(RENDER_RAYCAST, 0.5);
            draw(&b, &t, &cam, &rs, ray);
        }
    }
    double worst = 0, sum = 0;
    int holes = 0, seen = 0;
    for (int i = 0; i < W * H; i++) {
        double d = fabs(img[0][4 * i + 3] - img[1][4 * i + 3]);
        worst = fmax(worst, d);
        if (ray[4 * i + 3] > 0.1) {
            seen++;
            sum += d;
            holes += img[0][4 * i + 3] < 0.5 * ray[4 * i + 3] ||
                     img[1][4 * i + 3] < 0.5 * ray[4 * i + 3];
        }
    }
    /* One plane at 45°: the table's step-corrected opacity over spacing/(step cos 45°). */
    double alpha_step = 1 - pow(1 - 0.05, 0.5), one_plane = 1 - pow(1 - alpha_step, 2 * sqrt(2.0));
    if (worst > 1.05 * one_plane || sum / seen > 0.01 || holes || seen < W * H / 4)
        fail_msg("axis switch: opacity jumps by %g (one plane %g), mean %g, %d uncovered of %d",
                 worst, one_plane, sum / seen, holes, seen);
    free(img[0]);
    free(img[1]);
    free(ray);
    tf_table_free(&t);
}

/* Empty-space skipping leaves the slice image bit-identical with fewer
 * samples; pixels stop once opaque (fewer samples again where the volume is
 * dense) and --ert does not change the image, perspective and orthographic. */
static void test_skipping_and_termination(void **state) {
    (void)state;
    static uint8_t data[NX * NY * NZ];
    render_brick b = make_brick(data, 0);
    enum { W = 40, H = 36 };
    float *plain = malloc(16 * W * H), *other = malloc(16 * W * H);
    for (int persp = 0; persp < 2; persp++) {
        camera_request r = {0};
        r.zoom = 1.2;
        r.fov_deg = 30;
        r.perspective = persp;
        r.has_view = 1;
        r.azimuth = 25;
        r.elevation = 15;
        ivr_camera cam;
        ivr_err err;
        assert_int_equal(camera_setup(&r, b.box_lo, b.box_hi, W, H, &cam, &err), 0);
        /* clear below 100, so that the margin's blocks are empty */
        tf_function tf = {3, {{0, {0, 0, 0, 0}}, {100, {0.9, 0.4, 0.2, 0}}, {255, {1, 1, 1, 0.9}}}};
        tf_table t;
        assert_int_equal(tf_table_build(&tf, 0, 255, 256, 0.5, 1.0, &t, &err), 0);
        render_settings s = settings(RENDER_SLICES, 0.5);
        uint64_t all = draw(&b, &t, &cam, &s, plain);
        s.skip_empty = 1;
        uint64_t skipped = draw(&b, &t, &cam, &s, other);
        assert_memory_equal(plain, other, 16 * W * H);
        if (!(skipped < all))
            fail_msg("skipping took %llu of %llu samples", (unsigned long long)skipped,
                     (unsigned long long)all);
        s.ert = 0.5;
        uint64_t with_ert = draw(&b, &t, &cam, &s, other);
        assert_memory_equal(plain, other, 16 * W * H);
        assert_int_equal(with_ert, skipped);
        double alpha = 0;
        for (int i = 0; i < W * H; i++)
            alpha = fmax(alpha, plain[4 * i + 3]);
        assert_true(alpha >= 1.0 - 1.0 / 1024); /* some pixels do stop */
        tf_table_free(&t);
    }
    free(plain);
    free(other);
}

/* Every view of `views` in both projections, by one context on brick b:
 * the frames one after another in out (16 W H bytes each). */
static void draw_views(const render_brick *b, const tf_table *t, int renderer,
                       const double (*views)[2], int n, int w, int h, float *out) {
    render_context *ctx;
    render_times times = {0};
    ivr_err err;
    if (render_create(&dev, b, &ctx, &times, &err) || render_set_tf(ctx, t, &times, &err))
        fail_msg("render: %s", err.msg);
    render_settings s = settings(renderer, 0.5);
    for (int k = 0; k < 2 * n; k++) {
        camera_request r = {0};
        r.zoom = 0.8;
        r.fov_deg = 40;
        r.perspective = k / n;
        r.has_view = 1;
        r.azimuth = views[k % n][0];
        r.elevation = views[k % n][1];
        ivr_camera cam;
        assert_int_equal(camera_setup(&r, b->box_lo, b->box_hi, w, h, &cam, &err), 0);
        render_pixels p = {{{1, 1}, {0, 0}, {w, h}}, {0, 0, w, h}};
        if (render_frame(ctx, &cam, &p, &s, out + (size_t)k * 4 * w * h, &times, &err))
            fail_msg("render: %s", err.msg);
    }
    render_destroy(ctx);
}

/* The brick at the start of a mapping whose pages before and after it are
 * inaccessible (PROT_NONE): a kernel that reads outside the brick, in any
 * lane, faults here at once instead of now and then (the device uses the
 * host's voxels in place). Perspective and orthographic views from every
 * side, both renderers; the images are those of the same brick in an
 * ordinary array, bit for bit. */
static void test_reads_stay_inside_the_brick(void **state) {
    (void)state;
    size_t page = (size_t)sysconf(_SC_PAGESIZE), bytes = (size_t)NX * NY * NZ;
    size_t span = (bytes + page - 1) / page * page;
    unsigned char *map =
        mmap(NULL, span + 2 * page, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    assert_true(map != MAP_FAILED);
    uint8_t *guarded = map + page;
    assert_int_equal(mprotect(map, page, PROT_NONE), 0);
    assert_int_equal(mprotect(guarded + span, page, PROT_NONE), 0);
    static uint8_t plain_data[NX * NY * NZ];
    render_brick g = make_brick(guarded, 0), b = make_brick(plain_data, 0);
    enum { W = 40, H = 36, VIEWS = 10 };
    const double views[VIEWS][2] = {{0, 0},    {90, 0},   {180, 0},  {270, 0},  {30, 80},
                                    {30, -80}, {215, 25}, {35, -25}, {120, 50}, {300, -50}};
    size_t frames = 2 * VIEWS * 4 * (size_t)W * H;
    float *in = malloc(frames * sizeof(float)), *out = malloc(frames * sizeof(float));
    tf_table t = make_table(0.5, 0.03); /* faint: no pixel stops early */
    for (int renderer = 0; renderer < 2; renderer++) {
        int kind = renderer ? RENDER_SLICES : RENDER_RAYCAST;
        draw_views(&g, &t, kind, views, VIEWS, W, H, out);
        draw_views(&b, &t, kind, views, VIEWS, W, H, in);
        assert_memory_equal(in, out, frames * sizeof(float));
    }
    free(in);
    free(out);
    tf_table_free(&t);
    munmap(map, span + 2 * page);
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_reads_stay_inside_the_brick),
        cmocka_unit_test(test_axis_view_matches_raycast),
        cmocka_unit_test(test_axis_switch_coverage),
        cmocka_unit_test(test_skipping_and_termination),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
