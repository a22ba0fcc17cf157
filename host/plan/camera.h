/* The camera and its rays (docs/design.md: World space). Pure. */
#ifndef IVR_CAMERA_H
#define IVR_CAMERA_H

#include "base/error.h"

typedef struct {
    int perspective; /* 0: orthographic, 1: perspective */
    double eye[3];
    double forward[3];  /* unit view direction */
    double right[3];    /* unit, image +x */
    double up[3];       /* unit, image -y (top of the PNG) */
    double half_height; /* orthographic: half view height (world); perspective: tan(fov/2) */
    int width, height;
} ivr_camera;

/* What the user asked for; unset fields take defaults that frame the box. */
typedef struct {
    int has_eye, has_center, has_up, has_view;
    double eye[3], center[3], up[3];
    double azimuth, elevation; /* degrees, --view AZ,EL */
    /* --view NAME (camera_named_view): the name, "" for AZ,EL; needs an
     * anatomical frame (base_front and base_up set). */
    char view_name[16];
    int perspective;    /* --fov given */
    double fov_deg;     /* vertical field of view */
    double ortho_scale; /* --ortho-scale; <= 0: frame the box */
    double zoom;        /* --zoom, 1 = framed */
    /* The volume's own frame for --view (unit or zero vectors; zero: eye
     * on +z, +y up): anatomical volumes look at the face with +z up. */
    double base_front[3], base_up[3];
    /* --orbit DEG over --frames F: the framing covers every frame. */
    double orbit_deg;
    int orbit_frames;
} camera_request;

/* --view anterior|posterior|left|right|superior|inferior for volumes with
 * an anatomical frame, as the AZ,EL it stands for in that frame (front
 * anterior, up superior), radiological conventions: the eye in front of
 * that face, superior up for the four side views, anterior up for superior
 * and inferior (so an inferior view shows the patient's right on the
 * image's left, as radiology reads axial slices). Returns 0 and sets AZ,EL,
 * or -1 when `name` is none of them. */
int camera_named_view(const char *name, double *azimuth, double *elevation);

/* The names, for messages: "anterior, posterior, ...". */
const char *camera_view_names(void);

/* Builds the camera for a world box [lo, hi] and an image size. */
int camera_setup(const camera_request *req, const double lo[3], const double hi[3], int width,
                 int height, ivr_camera *cam, ivr_err *err);

/* The ray through the centre of pixel (px, py); dir is unit length. The
 * sample lattice is t_k = k*step from origin: the eye (perspective) or the
 * eye plane (orthographic). */
void camera_ray(const ivr_camera *cam, double px, double py, double origin[3], double dir[3]);

/* Slab intersection of a ray with the box [lo, hi]: returns 1 and the
 * parametric interval when it hits (t_enter may be negative), 0 otherwise. */
int ray_box(const double origin[3], const double dir[3], const double lo[3], const double hi[3],
            double *t_enter, double *t_exit);

/* Rotates the camera about `center` by `degrees` around its up vector (orbit). */
void camera_orbit(ivr_camera *cam, const double center[3], double degrees);

/* Projects a world point to pixel coordinates (continuous, px right, py down);
 * returns 0 if it is behind a perspective eye. */
int camera_project(const ivr_camera *cam, const double p[3], double *px, double *py);

#endif
