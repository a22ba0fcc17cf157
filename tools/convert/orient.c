#include "cv_orient.h"

#include <limits.h>
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cv_note.h"

/* Below this |det| of the unit directions two axes are (nearly) parallel:
 * the grid is flat and has no world mapping to keep. */
#define ORIENT_MIN_DET 1e-6

/* A resampled point this far (index units) outside the input's voxel
 * centres still counts as inside: corners land there up to rounding. */
#define ORIENT_INSIDE_EPS 1e-6

static const char xyz[] = "xyz";

static double orient_det(const double m[3][3]) {
    return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
           m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
           m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
}

int cv_set_affine(cv_volume *vol, const double step[3][3], const double origin[3], ivr_err *err) {
    double spacing[3], dir[3][3], o[3];
    for (int k = 0; k < 3; k++) {
        const double *v = step[k];
        double len = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
        if (!(len > 0) || !isfinite(len))
            return ivr_fail(err, "index axis %c has a zero or non-finite step (%g,%g,%g)", xyz[k],
                            v[0], v[1], v[2]);
        spacing[k] = len;
        for (int w = 0; w < 3; w++)
            dir[k][w] = v[w] / len;
    }
    double det = orient_det(dir);
    if (!(fabs(det) >= ORIENT_MIN_DET))
        return ivr_fail(err,
                        "the axis directions do not span 3-D space (determinant %g): two index "
                        "axes run along the same direction",
                        det);
    for (int w = 0; w < 3; w++) {
        if (isinf(origin[w]))
            return ivr_fail(err, "origin along world %c is infinite", xyz[w]);
        o[w] = isnan(origin[w]) ? 0.0 : origin[w];
    }
    memcpy(vol->spacing, spacing, sizeof spacing);
    memcpy(vol->dir, dir, sizeof dir);
    memcpy(vol->origin, o, sizeof o);
    return 0;
}

void cv_axis_map_find(const cv_volume *vol, cv_axis_map *map) {
    static const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2},
                                    {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
    int best = 0;
    double best_score = -1;
    for (int p = 0; p < 6; p++) {
        double score = 0;
        for (int k = 0; k < 3; k++)
            score += fabs(vol->dir[k][perms[p][k]]);
        if (score > best_score) {
            best_score = score;
            best = p;
        }
    }
    for (int k = 0; k < 3; k++) {
        int w = perms[best][k];
        const double *d = vol->dir[k];
        double off = 0;
        for (int c = 0; c < 3; c++)
            off += c == w ? 0 : d[c] * d[c];
        map->world[k] = w;
        map->sign[k] = d[w] < 0 ? -1 : 1;
        map->angle[k] = atan2(sqrt(off), fabs(d[w]));
    }
}

/* Replaces the directions by their mapped world axes, keeping the centre of
 * the volume where it was (that halves the largest displacement). */
static void orient_snap(cv_volume *vol, const cv_axis_map *map) {
    for (int k = 0; k < 3; k++) {
        double half = (vol->dims[k] - 1) / 2.0 * vol->spacing[k];
        for (int w = 0; w < 3; w++) {
            double snapped = w == map->world[k] ? map->sign[k] : 0.0;
            vol->origin[w] += half * (vol->dir[k][w] - snapped);
            vol->dir[k][w] = snapped;
        }
    }
}

static void orient_identity(double dir[3][3]) {
    for (int k = 0; k < 3; k++)
        for (int w = 0; w < 3; w++)
            dir[k][w] = k == w ? 1.0 : 0.0;
}

/* Exact reordering of a volume whose directions are signed world axes (as
 * map says): new axis a is the old axis along world a, walked towards +a. */
