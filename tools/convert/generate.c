#include "cv_generate.h"

#include <math.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* What a closed-form generator needs besides the position. */
typedef struct {
    double h;    /* largest voxel spacing: edge width for anti-aliased shapes */
    double time; /* shock-series: 0 at the first step, 1 at the last */
} gen_ctx;

typedef double (*gen_fn)(const double p[3], const gen_ctx *ctx);

double cv_marschner_lobb(double x, double y, double z) {
    const double fm = 6.0, alpha = 0.25;
    double r = sqrt(x * x + y * y);
    double rho_r = cos(2.0 * M_PI * fm * cos(M_PI * r / 2.0));
    return (1.0 - sin(M_PI * z / 2.0) + alpha * (1.0 + rho_r)) / (2.0 * (1.0 + alpha));
}

static double gen_marschner_lobb(const double p[3], const gen_ctx *ctx) {
    (void)ctx;
    return cv_marschner_lobb(p[0], p[1], p[2]);
}

/* ---- shapes with a one-voxel linear edge, so surfaces are not aliased ---- */

static double gen_clamp01(double v) {
    return v < 0 ? 0 : v > 1 ? 1 : v;
}

/* Coverage of an ellipsoid: ~signed distance over the edge width. */
static double gen_ellipsoid(const double p[3], const double c[3], const double ax[3],
                            const gen_ctx *ctx) {
    double f = 0, amin = ax[0];
    for (int a = 0; a < 3; a++) {
        double d = (p[a] - c[a]) / ax[a];
        f += d * d;
        amin = ax[a] < amin ? ax[a] : amin;
    }
    return gen_clamp01((1.0 - sqrt(f)) * amin / ctx->h + 0.5);
}

/* Coverage of a slab lo <= v <= hi. */
static double gen_band(double v, double lo, double hi, const gen_ctx *ctx) {
    return gen_clamp01((v - lo) / ctx->h + 0.5) * gen_clamp01((hi - v) / ctx->h + 0.5);
}

/* Paints `value` over v with coverage c. */
static double gen_paint(double v, double value, double c) {
    return v + (value - v) * c;
}

/* ---- shockwave ---- */

/* A front of mean radius `radius` and peak `peak`. */
static double gen_shock(const double p[3], double radius, double peak, const gen_ctx *ctx) {
    double r = sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
    double theta = r > 0 ? acos(p[2] / r) : 0, phi = atan2(p[1], p[0]);
    /* A slightly corrugated front, as behind an uneven blast. */
    double front =
        radius * (1.0 + 0.035 * cos(4 * phi) * sin(theta) * sin(theta) + 0.025 * cos(3 * theta));
    double w = fmax(0.02, 1.2 * ctx->h);
    double shell = exp(-((r - front) / w) * ((r - front) / w));
    double wake = 0;
    if (r < front) {
        double behind = front - r;
        wake = 0.45 * exp(-behind / 0.2) * (0.7 + 0.3 * cos(2 * M_PI * behind / 0.11));
    }
    return gen_clamp01(peak * (shell + wake));
}

static double gen_shockwave(const double p[3], const gen_ctx *ctx) {
    return gen_shock(p, 0.62, 1.0, ctx);
}

/* The front expands from radius 0.2 to 0.85 over the steps and weakens as
 * it spreads (peak 1 to 0.5), so every step has its own value range. */
static double gen_shock_series(const double p[3], const gen_ctx *ctx) {
    return gen_shock(p, 0.2 + 0.65 * ctx->time, 1.0 - 0.5 * ctx->time, ctx);
}

/* ---- skull (x: left-right, y: back-front, z: down-up) ---- */

static double gen_brain_texture(const double p[3]) {
    double x = p[0], y = p[1], z = p[2];
    return sin(17 * x + 4 * sin(5 * y)) * cos(15 * y + 3 * sin(6 * z)) * sin(16 * z + 2 * x);
}

static double gen_skull_head(const double p[3], const gen_ctx *ctx) {
    static const double skin_c[3] = {0, -0.05, 0.2}, skin_a[3] = {0.67, 0.80, 0.72};
    static const double face_c[3] = {0, 0.05, -0.45}, face_a[3] = {0.50, 0.62, 0.45};
    double neck_r = sqrt(p[0] * p[0] + (p[1] + 0.15) * (p[1] + 0.15));
    double neck = gen_clamp01((0.35 - neck_r) / ctx->h + 0.5) * gen_clamp01((-0.5 - p[2]) / ctx->h);
    double soft = fmax(
        fmax(gen_ellipsoid(p, skin_c, skin_a, ctx), gen_ellipsoid(p, face_c, face_a, ctx)), neck);
    return 0.3 * soft;
}

