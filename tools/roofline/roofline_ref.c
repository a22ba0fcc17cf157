/* The roofline's rays, volume and tables, and the C reference each
 * microbenchmark's result is held to (docs/benchmarks.md: Roofline). The
 * arithmetic is the kernels' own, in the same order, with fmaf where the
 * packet loop fuses, so that the host packet loop matches it exactly and
 * the device kernels (whose compiler may fuse elsewhere) within rounding. */
#include "roofline.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

roof_rays roof_rays_make(int side, int nu, int nv) {
    roof_rays r;
    memset(&r, 0, sizeof r);
    r.dims[0] = r.dims[1] = r.dims[2] = side;
    r.nu = nu, r.nv = nv;
    /* Direction (0.2, 0.1, 1) at step 0.5: the rays start on the face
     * z = 0 within 75 % of x and 85 % of y, so that they end inside. */
    float len = sqrtf(0.2f * 0.2f + 0.1f * 0.1f + 1.0f);
    r.dir[0] = 0.5f * 0.2f / len, r.dir[1] = 0.5f * 0.1f / len, r.dir[2] = 0.5f / len;
    r.steps = (int)((float)(side - 1) / r.dir[2]) + 1;
    r.ray[0] = 0.75f * (float)(side - 1) / (float)nu;
    r.ray[1] = 0.85f * (float)(side - 1) / (float)nv;
    return r;
}

double roof_rays_samples(const roof_rays *r) {
    return (double)r->nu * r->nv * r->steps;
}

uint8_t *roof_volume_make(const int dims[3]) {
    size_t n = (size_t)dims[0] * dims[1] * dims[2];
    uint8_t *vol = malloc(n + 4);
    if (!vol)
        return NULL;
    size_t i = 0;
    for (int z = 0; z < dims[2]; z++)
        for (int y = 0; y < dims[1]; y++)
            for (int x = 0; x < dims[0]; x++) {
                uint32_t h =
                    (uint32_t)x * 73856093u ^ (uint32_t)y * 19349663u ^ (uint32_t)z * 83492791u;
                vol[i++] = (uint8_t)(h ^ h >> 13 ^ h >> 21);
            }
    memset(vol + n, 0, 4);
    return vol;
}

/* Entry e's colour: faint (opacity 0.002 .. 0.01), every channel varying. */
static float roof_colour(int e, int p) {
    float x = (float)e / 255.0f;
    switch (p) {
    case 0:
        return 0.002f + 0.008f * x;
    case 1:
        return x;
    case 2:
        return 1.0f - x;
    default:
        return (float)(e % 16) / 15.0f;
    }
}

void roof_table_make(float table[8 * 256]) {
    for (int e = 0; e < 256; e++)
        for (int p = 0; p < 4; p++) {
            table[8 * e + 2 * p] = roof_colour(e, p);
            table[8 * e + 2 * p + 1] = roof_colour(e < 255 ? e + 1 : e, p);
        }
}

void roof_table8_make(uint32_t table8[256]) {
    for (int e = 0; e < 256; e++) {
        uint32_t r = (uint32_t)e, g = 255u - (uint32_t)e, b = (uint32_t)(e % 16) * 17u;
        uint32_t a = 1u + (uint32_t)e / 64u;
        table8[e] = r | g << 8 | b << 16 | a << 24;
    }
}

static int roof_cell(float q, int d, float *frac) {
    q = q > 0.0f ? q : 0.0f;
    q = q < (float)(d - 1) ? q : (float)(d - 1);
    int i = (int)q;
    if (i > d - 2)
        i = d - 2;
    *frac = q - (float)i;
    return i;
}

static float roof_lerp(float a, float b, float f) {
    return fmaf(f, b - a, a);
}

static float roof_ref_sample(const roof_rays *r, const uint8_t *vol, float qx, float qy, float qz) {
    float fx, fy, fz;
    int ix = roof_cell(qx, r->dims[0], &fx), iy = roof_cell(qy, r->dims[1], &fy);
    int iz = roof_cell(qz, r->dims[2], &fz);
    size_t row = (size_t)r->dims[0], slice = row * (size_t)r->dims[1];
    const uint8_t *c = vol + (size_t)iz * slice + (size_t)iy * row + (size_t)ix;
    float l00 = roof_lerp(c[0], c[1], fx), l10 = roof_lerp(c[row], c[row + 1], fx);
    float l01 = roof_lerp(c[slice], c[slice + 1], fx);
    float l11 = roof_lerp(c[slice + row], c[slice + row + 1], fx);
    float m0 = roof_lerp(l00, l10, fy), m1 = roof_lerp(l01, l11, fy);
    return roof_lerp(m0, m1, fz);
}

