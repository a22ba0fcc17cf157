/* The member-lattice filters' names and the opacity filter's choice (see
 * filter.h; docs/design.md: Volume interleaving). */
#include "plan/filter.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Opacity is clamped below 1 so that the extinction stays finite. */
#define FILTER_MAX_ALPHA 0.999999

const char *filter_name(int kind) {
    return kind == FILTER_TENT      ? "tent"
           : kind == FILTER_OPACITY ? "opacity"
           : kind == FILTER_LSQ     ? "lsq"
                                    : "none";
}

void filter_plain(int kind, filter_spec *f) {
    memset(f, 0, sizeof *f);
    f->kind = kind;
}

int filter_opacity_build(const tf_function *tf, double lo, double hi, int entries, double length,
                         ivr_voxel_type mtype, filter_spec *f, ivr_err *err) {
    filter_plain(FILTER_OPACITY, f);
    if (entries < 2 || !(hi > lo) || !(length > 0)) {
        return ivr_fail(err, "internal error: bad opacity filter table (%d entries over %g..%g)",
                        entries, lo, hi);
    }
    f->sigma = malloc(sizeof *f->sigma * (size_t)entries);
    f->trans = malloc(sizeof *f->trans * (size_t)entries);
    f->span_keep = malloc(sizeof *f->span_keep * 2 * (size_t)(entries - 1));
    if (!f->sigma || !f->trans || !f->span_keep) {
        filter_free(f);
        return ivr_fail(err, "out of memory for the opacity filter's tables");
    }
    f->entries = entries;
    f->lo = (float)lo;
    f->scale = (float)((entries - 1) / (hi - lo));
    f->length = (float)length;
    f->round_hi = mtype == IVR_U8 ? 255.0f : mtype == IVR_U16 ? 65535.0f : 0.0f;
    for (int e = 0; e < entries; e++) {
        double rgba[4];
        tf_evaluate(tf, lo + (hi - lo) * e / (entries - 1), rgba);
        double a = rgba[3] < FILTER_MAX_ALPHA ? rgba[3] : FILTER_MAX_ALPHA;
        double sigma = a > 0 ? -log1p(-a) : 0.0;
        f->sigma[e] = (float)sigma;
        f->trans[e] = (float)exp(-length * sigma);
    }
    filter_keep_build(f);
    return 0;
}

/* The margin of filter_keep_build in transmittance: far above expf's error
 * (an ulp or two, < 1.2e-7 below 1) and the rounding of |t - target| and
 * of the float bounds. */
#define FILTER_KEEP_MARGIN 1e-5

/* Bounds on L sigma_mean, rounded inwards to floats, within which expf's
 * target lies within FILTER_KEEP of every transmittance in [tmin, tmax]:
 * target in [tmax - KEEP, tmin + KEEP] (with the margin), that is L
 * sigma_mean in [-log(upper), -log(lower)], no bound where the target's
 * own range 0 < target <= 1 already holds it. An empty pair (lo > hi)
 * where the span is wider than the two ranges' overlap. */
static void filter_keep_bounds(double tmin, double tmax, float *keep_lo, float *keep_hi) {
    double upper = tmin + FILTER_KEEP - FILTER_KEEP_MARGIN;
    double lower = tmax - FILTER_KEEP + FILTER_KEEP_MARGIN;
    double lo = upper >= 1.0 ? 0.0 : -log(upper);
    double hi = lower <= 0.0 ? INFINITY : -log(lower);
    float flo = (float)lo, fhi = (float)hi;
    *keep_lo = (double)flo < lo ? nextafterf(flo, INFINITY) : flo;
    *keep_hi = (double)fhi > hi ? nextafterf(fhi, -INFINITY) : fhi;
}

/* span_keep: span e holds every transmittance the lookup interpolates
 * between entries e and e + 1. */
static void filter_span_build(filter_spec *f) {
    int spans = f->entries - 1;
    for (int e = 0; f->span_keep && e < spans; e++) {
        double a = f->trans[e], b = f->trans[e + 1];
        filter_keep_bounds(a < b ? a : b, a < b ? b : a, &f->span_keep[e],
                           &f->span_keep[spans + e]);
    }
}