static double gen_skull_cranium(double v, const double p[3], const gen_ctx *ctx) {
    static const double c[3] = {0, -0.05, 0.22};
    static const double outer[3] = {0.62, 0.75, 0.66}, inner[3] = {0.55, 0.68, 0.59};
    static const double cortex[3] = {0.53, 0.66, 0.57};
    static const double vent_l[3] = {-0.1, -0.05, 0.3}, vent_r[3] = {0.1, -0.05, 0.3};
    static const double vent_a[3] = {0.06, 0.26, 0.09};
    v = gen_paint(v, 1.0, gen_ellipsoid(p, c, outer, ctx));
    v = gen_paint(v, 0.33, gen_ellipsoid(p, c, inner, ctx)); /* CSF under the bone */
    v = gen_paint(v, 0.38 + 0.05 * gen_brain_texture(p), gen_ellipsoid(p, c, cortex, ctx));
    v = gen_paint(v, 0.33, gen_ellipsoid(p, vent_l, vent_a, ctx));
    return gen_paint(v, 0.33, gen_ellipsoid(p, vent_r, vent_a, ctx));
}

static double gen_skull_face(double v, const double p[3], const gen_ctx *ctx) {
    static const double maxilla_c[3] = {0, 0.40, -0.38};
    static const double maxilla_a[3] = {0.36, 0.28, 0.20}, sinus_a[3] = {0.31, 0.23, 0.15};
    static const double ramus_l[3] = {-0.37, 0.08, -0.52}, ramus_r[3] = {0.37, 0.08, -0.52};
    static const double ramus_a[3] = {0.04, 0.08, 0.18};
    v = gen_paint(v, 1.0, gen_ellipsoid(p, maxilla_c, maxilla_a, ctx));
    v = gen_paint(v, 0.0, gen_ellipsoid(p, maxilla_c, sinus_a, ctx)); /* air in the sinuses */
    /* Jaw: the front half of an elliptic ring (a horseshoe) and two rami. */
    double q = sqrt(p[0] / 0.38 * (p[0] / 0.38) + (p[1] - 0.1) / 0.5 * ((p[1] - 0.1) / 0.5));
    double jaw = gen_band(q * 0.4, 0.36, 0.44, ctx) * gen_band(p[2], -0.72, -0.6, ctx) *
                 gen_clamp01((p[1] - 0.1) / ctx->h + 0.5);
    v = gen_paint(v, 1.0, jaw);
    v = gen_paint(v, 1.0, gen_ellipsoid(p, ramus_l, ramus_a, ctx));
    return gen_paint(v, 1.0, gen_ellipsoid(p, ramus_r, ramus_a, ctx));
}

/* Eye sockets: bone-lined cups cut into the front of the cranium, each
 * holding a soft-tissue eyeball. */
static double gen_skull_orbits(double v, const double p[3], const gen_ctx *ctx) {
    static const double cranium_c[3] = {0, -0.05, 0.22}, cranium_a[3] = {0.62, 0.75, 0.66};
    static const double eye_c[2][3] = {{-0.25, 0.57, -0.06}, {0.25, 0.57, -0.06}};
    static const double cup_a[3] = {0.17, 0.17, 0.16}, eye_a[3] = {0.13, 0.13, 0.12};
    double inside = gen_ellipsoid(p, cranium_c, cranium_a, ctx);
    for (int e = 0; e < 2; e++) {
        v = gen_paint(v, 1.0, gen_ellipsoid(p, eye_c[e], cup_a, ctx) * inside);
        v = gen_paint(v, 0.3, gen_ellipsoid(p, eye_c[e], eye_a, ctx));
    }
    return v;
}

static double gen_skull_spine(double v, const double p[3], const gen_ctx *ctx) {
    double r = sqrt(p[0] * p[0] + (p[1] + 0.3) * (p[1] + 0.3));
    double body = gen_clamp01((0.1 - r) / ctx->h + 0.5) * gen_clamp01((-0.5 - p[2]) / ctx->h);
    /* Vertebrae with softer discs between them. */
    double phase = (p[2] + 1.0) / 0.12 - floor((p[2] + 1.0) / 0.12);
    return gen_paint(v, phase < 0.75 ? 1.0 : 0.45, body);
}

