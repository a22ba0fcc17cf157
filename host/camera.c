#include "camera.h"

#include <math.h>
#include <string.h>

static const double DEG = 3.14159265358979323846 / 180.0;

static void v_sub(const double a[3], const double b[3], double r[3]) {
    for (int i = 0; i < 3; i++)
        r[i] = a[i] - b[i];
}

static double v_dot(const double a[3], const double b[3]) {
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static void v_cross(const double a[3], const double b[3], double r[3]) {
    double t[3] = {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
    memcpy(r, t, sizeof t);
}

static double v_normalize(double a[3]) {
    double n = sqrt(v_dot(a, a));
    if (n > 0)
        for (int i = 0; i < 3; i++)
            a[i] /= n;
    return n;
}

/* Rodrigues' rotation of v about the unit axis k. */
static void v_rotate(double v[3], const double k[3], double radians) {
    double c = cos(radians), s = sin(radians), kxv[3], r[3];
    v_cross(k, v, kxv);
    double kdv = v_dot(k, v);
    for (int i = 0; i < 3; i++)
        r[i] = v[i] * c + kxv[i] * s + k[i] * kdv * (1 - c);
    memcpy(v, r, sizeof r);
}

/* An explicit --up must have a component across the view: the frame's up is
 * that component, so one along the view leaves nothing to keep. */
static int camera_check_up(const ivr_camera *cam, const double up[3], ivr_err *err) {
    double across[3], length = sqrt(v_dot(up, up));
    v_cross(cam->forward, up, across);
    if (length > 0 && v_normalize(across) > 1e-9 * length)
        return 0;
    if (length == 0)
        return ivr_fail(err, "--up %g,%g,%g is not a direction", up[0], up[1], up[2]);
    return ivr_fail(err,
                    "--up %g,%g,%g is along the view direction (%.3g,%.3g,%.3g): give an up "
                    "vector across it",
                    up[0], up[1], up[2], cam->forward[0], cam->forward[1], cam->forward[2]);
}

/* Orthonormal frame from a view direction and an approximate up vector; the
 * default up parallel to the view falls back to +z, then +y, so that the
 * poles of --view still give a camera (an explicit --up was checked). */
static int camera_frame(ivr_camera *cam, const double up_hint[3], ivr_err *err) {
    double fallbacks[3][3] = {{up_hint[0], up_hint[1], up_hint[2]}, {0, 0, 1}, {0, 1, 0}};
    for (int f = 0; f < 3; f++) {
        double right[3];
        v_cross(cam->forward, fallbacks[f], right);
        if (v_normalize(right) > 1e-9) {
            memcpy(cam->right, right, sizeof right);
            v_cross(right, cam->forward, cam->up);
            v_normalize(cam->up);
            return 0;
        }
    }
    return ivr_fail(err, "camera: cannot build a view frame");
}

int camera_setup(const camera_request *req, const double lo[3], const double hi[3], int width,
                 int height, ivr_camera *cam, ivr_err *err) {
    if (width <= 0 || height <= 0)
        return ivr_fail(err, "camera: image size %dx%d is not positive", width, height);
    memset(cam, 0, sizeof *cam);
    cam->width = width;
    cam->height = height;
    cam->perspective = req->perspective;

    double center[3], diag[3];
    for (int i = 0; i < 3; i++)
        center[i] = req->has_center ? req->center[i] : 0.5 * (lo[i] + hi[i]);
    v_sub(hi, lo, diag);
    double radius = 0.5 * sqrt(v_dot(diag, diag));
    if (radius <= 0)
        radius = 1;
    double zoom = req->zoom > 0 ? req->zoom : 1.0;
    if (req->perspective && !(req->fov_deg > 0 && req->fov_deg < 180))
        return ivr_fail(err, "camera: --fov %g is not in (0, 180) degrees", req->fov_deg);

    /* The framing distance puts the bounding sphere just inside the view. */
    double half_fov = req->perspective ? 0.5 * req->fov_deg * DEG : 0;
    double distance = req->perspective ? radius / sin(half_fov) : 2.0 * radius;
    double up[3] = {0, 1, 0};
    if (req->has_up)
        memcpy(up, req->up, sizeof up);
    if (req->has_eye) {
        memcpy(cam->eye, req->eye, sizeof cam->eye);
    } else {
        double az = req->has_view ? req->azimuth * DEG : 0,
               el = req->has_view ? req->elevation * DEG : 0;
        double dir[3] = {cos(el) * sin(az), sin(el), cos(el) * cos(az)};
        for (int i = 0; i < 3; i++)
            cam->eye[i] = center[i] + distance * dir[i];
    }
    v_sub(center, cam->eye, cam->forward);
    if (v_normalize(cam->forward) < 1e-12)
        return ivr_fail(err, "camera: --eye equals --center");
    if ((req->has_up && camera_check_up(cam, up, err)) || camera_frame(cam, up, err) < 0)
        return -1;

    if (req->perspective) {
        cam->half_height = tan(half_fov) / zoom;
    } else {
        if (req->ortho_scale < 0)
            return ivr_fail(err, "camera: --ortho-scale %g is negative", req->ortho_scale);
        cam->half_height = (req->ortho_scale > 0 ? req->ortho_scale : radius) / zoom;
    }
    return 0;
}

void camera_ray(const ivr_camera *cam, double px, double py, double origin[3], double dir[3]) {
    double aspect = (double)cam->width / cam->height;
    double x = ((px + 0.5) * 2.0 / cam->width - 1.0) * cam->half_height * aspect;
    double y = (1.0 - (py + 0.5) * 2.0 / cam->height) * cam->half_height;
    for (int i = 0; i < 3; i++) {
        if (cam->perspective) {
            origin[i] = cam->eye[i];
            dir[i] = cam->forward[i] + x * cam->right[i] + y * cam->up[i];
        } else {
            origin[i] = cam->eye[i] + x * cam->right[i] + y * cam->up[i];
            dir[i] = cam->forward[i];
        }
    }
    v_normalize(dir);
}

int ray_box(const double origin[3], const double dir[3], const double lo[3], const double hi[3],
            double *t_enter, double *t_exit) {
    double t0 = -INFINITY, t1 = INFINITY;
    for (int i = 0; i < 3; i++) {
        if (dir[i] == 0) {
            if (origin[i] < lo[i] || origin[i] > hi[i])
                return 0;
            continue;
        }
        double inv = 1.0 / dir[i];
        double ta = (lo[i] - origin[i]) * inv, tb = (hi[i] - origin[i]) * inv;
        t0 = fmax(t0, fmin(ta, tb));
        t1 = fmin(t1, fmax(ta, tb));
    }
    *t_enter = t0;
    *t_exit = t1;
    return t0 <= t1;
}

void camera_orbit(ivr_camera *cam, const double center[3], double degrees) {
    double rel[3];
    v_sub(cam->eye, center, rel);
    v_rotate(rel, cam->up, degrees * DEG);
    for (int i = 0; i < 3; i++)
        cam->eye[i] = center[i] + rel[i];
    v_rotate(cam->forward, cam->up, degrees * DEG);
    v_rotate(cam->right, cam->up, degrees * DEG);
}

int camera_project(const ivr_camera *cam, const double p[3], double *px, double *py) {
    double rel[3];
    v_sub(p, cam->eye, rel);
    double x = v_dot(rel, cam->right), y = v_dot(rel, cam->up), z = v_dot(rel, cam->forward);
    if (cam->perspective) {
        if (z <= 0)
            return 0;
        x /= z;
        y /= z;
    }
    double aspect = (double)cam->width / cam->height;
    *px = (x / (cam->half_height * aspect) + 1.0) * 0.5 * cam->width;
    *py = (1.0 - y / cam->half_height) * 0.5 * cam->height;
    return 1;
}
