/* Camera rays, framing, projection and ray-box intersection. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "plan/camera.h"

static const double LO[3] = {0, 0, 0}, HI[3] = {96, 80, 64};

static camera_request default_request(void) {
    camera_request r = {0};
    r.zoom = 1;
    r.fov_deg = 30;
    return r;
}

static void setup(const camera_request *r, int w, int h, ivr_camera *cam) {
    ivr_err err;
    assert_int_equal(camera_setup(r, LO, HI, w, h, cam, &err), 0);
}

/* The default camera looks down -z with +y up and frames the projected box
 * with a 2 % margin: 200x100 pixels show the 96x80 face, so the height
 * decides, half height = 40 * 1.02. */
static void test_default_camera(void **state) {
    (void)state;
    camera_request r = default_request();
    ivr_camera cam;
    setup(&r, 200, 100, &cam);
    double radius = 0.5 * sqrt(96 * 96 + 80 * 80 + 64 * 64);
    assert_false(cam.perspective);
    assert_true(fabs(cam.forward[2] + 1) < 1e-12);
    assert_true(fabs(cam.up[1] - 1) < 1e-12);
    assert_true(fabs(cam.right[0] - 1) < 1e-12);
    assert_true(fabs(cam.half_height - 40 * 1.02) < 1e-9);
    assert_true(fabs(cam.eye[2] - (32 + 2 * radius)) < 1e-9);
}

/* The centre pixel's ray passes through the box centre; top-left pixel is
 * up and to the left. */
static void test_rays(void **state) {
    (void)state;
    camera_request r = default_request();
    ivr_camera cam;
    setup(&r, 100, 100, &cam);
    double o[3], d[3];
    camera_ray(&cam, 49.5, 49.5, o, d);
    assert_true(fabs(o[0] - 48) < 1e-9 && fabs(o[1] - 40) < 1e-9);
    camera_ray(&cam, 0, 0, o, d);
    assert_true(o[0] < 48 && o[1] > 40);
    assert_true(fabs(d[2] + 1) < 1e-12);
    r.perspective = 1;
    setup(&r, 100, 100, &cam);
    camera_ray(&cam, 0, 0, o, d);
    assert_true(fabs(d[0] * d[0] + d[1] * d[1] + d[2] * d[2] - 1) < 1e-12);
    assert_true(d[0] < 0 && d[1] > 0);
}

/* camera_project inverts camera_ray for points along the ray. */
static void test_project_inverts_ray(void **state) {
    (void)state;
    for (int persp = 0; persp < 2; persp++) {
        camera_request r = default_request();
        r.perspective = persp;
        r.has_view = 1;
        r.azimuth = 37;
        r.elevation = -21;
        ivr_camera cam;
        setup(&r, 160, 90, &cam);
        for (int px = 0; px < 160; px += 13)
            for (int py = 0; py < 90; py += 11) {
                double o[3], d[3], p[3], x, y;
                camera_ray(&cam, px, py, o, d);
                for (int a = 0; a < 3; a++)
                    p[a] = o[a] + 150 * d[a];
                assert_int_equal(camera_project(&cam, p, &x, &y), 1);
                assert_true(fabs(x - (px + 0.5)) < 1e-6 && fabs(y - (py + 0.5)) < 1e-6);
            }
    }
}

/* Every corner of the box projects inside the default framed view, and
 * the view is tight: some corner comes within the 2 % margin of an edge. */
