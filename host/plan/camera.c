#include "plan/camera.h"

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

/* Margin around the projected box of the default framing. */
#define CAMERA_FRAME_MARGIN 1.02

/* AZ,EL in the base frame: front anterior, up superior, R = U x F the
 * patient's left (camera_view_direction). Superior is reached over the
 * back (azimuth 180) so that anterior ends up at the top, inferior from
 * the front (anterior up too). */
static const struct {
    const char *name;
    double azimuth, elevation;
} camera_views[] = {
    {"anterior", 0, 0}, {"posterior", 180, 0}, {"left", 90, 0},
    {"right", -90, 0},  {"superior", 180, 90}, {"inferior", 0, -90},
};

int camera_named_view(const char *name, double *azimuth, double *elevation) {
    for (size_t i = 0; i < sizeof camera_views / sizeof camera_views[0]; i++)
        if (!strcmp(name, camera_views[i].name)) {
            *azimuth = camera_views[i].azimuth, *elevation = camera_views[i].elevation;
            return 0;
        }
    return -1;
}

const char *camera_view_names(void) {
    return "anterior, posterior, left, right, superior, inferior";
}

/* The base frame of --view: the direction the eye sits in at AZ,EL = 0,0
 * (front) and the up vector (docs/design.md: World space). */
static void camera_base(const camera_request *req, double front[3], double up[3]) {
    double f[3] = {0, 0, 1}, u[3] = {0, 1, 0};
    if (v_dot(req->base_front, req->base_front) > 0 && v_dot(req->base_up, req->base_up) > 0) {
        memcpy(f, req->base_front, sizeof f);
        memcpy(u, req->base_up, sizeof u);
        v_normalize(f);
        v_normalize(u);
    }
    memcpy(front, f, sizeof f);
    memcpy(up, u, sizeof u);
}

/* --view AZ,EL: the eye direction cos el (cos az F + sin az R) + sin el U,
 * R = U x F, and as up hint its derivative along the elevation, which stays
 * perpendicular to the view and turns continuously through the poles (so
 * EL 89 and 90 show the same side up). */
static void camera_view_direction(const camera_request *req, double dir[3], double up[3]) {
    double f[3], u[3], r[3];
    camera_base(req, f, u);
    v_cross(u, f, r);
    double az = req->has_view ? req->azimuth * DEG : 0,
           el = req->has_view ? req->elevation * DEG : 0;
    for (int i = 0; i < 3; i++) {
        double horizontal = cos(az) * f[i] + sin(az) * r[i];
        dir[i] = cos(el) * horizontal + sin(el) * u[i];
        up[i] = -sin(el) * horizontal + cos(el) * u[i];
    }
}

/* The framing holds for every frame of an orbit, not only the first. */
static int camera_orbit_frames(const camera_request *req) {
    return req->orbit_deg != 0 && req->orbit_frames > 1 ? req->orbit_frames : 1;
}

/* Corner c of the box relative to the centre, in the frame of orbit frame
 * k: x right, y up, z along the view. */
static void camera_corner(const double lo[3], const double hi[3], const double center[3], int c,
                          const ivr_camera *cam, const camera_request *req, int k, double xyz[3]) {
    double p[3] = {c & 1 ? hi[0] : lo[0], c & 2 ? hi[1] : lo[1], c & 4 ? hi[2] : lo[2]}, rel[3];
    v_sub(p, center, rel);
    ivr_camera turned = *cam;
    if (k > 0)
        camera_orbit(&turned, center, req->orbit_deg / req->orbit_frames * k);
    xyz[0] = v_dot(rel, turned.right), xyz[1] = v_dot(rel, turned.up);
    xyz[2] = v_dot(rel, turned.forward);
}

/* Orthographic: the half height that shows the projected box. */
static double camera_frame_ortho(const double lo[3], const double hi[3], const double center[3],
                                 const ivr_camera *cam, const camera_request *req, int k) {
    double aspect = (double)cam->width / cam->height, half = 0;
    for (int c = 0; c < 8; c++) {
        double q[3];
        camera_corner(lo, hi, center, c, cam, req, k, q);
        half = fmax(half, fmax(fabs(q[1]), fabs(q[0]) / aspect));
    }
    return half > 0 ? half * CAMERA_FRAME_MARGIN : 1;
}

/* Perspective: the eye distance from the centre at which every corner lies
 * inside the field of view, and in front of the eye. */
static double camera_frame_distance(const double lo[3], const double hi[3], const double center[3],
                                    const ivr_camera *cam, double tan_half,
                                    const camera_request *req, int k) {
    double aspect = (double)cam->width / cam->height, t = tan_half / CAMERA_FRAME_MARGIN, d = 0;
    double nearest = 0;
    for (int c = 0; c < 8; c++) {
        double q[3];
        camera_corner(lo, hi, center, c, cam, req, k, q);
        d = fmax(d, fmax(fabs(q[1]) / t, fabs(q[0]) / (t * aspect)) - q[2]);
        nearest = fmax(nearest, -q[2]);
    }
    return fmax(d, nearest * CAMERA_FRAME_MARGIN + 1e-9);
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
    double half_fov = req->perspective ? 0.5 * req->fov_deg * DEG : 0;

    double dir[3], up[3];
    camera_view_direction(req, dir, up);
    if (req->has_up)
        memcpy(up, req->up, sizeof up);
    if (req->has_eye) {
        memcpy(cam->eye, req->eye, sizeof cam->eye);
        v_sub(center, cam->eye, cam->forward);
        if (v_normalize(cam->forward) < 1e-12)
            return ivr_fail(err, "camera: --eye equals --center");
    } else {
        for (int i = 0; i < 3; i++)
            cam->forward[i] = -dir[i];
    }
    if ((req->has_up && camera_check_up(cam, up, err)) || camera_frame(cam, up, err) < 0)
        return -1;
    if (!req->has_eye) {
        /* Orthographic: the eye plane lies outside the bounding sphere. */
        double distance = 2.0 * radius;
        for (int k = 0; req->perspective && k < camera_orbit_frames(req); k++) {
            double d = camera_frame_distance(lo, hi, center, cam, tan(half_fov), req, k);
            distance = k ? fmax(distance, d) : d;
        }
        for (int i = 0; i < 3; i++)
            cam->eye[i] = center[i] + distance * dir[i];
    }

    if (req->perspective) {
        cam->half_height = tan(half_fov) / zoom;
    } else {
        if (req->ortho_scale < 0)
            return ivr_fail(err, "camera: --ortho-scale %g is negative", req->ortho_scale);
        double framed = req->ortho_scale;
        for (int k = 0; !(req->ortho_scale > 0) && k < camera_orbit_frames(req); k++) {
            double h = camera_frame_ortho(lo, hi, center, cam, req, k);
            framed = k ? fmax(framed, h) : h;
        }
        cam->half_height = framed / zoom;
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
