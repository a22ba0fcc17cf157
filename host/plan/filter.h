/* The member-lattice filters (docs/design.md: Volume interleaving): what a
 * lattice point keeps of the source voxels in its window (2 s - 1 voxels
 * along each interleaved axis of stride s). `tent` and `none` are the
 * paper's. `lsq` fits the member's lattice to the voxels: the least-squares
 * fit of the renderer's linear interpolation between lattice points,
 * approximated by a kernel of reach 2 s - 1 (the tent followed by the
 * inverse Gram matrix's centre and next taps, filter_lsq_weights), clamped to the
 * window's minimum and maximum. `opacity` (the default) keeps what the
 * transfer function shows: it takes lsq's value unless that value's
 * transmittance over the lattice spacing is more than FILTER_KEEP from the
 * transmittance of the window's tent-filtered extinction; then it takes,
 * among lsq's value and values spread between the window's minimum and
 * maximum, the one whose transmittance is closest. Pure: neither MPI nor
 * OpenCL.
 *
 * The extinction of a value is sigma = -ln(1 - a) for the transfer
 * function's opacity a at the opacity unit distance, so that a tent of sigma
 * keeps the optical depth along any ray through the window (the tent's
 * weights are a partition of unity and the renderer interpolates linearly);
 * the chosen value keeps that depth over L opacity units, the lattice's
 * largest stride in voxels. Candidates are lsq's value first, then lo + (hi
 * - lo) j / FILTER_CANDIDATES for j = 0 .. FILTER_CANDIDATES (lo, hi the
 * window's minimum and maximum), rounded to the stored type; a later
 * candidate wins only if strictly closer. FILTER_KEEP (0.5) was chosen on
 * the measurements of docs/paper.md: the rescue then acts only where a thin
 * opaque structure falls between lattice points (plates: +5 to +6.6 dB over
 * lsq) and leaves lsq's images on the other volumes; 0.1, or the voxel's own
 * value instead of lsq's, lost up to 5 dB on smooth semi-transparent data. */
#ifndef IVR_FILTER_H
#define IVR_FILTER_H

#include "base/error.h"
#include "input/tf.h"
#include "input/volume.h"

typedef enum { FILTER_NONE = 0, FILTER_TENT = 1, FILTER_OPACITY = 2, FILTER_LSQ = 3 } filter_kind;

#define FILTER_CANDIDATES 16
#define FILTER_KEEP 0.5f

const char *filter_name(int kind); /* "none", "tent", "opacity", "lsq" */

/* What the opacity filter needs at load time: extinction and transmittance
 * tables over the render table's span (256 entries over 0..255 for 8-bit
 * data, 4096 over the control points otherwise), the transmittance length L
 * and how stored values round (hi of the integer type, 0 for float). */
typedef struct {
    int kind;
    int entries;
    float lo, scale; /* entry of value v: (v - lo) * scale, clamped */
    float length;    /* L in opacity units */
    float round_hi;  /* 255, 65535, or 0: float voxels are not rounded */
    float *sigma;    /* entries: extinction per opacity unit */
    float *trans;    /* entries: exp(-L sigma) */
    /* 8-bit voxels (filter_sigma_direct): value v is kept without expf
     * where L sigma_mean lies in [keep[0][v], keep[1][v]] (filter_keep_build). */
    int keep_direct;
    float keep[2][256];
    /* Other voxels: a value whose table position lies between entries e and
     * e + 1 (clamped to the first and last span) is kept without expf where
     * L sigma_mean lies in [span_keep[e], span_keep[entries - 1 + e]]:
     * bounds that hold for any transmittance between the two entries'. */
    float *span_keep; /* 2 (entries - 1) floats, or NULL */
} filter_spec;

/* The bytes filter_opacity_build allocates for `entries` (the extinction
 * and transmittance tables), 0 for the other kinds (memory model,
 * host/run/memory.h). */
size_t filter_table_bytes(int kind, int entries);

/* A spec for tent or none: nothing to build. */
void filter_plain(int kind, filter_spec *f);

/* The opacity filter's tables for tf over [lo, hi] (the render table's
 * span), L = stride * spacing / unit opacity units, values stored as mtype. */
int filter_opacity_build(const tf_function *tf, double lo, double hi, int entries, double length,
                         ivr_voxel_type mtype, filter_spec *f, ivr_err *err);
void filter_free(filter_spec *f);

/* The bounds of filter_spec.keep from the current transmittance table
 * (filter_opacity_build calls it; call it again after changing trans):
 * where L sigma_mean is inside them, expf's target is certainly within
 * FILTER_KEEP of the stored value's transmittance (with a margin that
 * covers expf's and the subtraction's rounding), so filter_choose keeps
 * the value as it would with expf, without calling it; elsewhere it takes
 * the full path. The same results bit for bit, a table over the transfer
 * function instead of expf per held point. The same for span_keep, where
 * it is allocated. */
void filter_keep_build(filter_spec *f);

/* For a spec with keep_direct: whether filter_choose keeps the stored
 * value `stored` (a whole 0 .. 255) at sigma_mean by the bounds alone
 * (then it returns `stored`); inline, so that the load's loop over a plane
 * calls filter_choose only where it must. */
static inline int filter_keeps_direct(const filter_spec *f, float sigma_mean, float stored) {
    float prod = f->length * sigma_mean;
    int v = (int)stored;
    return prod >= f->keep[0][v] && prod <= f->keep[1][v];
}

/* For a spec with span_keep: whether filter_choose keeps the stored value
 * `stored` at prod = L sigma_mean by the span's bounds alone. */
static inline int filter_keeps_span(const filter_spec *f, float prod, float stored) {
    float x = (stored - f->lo) * f->scale;
    int last = f->entries - 2;
    int e = !(x > 0.0f) ? 0 : x >= (float)last ? last : (int)x;
    return prod >= f->span_keep[e] && prod <= f->span_keep[last + 1 + e];
}

/* fminf(fmaxf(roundf(v), 0), hi) for an integer hi < 2^23, without the
 * library calls (they dominated the load): NaN, negative and zero give 0,
 * v >= hi gives hi, otherwise roundf's half-away-from-zero by the exact
 * fraction v - trunc(v). How the load stores filtered integer voxels. */
static inline float filter_round_clamp(float v, float hi) {
    if (!(v > 0.0f)) {
        return 0.0f;
    }
    if (v >= hi) {
        return hi;
    }
    float t = (float)(int)v;
    return v - t >= 0.5f ? t + 1.0f : t;
}

/* Extinction of value v (linear between entries, clamped outside). */
float filter_sigma(const filter_spec *f, float v);

/* For 8-bit voxels: the table whose entry v is filter_sigma(f, v) for every
 * stored value v = 0 .. 255 (256 entries over 0 .. 255, so no entry is
 * interpolated), or NULL for any other spec. */
const float *filter_sigma_direct(const filter_spec *f);

/* The value a lattice point keeps: sigma_mean is the tent of the window's
 * extinction, lo and hi its extreme values, own the value kept unless its
 * transmittance is off (lsq's). */
float filter_choose(const filter_spec *f, float sigma_mean, float lo, float hi, float own);

/* lsq's kernel along an axis of stride s > 1: w[d] for d = 0 .. 2 s - 1,
 * c0 tent(d) + c1 (tent(d - s) + tent(d + s)) with tent(d) = max(s - |d|,
 * 0), c0 and c1 the centre and next taps of the inverse Gram matrix of
 * linear interpolation at spacing s, normalised to sum 1. */
void filter_lsq_weights(int s, float *w);

#endif