void filter_keep_build(filter_spec *f) {
    filter_span_build(f);
    f->keep_direct = filter_sigma_direct(f) != NULL;
    /* An 8-bit value sits on its entry: a span of one transmittance. */
    for (int v = 0; f->keep_direct && v < 256; v++)
        filter_keep_bounds(f->trans[v], f->trans[v], &f->keep[0][v], &f->keep[1][v]);
}

size_t filter_table_bytes(int kind, int entries) {
    return kind == FILTER_OPACITY ? 2 * sizeof(float) * ((size_t)entries + (size_t)(entries - 1))
                                  : 0;
}

void filter_free(filter_spec *f) {
    free(f->sigma);
    free(f->trans);
    free(f->span_keep);
    f->sigma = f->trans = f->span_keep = NULL;
}

/* Table t at value v, linear between entries, clamped outside (NaN: the
 * first entry). */
static float filter_lookup(const filter_spec *f, const float *t, float v) {
    float x = (v - f->lo) * f->scale;
    if (!(x > 0.0f)) {
        return t[0];
    }
    if (x >= (float)(f->entries - 1)) {
        return t[f->entries - 1];
    }
    int e = (int)x;
    float w = x - (float)e;
    float prod = w * (t[e + 1] - t[e]);
    return t[e] + prod;
}

float filter_sigma(const filter_spec *f, float v) {
    return filter_lookup(f, f->sigma, v);
}

const float *filter_sigma_direct(const filter_spec *f) {
    int whole = f->kind == FILTER_OPACITY && f->entries == 256 && f->lo == 0.0f &&
                f->scale == 1.0f && f->round_hi == 255.0f;
    return whole ? f->sigma : NULL;
}

static float filter_stored(const filter_spec *f, float v) {
    return f->round_hi > 0.0f ? filter_round_clamp(v, f->round_hi) : v;
}

float filter_choose(const filter_spec *f, float sigma_mean, float lo, float hi, float own) {
    float prod = f->length * sigma_mean;
    float best = filter_stored(f, own);
    if (f->keep_direct && filter_keeps_direct(f, sigma_mean, best)) /* best: a whole 0 .. 255 */
        return best;
    if (!f->keep_direct && f->span_keep && filter_keeps_span(f, prod, best))
        return best;
    float target = prod == 0.0f ? 1.0f : expf(-prod); /* air: no call, the same float */
    float best_err = fabsf(filter_lookup(f, f->trans, best) - target);
    float span = hi - lo;
    if (best_err <= FILTER_KEEP) {
        return best;
    }
    for (int j = 0; j <= FILTER_CANDIDATES; j++) {
        float step = span * (float)j;
        float c = filter_stored(f, lo + step / (float)FILTER_CANDIDATES);
        float e = fabsf(filter_lookup(f, f->trans, c) - target);
        if (e < best_err) {
            best = c;
            best_err = e;
        }
    }
    return best;
}

/* filter.h: c0 tent(d) + c1
 * (tent(d - s) + tent(d + s)), tent(d) = max(s - |d|, 0), for d = 0 ..
 * 2 s - 1, c0 and c1 the centre and next taps of the inverse Gram matrix
 * of linear interpolation at spacing s, normalised to sum 1. */
void filter_lsq_weights(int s, float *w) {
    double g0 = 0, g1 = 0;
    for (int d = -(s - 1); d <= s - 1; d++) {
        g0 += (1.0 - abs(d) / (double)s) * (1.0 - abs(d) / (double)s);
    }
    for (int d = 1; d < s; d++) {
        g1 += (1.0 - d / (double)s) * (d / (double)s);
    }
    double r = (-g0 + sqrt(g0 * g0 - 4 * g1 * g1)) / (2 * g1);
    double c0 = 1 / (1 + 2 * r), c1 = r / (1 + 2 * r);
    for (int d = 0; d <= 2 * s - 1; d++) {
        double t0 = s - d > 0 ? s - d : 0, t1 = s - abs(d - s) > 0 ? s - abs(d - s) : 0;
        w[d] = (float)(c0 * t0 + c1 * t1);
    }
}