static double gen_skull(const double p[3], const gen_ctx *ctx) {
    double v = gen_skull_head(p, ctx);
    v = gen_skull_spine(v, p, ctx);
    v = gen_skull_face(v, p, ctx);
    v = gen_skull_cranium(v, p, ctx);
    return gen_clamp01(gen_skull_orbits(v, p, ctx));
}

/* ---- hipip: Gaussian atoms and bonds splatted into the grid ---- */

typedef struct {
    double p[3];
    double amp, sigma;
} gen_atom;

#define GEN_CHAIN 240
#define GEN_ATOMS (8 + 4 + GEN_CHAIN)

/* World position of voxel index i along axis a. */
static double gen_coord(const cv_volume *vol, int a, int i) {
    return vol->origin[a] + i * vol->spacing[a];
}

/* Index range of voxels within `radius` of [lo, hi] along axis a. */
static void gen_range(const cv_volume *vol, int a, double lo, double hi, int *i0, int *i1) {
    *i0 = (int)ceil((lo - vol->origin[a]) / vol->spacing[a]);
    *i1 = (int)floor((hi - vol->origin[a]) / vol->spacing[a]);
    *i0 = *i0 < 0 ? 0 : *i0;
    *i1 = *i1 >= vol->dims[a] ? vol->dims[a] - 1 : *i1;
}

/* Adds amp*exp(-d^2/(2 sigma^2)), d the distance to segment a-b (a point
 * when a == b), over the voxels where it matters. */
static void gen_splat(cv_volume *vol, const double a[3], const double b[3], double amp,
                      double sigma) {
    double reach = 4.0 * sigma, ab[3], len2 = 0;
    int lo[3], hi[3];
    for (int k = 0; k < 3; k++) {
        ab[k] = b[k] - a[k];
        len2 += ab[k] * ab[k];
        gen_range(vol, k, fmin(a[k], b[k]) - reach, fmax(a[k], b[k]) + reach, &lo[k], &hi[k]);
    }
    for (int z = lo[2]; z <= hi[2]; z++)
        for (int y = lo[1]; y <= hi[1]; y++)
            for (int x = lo[0]; x <= hi[0]; x++) {
                double p[3] = {gen_coord(vol, 0, x), gen_coord(vol, 1, y), gen_coord(vol, 2, z)};
                double t = 0, d2 = 0;
                for (int k = 0; k < 3 && len2 > 0; k++)
                    t += (p[k] - a[k]) * ab[k] / len2;
                t = gen_clamp01(t);
                for (int k = 0; k < 3; k++)
                    d2 += (p[k] - a[k] - t * ab[k]) * (p[k] - a[k] - t * ab[k]);
                size_t i = x + (size_t)vol->dims[0] * (y + (size_t)vol->dims[1] * z);
                vol->data[i] += (float)(amp * exp(-d2 / (2 * sigma * sigma)));
            }
}

/* The atoms: Fe4S4 cube, four cysteine sulphurs on the irons, and a
 * backbone winding around the cluster like yarn on a ball. */
static void gen_hipip_atoms(gen_atom atoms[GEN_ATOMS]) {
    int n = 0;
    for (int c = 0; c < 8; c++) {
        double s[3] = {c & 1 ? 1 : -1, c & 2 ? 1 : -1, c & 4 ? 1 : -1};
        int iron = (s[0] * s[1] * s[2]) > 0;
        double e = iron ? 0.15 : 0.17;
        atoms[n++] =
            (gen_atom){{s[0] * e, s[1] * e, s[2] * e}, iron ? 1.0 : 0.75, iron ? 0.055 : 0.05};
    }
    for (int c = 0, l = 0; c < 8; c++) {
        if (atoms[c].amp < 1.0)
            continue;
        double f = 1.0 + 0.32 / (0.15 * sqrt(3.0));
        atoms[8 + l++] =
            (gen_atom){{atoms[c].p[0] * f, atoms[c].p[1] * f, atoms[c].p[2] * f}, 0.75, 0.05};
    }
    n = 12; /* 0-7 the cube, 8-11 the cysteine sulphurs, then the backbone */
    for (int i = 0; i < GEN_CHAIN; i++) {
        double t = (i + 0.5) / GEN_CHAIN;
        double theta = M_PI * (0.08 + 0.84 * t), phi = 9.0 * 2 * M_PI * t;
        double r = 0.66 + 0.07 * sin(7.0 * phi / 9.0 + 1.0);
        atoms[n++] = (gen_atom){
            {r * sin(theta) * cos(phi), r * sin(theta) * sin(phi), r * cos(theta)}, 0.45, 0.04};
    }
}