static void test_framing(void **state) {
    (void)state;
    for (int persp = 0; persp < 2; persp++)
        for (int az = 0; az < 360; az += 45)
            for (int el = -90; el <= 90; el += 30) {
                camera_request r = default_request();
                r.perspective = persp;
                r.has_view = 1;
                r.azimuth = az;
                r.elevation = el;
                ivr_camera cam;
                setup(&r, 64, 48, &cam);
                double edge = 1e30;
                for (int c = 0; c < 8; c++) {
                    double p[3] = {c & 1 ? HI[0] : LO[0], c & 2 ? HI[1] : LO[1],
                                   c & 4 ? HI[2] : LO[2]};
                    double x, y;
                    assert_int_equal(camera_project(&cam, p, &x, &y), 1);
                    assert_true(x >= 0 && x <= 64 && y >= 0 && y <= 48);
                    edge = fmin(edge, fmin(fmin(x, 64 - x) / 64, fmin(y, 48 - y) / 48));
                }
                assert_true(edge < 0.011);
            }
}

/* With --orbit over --frames, every frame of the orbit shows the whole box. */
static void test_orbit_framing(void **state) {
    (void)state;
    for (int persp = 0; persp < 2; persp++) {
        camera_request r = default_request();
        r.perspective = persp;
        r.has_view = 1, r.elevation = 20;
        r.orbit_deg = 360, r.orbit_frames = 12;
        ivr_camera cam;
        setup(&r, 64, 48, &cam);
        double center[3] = {48, 40, 32};
        for (int f = 0; f < 12; f++) {
            if (f > 0)
                camera_orbit(&cam, center, 30);
            for (int c = 0; c < 8; c++) {
                double p[3] = {c & 1 ? HI[0] : LO[0], c & 2 ? HI[1] : LO[1], c & 4 ? HI[2] : LO[2]};
                double x, y;
                assert_int_equal(camera_project(&cam, p, &x, &y), 1);
                assert_true(x >= 0 && x <= 64 && y >= 0 && y <= 48);
            }
        }
    }
}

/* The view's up turns continuously through the poles: elevation 89 and 90
 * (and -89, -90) show the same side at the top. */
static void test_poles_keep_up(void **state) {
    (void)state;
    for (int az = 0; az < 360; az += 60)
        for (int sign = -1; sign <= 1; sign += 2) {
            camera_request r = default_request();
            r.has_view = 1;
            r.azimuth = az;
            r.elevation = 89 * sign;
            ivr_camera a, b;
            setup(&r, 32, 32, &a);
            r.elevation = 90 * sign;
            setup(&r, 32, 32, &b);
            double dot = a.up[0] * b.up[0] + a.up[1] * b.up[1] + a.up[2] * b.up[2];
            assert_true(dot > 0.999);
        }
}

/* An anatomical base frame (front +y, up +z, as for RAS data) puts the eye
 * on +y with +z at the top; --view orbits about +z. */
static void test_base_frame(void **state) {
    (void)state;
    camera_request r = default_request();
    r.base_front[1] = 1, r.base_up[2] = 1;
    ivr_camera cam;
    setup(&r, 32, 32, &cam);
    assert_true(fabs(cam.forward[1] + 1) < 1e-12 && fabs(cam.up[2] - 1) < 1e-12);
    r.has_view = 1, r.azimuth = 90;
    setup(&r, 32, 32, &cam);
    /* R = U x F = z x y = -x: azimuth 90 puts the eye on -x. */
    assert_true(fabs(cam.forward[0] - 1) < 1e-12 && fabs(cam.up[2] - 1) < 1e-12);
}

static void test_zoom_and_scale(void **state) {
    (void)state;
    camera_request r = default_request();
    r.ortho_scale = 10;
    r.zoom = 2;
    ivr_camera cam;
    setup(&r, 10, 10, &cam);
    assert_true(fabs(cam.half_height - 5) < 1e-12);
    r = default_request();
    r.perspective = 1;
    r.fov_deg = 90;
    setup(&r, 10, 10, &cam);
    assert_true(fabs(cam.half_height - 1) < 1e-12);
}