static int orient_reorder(cv_volume *vol, const cv_axis_map *map, ivr_err *err) {
    int src[3], dims[3], moves = 0;
    for (int k = 0; k < 3; k++) {
        src[map->world[k]] = k;
        moves |= map->world[k] != k || map->sign[k] < 0;
    }
    cv_volume out = *vol;
    orient_identity(out.dir);
    ptrdiff_t old_stride[3] = {1, vol->dims[0], (ptrdiff_t)vol->dims[0] * vol->dims[1]};
    ptrdiff_t base = 0, step[3];
    for (int a = 0; a < 3; a++) {
        int k = src[a];
        dims[a] = vol->dims[k];
        out.spacing[a] = vol->spacing[k];
        step[a] = map->sign[k] * old_stride[k];
        if (map->sign[k] < 0) {
            /* New voxel 0 along a is the old last one. */
            base += (ptrdiff_t)(vol->dims[k] - 1) * old_stride[k];
            out.origin[a] -= (vol->dims[k] - 1) * vol->spacing[k];
        }
    }
    if (!moves) {
        *vol = out;
        return 0;
    }
    out.data = NULL;
    if (cv_volume_alloc(&out, dims, err) != 0)
        return -1;
    float *dst = out.data;
    for (ptrdiff_t z = 0; z < dims[2]; z++)
        for (ptrdiff_t y = 0; y < dims[1]; y++) {
            const float *line = vol->data + base + z * step[2] + y * step[1];
            for (ptrdiff_t x = 0; x < dims[0]; x++)
                *dst++ = line[x * step[0]];
        }
    free(vol->data);
    *vol = out;
    return 0;
}

/* Inverse of the 3x3 matrix m (rows), known to be invertible. */
static void orient_invert(const double m[3][3], double inv[3][3]) {
    double det = orient_det(m);
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++) {
            int r1 = (c + 1) % 3, r2 = (c + 2) % 3, c1 = (r + 1) % 3, c2 = (r + 2) % 3;
            inv[r][c] = (m[r1][c1] * m[r2][c2] - m[r1][c2] * m[r2][c1]) / det;
        }
}

static float orient_min_value(const cv_volume *vol) {
    size_t n = cv_voxel_count(vol->dims, 1);
    float lo = INFINITY;
    for (size_t i = 0; i < n; i++)
        if (vol->data[i] < lo)
            lo = vol->data[i];
    return isfinite(lo) ? lo : 0.0f;
}

/* Trilinear value at continuous index u, or `fill` outside the box of the
 * voxel centres. */
static float orient_sample(const cv_volume *vol, const double u[3], float fill) {
    const ptrdiff_t stride[3] = {1, vol->dims[0], (ptrdiff_t)vol->dims[0] * vol->dims[1]};
    ptrdiff_t base = 0, next[3];
    double t[3];
    for (int k = 0; k < 3; k++) {
        int n = vol->dims[k];
        if (!(u[k] >= -ORIENT_INSIDE_EPS && u[k] <= n - 1 + ORIENT_INSIDE_EPS))
            return fill;
        double c = fmin(fmax(u[k], 0.0), n - 1);
        int i = n > 1 ? (int)c : 0;
        if (i > n - 2)
            i = n > 1 ? n - 2 : 0;
        t[k] = n > 1 ? c - i : 0.0;
        base += i * stride[k];
        next[k] = n > 1 ? stride[k] : 0;
    }
    double v = 0;
    for (int corner = 0; corner < 8; corner++) {
        double w = 1;
        ptrdiff_t at = base;
        for (int k = 0; k < 3; k++) {
            int up = (corner >> k) & 1;
            w *= up ? t[k] : 1 - t[k];
            at += up ? next[k] : 0;
        }
        if (w != 0)
            v += w * vol->data[at];
    }
    return (float)v;
}

/* The axis-aligned grid, spacing h, over the world bounding box of the
 * voxel centres: its lowest corner and voxel counts. */
static int orient_resample_grid(const cv_volume *vol, double h, double lo[3], int dims[3],
                                ivr_err *err) {
    double hi[3];
    for (int w = 0; w < 3; w++)
        lo[w] = hi[w] = vol->origin[w];
    for (int k = 0; k < 3; k++)
        for (int w = 0; w < 3; w++) {
            double d = (vol->dims[k] - 1) * vol->spacing[k] * vol->dir[k][w];
            lo[w] += d < 0 ? d : 0;
            hi[w] += d > 0 ? d : 0;
        }
    for (int w = 0; w < 3; w++) {
        double n = ceil((hi[w] - lo[w]) / h - 1e-9) + 1;
        if (!(n <= INT_MAX / 2))
            return ivr_fail(err, "the resampled grid would be too large along %c (%g voxels)",
                            xyz[w], n);
        dims[w] = (int)n;
    }
    return 0;
}