/* Sample k of ray (u, v). */
static float roof_ref_step(const roof_rays *r, const uint8_t *vol, int u, int v, int k) {
    float t = (float)k, sx = (float)u * r->ray[0], sy = (float)v * r->ray[1];
    return roof_ref_sample(r, vol, fmaf(t, r->dir[0], sx), fmaf(t, r->dir[1], sy), t * r->dir[2]);
}

float roof_ref_sum(const roof_rays *r, const uint8_t *vol, int u, int v) {
    float sum = 0.0f;
    for (int k = 0; k < r->steps; k++)
        sum += roof_ref_step(r, vol, u, v, k);
    return sum;
}

void roof_ref_composite(const roof_rays *r, const uint8_t *vol, const float *table, int u, int v,
                        float rgba[4]) {
    float acc[4] = {0};
    for (int k = 0; k < r->steps; k++) {
        float value = roof_ref_step(r, vol, u, v, k);
        int e = (int)value < 254 ? (int)value : 254;
        float f = value - (float)e;
        const float *t = table + 8 * e;
        float w = (1.0f - acc[3]) * roof_lerp(t[0], t[1], f);
        acc[0] += w * roof_lerp(t[2], t[3], f);
        acc[1] += w * roof_lerp(t[4], t[5], f);
        acc[2] += w * roof_lerp(t[6], t[7], f);
        acc[3] += w;
    }
    memcpy(rgba, acc, sizeof acc);
}

void roof_ref_packet(const roof_rays *r, const uint8_t *vol, const uint32_t *table8, int u, int v,
                     float rgba[4]) {
    float acc[4] = {0};
    const float s = 1.0f / 255.0f;
    for (int k = 0; k < r->steps; k++) {
        uint32_t c = table8[(int)roof_ref_step(r, vol, u, v, k)];
        float w = (1.0f - acc[3]) * ((float)(c >> 24) * s);
        acc[0] = fmaf(w, (float)(c & 0xffu) * s, acc[0]);
        acc[1] = fmaf(w, (float)(c >> 8 & 0xffu) * s, acc[1]);
        acc[2] = fmaf(w, (float)(c >> 16 & 0xffu) * s, acc[2]);
        acc[3] += w;
    }
    memcpy(rgba, acc, sizeof acc);
}

double roof_ref_error(const roof_rays *r, const uint8_t *vol, const void *table, int which,
                      const float *got, int stride) {
    double worst = 0.0;
    int comp = which == 0 ? 1 : 4;
    long rays = (long)r->nu * r->nv;
    for (long i = 0; i < rays; i += stride) {
        int u = (int)(i % r->nu), v = (int)(i / r->nu);
        float want[4] = {0};
        if (which == 0)
            want[0] = roof_ref_sum(r, vol, u, v);
        else if (which == 1 || which == 3)
            roof_ref_composite(r, vol, table, u, v, want);
        else
            roof_ref_packet(r, vol, table, u, v, want);
        for (int c = 0; c < comp; c++) {
            /* Sums (up to 255 a step) relative to their size, colours as they are. */
            double scale = which == 0 ? fmax(1.0, fabs(want[c])) : 1.0;
            double e = fabs((double)got[i * comp + c] - want[c]) / scale;
            if (!(e <= worst)) /* a NaN counts as the worst */
                worst = isnan(e) ? INFINITY : e;
        }
    }
    return worst;
}

double roof_now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int roof_cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

double roof_median(double *v, int n) {
    double s[64];
    if (n > 64)
        n = 64;
    memcpy(s, v, (size_t)n * sizeof *s);
    qsort(s, (size_t)n, sizeof *s, roof_cmp);
    return n % 2 ? s[n / 2] : 0.5 * (s[n / 2 - 1] + s[n / 2]);
}
