/* The member-lattice filters (docs/design.md: Volume interleaving): what a
 * lattice point keeps of the source voxels in its window. `tent` and `none`
 * are the paper's; `opacity` keeps what the transfer function shows: a
 * lattice point keeps its own value unless that value's transmittance over
 * the lattice spacing is more than FILTER_KEEP from the transmittance of the
 * window's tent-filtered extinction; then it takes, among its own value and
 * values spread between the window's minimum and maximum, the one whose
 * transmittance is closest. Pure: neither MPI nor OpenCL.
 *
 * The extinction of a value is sigma = -ln(1 - a) for the transfer
 * function's opacity a at the opacity unit distance, so that a tent of sigma
 * keeps the optical depth along any ray through the window (the tent's
 * weights are a partition of unity and the renderer interpolates linearly);
 * the chosen value keeps that depth over L opacity units, the lattice's
 * largest stride in voxels. Candidates are the window's own value first,
 * then lo + (hi - lo) j / FILTER_CANDIDATES for j = 0 .. FILTER_CANDIDATES
 * (lo, hi the window's minimum and maximum), rounded to the stored type; a
 * later candidate wins only if strictly closer, so ties keep the own value.
 * FILTER_KEEP (0.1) was chosen on the measurements of docs/paper.md: 0 wins
 * more on thin opaque structures (a head CT: +3.5 to +4.9 dB over `none`)
 * but loses up to 5 dB on smooth semi-transparent volumes. */
#ifndef IVR_FILTER_H
#define IVR_FILTER_H

#include "error.h"
#include "tf.h"
#include "volume.h"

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
} filter_spec;

/* A spec for tent or none: nothing to build. */
void filter_plain(int kind, filter_spec *f);

/* The opacity filter's tables for tf over [lo, hi] (the render table's
 * span), L = stride * spacing / unit opacity units, values stored as mtype. */
int filter_opacity_build(const tf_function *tf, double lo, double hi, int entries, double length,
                         ivr_voxel_type mtype, filter_spec *f, ivr_err *err);
void filter_free(filter_spec *f);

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

/* The value a lattice point keeps: sigma_mean is the tent of the window's
 * extinction, lo and hi its extreme values, own the lattice point's voxel. */
float filter_choose(const filter_spec *f, float sigma_mean, float lo, float hi, float own);

#endif