static int orient_resample(cv_volume *vol, ivr_err *err) {
    double h = fmin(vol->spacing[0], fmin(vol->spacing[1], vol->spacing[2]));
    double lo[3], m[3][3], inv[3][3];
    int dims[3];
    if (orient_resample_grid(vol, h, lo, dims, err) != 0)
        return -1;
    cv_volume out = *vol;
    out.data = NULL;
    if (cv_volume_alloc(&out, dims, err) != 0)
        return -1;
    /* m maps an index step to world: column k is spacing[k] * dir[k]. */
    for (int w = 0; w < 3; w++)
        for (int k = 0; k < 3; k++)
            m[w][k] = vol->spacing[k] * vol->dir[k][w];
    orient_invert(m, inv);
    float fill = orient_min_value(vol);
    float *dst = out.data;
    for (int z = 0; z < dims[2]; z++)
        for (int y = 0; y < dims[1]; y++)
            for (int x = 0; x < dims[0]; x++) {
                const double rel[3] = {lo[0] + x * h - vol->origin[0],
                                       lo[1] + y * h - vol->origin[1],
                                       lo[2] + z * h - vol->origin[2]};
                double u[3];
                for (int k = 0; k < 3; k++)
                    u[k] = inv[k][0] * rel[0] + inv[k][1] * rel[1] + inv[k][2] * rel[2];
                *dst++ = orient_sample(vol, u, fill);
            }
    for (int a = 0; a < 3; a++) {
        out.spacing[a] = h;
        out.origin[a] = lo[a];
    }
    orient_identity(out.dir);
    free(vol->data);
    *vol = out;
    return 0;
}

/* The largest departure from 90 degrees between two index axes, radians. */
static double orient_shear_angle(const cv_volume *vol) {
    double worst = 0;
    for (int i = 0; i < 3; i++)
        for (int j = i + 1; j < 3; j++) {
            double dot = 0;
            for (int w = 0; w < 3; w++)
                dot += vol->dir[i][w] * vol->dir[j][w];
            worst = fmax(worst, asin(fmin(fabs(dot), 1.0)));
        }
    return worst;
}

int cv_volume_sheared(const cv_volume *vol) {
    return orient_shear_angle(vol) > CV_OBLIQUE_TOL;
}

static int orient_refuse(const cv_volume *vol, const cv_axis_map *map, int k, ivr_err *err) {
    const double deg = 180.0 / 3.14159265358979323846;
    char sheared[96] = "";
    if (cv_volume_sheared(vol))
        snprintf(sheared, sizeof sheared, ", sheared: axes %.3g degrees off perpendicular",
                 orient_shear_angle(vol) * deg);
    return ivr_fail(err,
                    "index axis %c runs %.3g degrees off world axis %c%c (oblique%s; ivr renders "
                    "axis-aligned volumes): add --oblique resample to resample it onto an "
                    "axis-aligned grid, or --oblique nearest to snap each axis to its nearest "
                    "world axis",
                    xyz[k], map->angle[k] * deg, map->sign[k] < 0 ? '-' : '+', xyz[map->world[k]],
                    sheared);
}

/* No --oblique: a sheared grid has no exact axis-aligned form and snapping
 * would distort it, so it is resampled (the note says so and names the
 * flags); a rotated grid is the user's choice. */
static cv_oblique orient_auto(const cv_volume *vol) {
    if (!cv_volume_sheared(vol))
        return CV_OBLIQUE_REFUSE;
    const double deg = 180.0 / 3.14159265358979323846;
    cv_note("the grid's axes are %.3g degrees off perpendicular (a sheared grid): resampled "
            "trilinearly onto an axis-aligned grid (--oblique refuse refuses it, --oblique "
            "nearest snaps each axis)",
            orient_shear_angle(vol) * deg);
    return CV_OBLIQUE_RESAMPLE;
}

int cv_orient(cv_volume *vol, cv_oblique mode, ivr_err *err) {
    if (cv_volume_aligned(vol))
        return 0;
    cv_axis_map map;
    cv_axis_map_find(vol, &map);
    int worst = 0;
    for (int k = 1; k < 3; k++)
        worst = map.angle[k] > map.angle[worst] ? k : worst;
    if (map.angle[worst] > CV_OBLIQUE_TOL) {
        if (mode == CV_OBLIQUE_AUTO)
            mode = orient_auto(vol);
        if (mode == CV_OBLIQUE_REFUSE)
            return orient_refuse(vol, &map, worst, err);
        if (mode == CV_OBLIQUE_RESAMPLE)
            return orient_resample(vol, err);
    }
    orient_snap(vol, &map);
    return orient_reorder(vol, &map, err);
}
