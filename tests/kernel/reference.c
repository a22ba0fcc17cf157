#include "reference.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "render/preintegrate.h"

static float ref_voxel(const render_brick *b, int x, int y, int z) {
    size_t i = ((size_t)z * b->dims[1] + y) * b->dims[0] + x;
    switch (b->type) {
    case IVR_U8:
        return ((const uint8_t *)b->data)[i];
    case IVR_U16:
        return ((const uint16_t *)b->data)[i];
    default:
        return ((const float *)b->data)[i];
    }
}

static float clampf(float v, float lo, float hi) {
    return v < lo ? lo : v > hi ? hi : v;
}

float ref_trilinear(const render_brick *b, const float q_in[3]) {
    int i[3], i1[3];
    float f[3];
    for (int a = 0; a < 3; a++) {
        float hi = (float)(b->dims[a] - 1 > 0 ? b->dims[a] - 1 : 0);
        float q = clampf(q_in[a], 0.0f, hi);
        i[a] = (int)floorf(q);
        int top = b->dims[a] - 2 > 0 ? b->dims[a] - 2 : 0;
        i[a] = i[a] < top ? i[a] : top;
        f[a] = q - (float)i[a];
        i1[a] = i[a] + 1 < b->dims[a] - 1 ? i[a] + 1 : b->dims[a] - 1;
    }
    float c000 = ref_voxel(b, i[0], i[1], i[2]), c100 = ref_voxel(b, i1[0], i[1], i[2]);
    float c010 = ref_voxel(b, i[0], i1[1], i[2]), c110 = ref_voxel(b, i1[0], i1[1], i[2]);
    float c001 = ref_voxel(b, i[0], i[1], i1[2]), c101 = ref_voxel(b, i1[0], i[1], i1[2]);
    float c011 = ref_voxel(b, i[0], i1[1], i1[2]), c111 = ref_voxel(b, i1[0], i1[1], i1[2]);
    float c00 = c000 + f[0] * (c100 - c000), c10 = c010 + f[0] * (c110 - c010);
    float c01 = c001 + f[0] * (c101 - c001), c11 = c011 + f[0] * (c111 - c011);
    float c0 = c00 + f[1] * (c10 - c00), c1 = c01 + f[1] * (c11 - c01);
    return c0 + f[2] * (c1 - c0);
}

void ref_gradient(const render_brick *b, const float q[3], float g[3]) {
    for (int a = 0; a < 3; a++) {
        float p[3] = {q[0], q[1], q[2]}, m[3] = {q[0], q[1], q[2]};
        p[a] += 1.0f;
        m[a] -= 1.0f;
        g[a] = (ref_trilinear(b, p) - ref_trilinear(b, m)) * 0.5f * (float)(1.0 / b->spacing[a]);
    }
}

static void ref_lookup(const tf_table *t, float value, float out[4]) {
    float scale = (float)((t->entries - 1) / (double)(t->hi - t->lo));
    float x = clampf((value - t->lo) * scale, 0.0f, (float)(t->entries - 1));
    int e = (int)x < t->entries - 2 ? (int)x : t->entries - 2;
    float f = x - (float)e;
    for (int c = 0; c < 4; c++)
        out[c] = t->rgba[4 * e + c] + f * (t->rgba[4 * (e + 1) + c] - t->rgba[4 * e + c]);
}

/* The segment from front to back in the pre-integration table, as
 * kernels/lanes.cl's pre_alpha and pre_colour read it: the opacity
 * bilinear, the colour linear along the back value at the front value's
 * nearest row. */
static void ref_pre_lookup(const preint_table *p, float front, float back, float out[4]) {
    float scale = (float)((p->side - 1) / (double)(p->hi - p->lo)), f[2];
    float v[2] = {front, back};
    int i[2];
    for (int a = 0; a < 2; a++) {
        float x = clampf((v[a] - p->lo) * scale, 0.0f, (float)(p->side - 1));
        i[a] = (int)x < p->side - 2 ? (int)x : p->side - 2;
        f[a] = x - (float)i[a];
    }
    float r[2];
    for (int row = 0; row < 2; row++) {
        const float *n = p->rgba + 4 * ((size_t)(i[0] + row) * p->side + i[1]);
        r[row] = n[3] + f[1] * (n[7] - n[3]);
    }
    out[3] = r[0] + f[0] * (r[1] - r[0]);
    /* The colour at the front value's nearest row. */
    const float *n = p->rgba + 4 * ((size_t)(i[0] + (f[0] >= 0.5f)) * p->side + i[1]);
    for (int c = 0; c < 3; c++)
        out[c] = n[c] + f[1] * (n[4 + c] - n[c]);
}

