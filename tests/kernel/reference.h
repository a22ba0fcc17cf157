/* A plain C ray caster with the arithmetic of kernels/raycast.cl, in single
 * precision, one ray at a time: what the kernel tests compare the device
 * against. No empty-space skipping: skipping must not change the image. */
#ifndef IVR_TEST_REFERENCE_H
#define IVR_TEST_REFERENCE_H

#include <stdint.h>

#include "plan/camera.h"
#include "render/render.h"
#include "input/tf.h"

/* The shading coefficients every test renders with: VTK's defaults, which
 * are ivr's too (run/options.c). */
#define REF_VTK_SHADING .ambient = 0.1, .diffuse = 0.7, .specular = 0.2, .specular_power = 10

float ref_trilinear(const render_brick *b, const float q[3]);
void ref_gradient(const render_brick *b, const float q[3], float g[3]);

/* Premultiplied RGBA of screen pixel (px, py); *samples gets the samples
 * taken. s->classification RENDER_PREINTEGRATED classifies the segment
 * from the lattice step before each sample (the first one's included) in
 * host/render/preintegrate.c's table, as the kernels do. */
void ref_pixel(const render_brick *b, const tf_table *table, const ivr_camera *cam,
               const render_settings *s, int px, int py, float rgba[4], uint32_t *samples);

/* A whole compact image, like render_frame. */
void ref_render(const render_brick *b, const tf_table *table, const ivr_camera *cam,
                const render_pixels *p, const render_settings *s, float *rgba, uint64_t *samples);

#endif