static void test_explicit_camera_and_errors(void **state) {
    (void)state;
    camera_request r = default_request();
    r.has_eye = r.has_center = r.has_up = 1;
    double eye[3] = {48, 40, -100}, center[3] = {48, 40, 32}, up[3] = {0, -1, 0};
    for (int a = 0; a < 3; a++)
        r.eye[a] = eye[a], r.center[a] = center[a], r.up[a] = up[a];
    ivr_camera cam;
    setup(&r, 10, 10, &cam);
    assert_true(fabs(cam.forward[2] - 1) < 1e-12 && fabs(cam.up[1] + 1) < 1e-12);
    ivr_err err;
    /* An explicit --up along the view (either way) or of length 0 is refused. */
    for (int sign = -1; sign <= 1; sign += 2) {
        r.up[0] = 0, r.up[1] = 0, r.up[2] = sign * 3;
        assert_int_equal(camera_setup(&r, LO, HI, 10, 10, &cam, &err), -1);
        assert_non_null(strstr(err.msg, "along the view direction"));
        assert_non_null(strstr(err.msg, "--up"));
    }
    r.up[2] = 0;
    assert_int_equal(camera_setup(&r, LO, HI, 10, 10, &cam, &err), -1);
    assert_non_null(strstr(err.msg, "--up 0,0,0 is not a direction"));
    /* The default up at a pole of --view still falls back to another axis. */
    camera_request pole = default_request();
    pole.has_view = 1, pole.elevation = 90;
    setup(&pole, 10, 10, &cam);
    assert_true(fabs(cam.up[0] * cam.forward[0] + cam.up[1] * cam.forward[1] +
                     cam.up[2] * cam.forward[2]) < 1e-12);
    r.up[1] = 1;
    r.eye[2] = 32;
    assert_int_equal(camera_setup(&r, LO, HI, 10, 10, &cam, &err), -1);
    assert_non_null(strstr(err.msg, "--eye equals --center"));
    r = default_request();
    assert_int_equal(camera_setup(&r, LO, HI, 0, 10, &cam, &err), -1);
}

static void test_orbit(void **state) {
    (void)state;
    camera_request r = default_request();
    ivr_camera cam;
    setup(&r, 10, 10, &cam);
    double center[3] = {48, 40, 32}, before = cam.eye[2] - 32;
    camera_orbit(&cam, center, 90);
    /* A quarter turn about +y takes the eye from +z to +x. */
    assert_true(fabs(cam.eye[0] - 48 - before) < 1e-9 && fabs(cam.eye[2] - 32) < 1e-9);
    assert_true(fabs(cam.forward[0] + 1) < 1e-12);
}

static void test_ray_box(void **state) {
    (void)state;
    double t0, t1;
    double o[3] = {-10, 5, 5}, d[3] = {1, 0, 0};
    assert_int_equal(ray_box(o, d, LO, HI, &t0, &t1), 1);
    assert_true(t0 == 10 && t1 == 106);
    double o2[3] = {-10, -1, 5};
    assert_int_equal(ray_box(o2, d, LO, HI, &t0, &t1), 0);
    double o3[3] = {50, 40, 30}, d3[3] = {0, 0, -1};
    assert_int_equal(ray_box(o3, d3, LO, HI, &t0, &t1), 1);
    assert_true(t0 == -34 && t1 == 30);
    /* A diagonal through the corner (0,0,0) towards (96,80,64) is not hit
     * beyond the box; a ray that misses diagonally is refused. */
    double o4[3] = {-1, 81, 5}, d4[3] = {0.70710678118654752, 0.70710678118654752, 0};
    assert_int_equal(ray_box(o4, d4, LO, HI, &t0, &t1), 0);
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_default_camera),
        cmocka_unit_test(test_rays),
        cmocka_unit_test(test_project_inverts_ray),
        cmocka_unit_test(test_framing),
        cmocka_unit_test(test_zoom_and_scale),
        cmocka_unit_test(test_explicit_camera_and_errors),
        cmocka_unit_test(test_orbit),
        cmocka_unit_test(test_poles_keep_up),
        cmocka_unit_test(test_base_frame),
        cmocka_unit_test(test_orbit_framing),
        cmocka_unit_test(test_ray_box),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