static void ref_shade(float rgb[3], const float g[3], const float d[3], const render_settings *s) {
    float len = sqrtf(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
    if (len <= 1e-12f) {
        for (int c = 0; c < 3; c++)
            rgb[c] *= (float)(s->ambient + s->diffuse);
        return;
    }
    float ndl = fabsf(g[0] * d[0] + g[1] * d[1] + g[2] * d[2]) / len;
    float spec = ndl > 0 ? (float)s->specular * powf(ndl, (float)s->specular_power) : 0.0f;
    for (int c = 0; c < 3; c++)
        rgb[c] = rgb[c] * (float)(s->ambient + s->diffuse * ndl) + spec;
}

/* Slab test in float, as the kernel does it. */
static int ref_box(const float o[3], const float d[3], const render_brick *b, float *t0,
                   float *t1) {
    *t0 = -INFINITY;
    *t1 = INFINITY;
    for (int a = 0; a < 3; a++) {
        float inv = d[a] != 0.0f ? 1.0f / d[a] : copysignf(1e30f, d[a]);
        float ta = ((float)b->box_lo[a] - o[a]) * inv, tb = ((float)b->box_hi[a] - o[a]) * inv;
        *t0 = fmaxf(*t0, fminf(ta, tb));
        *t1 = fminf(*t1, fmaxf(ta, tb));
    }
    return *t0 < *t1;
}

static void ref_ray(const ivr_camera *cam, int px, int py, float o[3], float d[3]) {
    float half_w = (float)(cam->half_height * cam->width / cam->height);
    float x = (((float)px + 0.5f) * 2.0f / (float)cam->width - 1.0f) * half_w;
    float y = (1.0f - ((float)py + 0.5f) * 2.0f / (float)cam->height) * (float)cam->half_height;
    float len = 0;
    for (int a = 0; a < 3; a++) {
        float e = (float)cam->eye[a], f = (float)cam->forward[a];
        float r = (float)cam->right[a], u = (float)cam->up[a];
        o[a] = cam->perspective ? e : e + x * r + y * u;
        d[a] = cam->perspective ? f + x * r + y * u : f;
        len += d[a] * d[a];
    }
    if (cam->perspective)
        for (int a = 0; a < 3; a++)
            d[a] /= sqrtf(len);
}

/* ref_pixel with the pre-integration table `pre` (NULL: post-classification). */
static void ref_pixel_with(const render_brick *b, const tf_table *table, const preint_table *pre,
                           const ivr_camera *cam, const render_settings *s, int px, int py,
                           float rgba[4], uint32_t *samples) {
    float o[3], d[3], t0, t1, step = (float)s->step;
    memset(rgba, 0, 4 * sizeof(float));
    *samples = 0;
    ref_ray(cam, px, py, o, d);
    if (!ref_box(o, d, b, &t0, &t1))
        return;
    t0 = fmaxf(t0, 0.0f);
    int k = (int)ceilf(t0 / step);
    while ((float)k * step < t0)
        k++;
    while ((float)(k - 1) * step >= t0)
        k--;
    float prev = 0.0f;
    if (pre) { /* the first segment starts at the lattice step before the first sample */
        float q[3], t = (float)(k - 1) * step;
        for (int a = 0; a < 3; a++)
            q[a] = (o[a] + t * d[a] - (float)b->origin[a]) * (float)(1.0 / b->spacing[a]);
        prev = ref_trilinear(b, q);
    }
    for (;; k++) {
        float t = (float)k * step;
        if (t >= t1)
            break;
        float q[3], c[4], g[3];
        for (int a = 0; a < 3; a++)
            q[a] = (o[a] + t * d[a] - (float)b->origin[a]) * (float)(1.0 / b->spacing[a]);
        (*samples)++;
        float value = ref_trilinear(b, q);
        if (pre)
            ref_pre_lookup(pre, prev, value, c);
        else
            ref_lookup(table, value, c);
        prev = value;
        if (c[3] <= 0.0f)
            continue;
        if (s->shade) {
            ref_gradient(b, q, g);
            ref_shade(c, g, d, s);
        }
        float w = (1.0f - rgba[3]) * c[3];
        for (int ch = 0; ch < 3; ch++)
            rgba[ch] += w * c[ch];
        rgba[3] += w;
        if (rgba[3] >= (float)s->ert)
            break;
    }
}

/* The pre-integration table of `table` when s asks for one. */
static preint_table ref_pre(const tf_table *table, const render_settings *s) {
    preint_table p = {0, 0, 0, NULL};
    ivr_err err;
    if (s->classification == RENDER_PREINTEGRATED &&
        preint_build(table, preint_side(table->entries), &p, &err))
        abort();
    return p;
}

void ref_pixel(const render_brick *b, const tf_table *table, const ivr_camera *cam,
               const render_settings *s, int px, int py, float rgba[4], uint32_t *samples) {
    preint_table pre = ref_pre(table, s);
    ref_pixel_with(b, table, pre.rgba ? &pre : NULL, cam, s, px, py, rgba, samples);
    preint_free(&pre);
}

void ref_render(const render_brick *b, const tf_table *table, const ivr_camera *cam,
                const render_pixels *p, const render_settings *s, float *rgba, uint64_t *samples) {
    memset(rgba, 0, sizeof(float) * 4 * (size_t)p->lattice.compact[0] * p->lattice.compact[1]);
    *samples = 0;
    preint_table pre = ref_pre(table, s);
    for (int v = p->cast.y0; v < p->cast.y1; v++)
        for (int u = p->cast.x0; u < p->cast.x1; u++) {
            uint32_t n;
            ref_pixel_with(b, table, pre.rgba ? &pre : NULL, cam, s,
                           p->lattice.stride[0] * u + p->lattice.offset[0],
                           p->lattice.stride[1] * v + p->lattice.offset[1],
                           rgba + 4 * ((size_t)v * p->lattice.compact[0] + u), &n);
            *samples += n;
        }
    preint_free(&pre);
}