static double gen_dist2(const double a[3], const double b[3]) {
    double d = 0;
    for (int k = 0; k < 3; k++)
        d += (a[k] - b[k]) * (a[k] - b[k]);
    return d;
}

static void gen_hipip(cv_volume *vol) {
    gen_atom atoms[GEN_ATOMS];
    gen_hipip_atoms(atoms);
    for (int i = 0; i < GEN_ATOMS; i++)
        gen_splat(vol, atoms[i].p, atoms[i].p, atoms[i].amp, atoms[i].sigma);
    /* Bonds: the cube's edges (Fe-S pairs), Fe-S(cys), the chain, and each
     * cysteine to its nearest backbone atom. */
    for (int i = 0; i < 8; i++)
        for (int j = i + 1; j < 8; j++)
            if (gen_dist2(atoms[i].p, atoms[j].p) < 0.14)
                gen_splat(vol, atoms[i].p, atoms[j].p, 0.25, 0.02);
    for (int l = 0, c = 0; c < 8; c++)
        if (atoms[c].amp >= 1.0)
            gen_splat(vol, atoms[c].p, atoms[8 + l++].p, 0.25, 0.02);
    for (int i = 12; i + 1 < GEN_ATOMS; i++)
        gen_splat(vol, atoms[i].p, atoms[i + 1].p, 0.25, 0.02);
    for (int l = 8; l < 12; l++) {
        int best = 12;
        for (int i = 13; i < GEN_ATOMS; i++)
            if (gen_dist2(atoms[l].p, atoms[i].p) < gen_dist2(atoms[l].p, atoms[best].p))
                best = i;
        gen_splat(vol, atoms[l].p, atoms[best].p, 0.25, 0.02);
    }
}

/* ---- driver ---- */

static void gen_fill(cv_volume *vol, gen_fn fn, double time) {
    gen_ctx ctx = {fmax(vol->spacing[0], fmax(vol->spacing[1], vol->spacing[2])), time};
    float *d = vol->data;
    for (int z = 0; z < vol->dims[2]; z++)
        for (int y = 0; y < vol->dims[1]; y++)
            for (int x = 0; x < vol->dims[0]; x++) {
                double p[3] = {gen_coord(vol, 0, x), gen_coord(vol, 1, y), gen_coord(vol, 2, z)};
                *d++ = (float)fn(p, &ctx);
            }
}

static void gen_normalise(cv_volume *vol) {
    size_t n = cv_voxel_count(vol->dims, 1);
    float peak = 0;
    for (size_t i = 0; i < n; i++)
        peak = vol->data[i] > peak ? vol->data[i] : peak;
    for (size_t i = 0; i < n && peak > 0; i++)
        vol->data[i] /= peak;
}

static const char *const gen_names[] = {"marschner-lobb", "hipip",        "shockwave",
                                        "skull",          "shock-series", NULL};

const char *const *cv_generator_names(void) {
    return gen_names;
}

int cv_generate(const char *name, const int dims[3], cv_volume *vol, ivr_err *err) {
    return cv_generate_step(name, dims, 0, 1, vol, err);
}

int cv_generator_varies(const char *name) {
    return strcmp(name, "shock-series") == 0;
}

int cv_generate_step(const char *name, const int dims[3], int step, int steps, cv_volume *vol,
                     ivr_err *err) {
    cv_volume_init(vol);
    int which = -1;
    for (int i = 0; gen_names[i]; i++)
        if (strcmp(name, gen_names[i]) == 0)
            which = i;
    if (which < 0)
        return ivr_fail(err,
                        "unknown generator %s (marschner-lobb, hipip, shockwave, skull, "
                        "shock-series)",
                        name);
    if (cv_volume_alloc(vol, dims, err) != 0)
        return -1;
    for (int a = 0; a < 3; a++) {
        vol->spacing[a] = dims[a] > 1 ? 2.0 / (dims[a] - 1) : 1.0;
        vol->origin[a] = dims[a] > 1 ? -1.0 : 0.0;
    }
    vol->type = CV_UINT8;
    vol->unit_range = 1;
    static const gen_fn closed_form[] = {gen_marschner_lobb, NULL, gen_shockwave, gen_skull,
                                         gen_shock_series};
    if (closed_form[which]) {
        gen_fill(vol, closed_form[which], steps > 1 ? (double)step / (steps - 1) : 0.0);
    } else {
        memset(vol->data, 0, cv_voxel_count(dims, 1) * sizeof(float));
        gen_hipip(vol);
        gen_normalise(vol);
    }
    return 0;
}
