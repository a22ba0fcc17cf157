/* Per-lane math of the renderers, written once for any packet width
 * (docs/design.md: Performance). The host compiles this file twice: after
 * "#define LANES 1" (plain float/int: the scalar kernels, the slice
 * renderer and the probes) and after "#define LANES n", n = 4, 8 or 16 (the
 * packet ray caster's float_n_ lanes). Each function's name ends in its
 * width (cell_of1, cell_of8, ...). Masks come from comparisons only (1/0 in
 * scalar code, -1/0 in vectors) and are used only with ?: and &, which
 * read them the same way in both.
 *
 * Built with -DVOXEL=uchar|ushort|float (the brick's memory type). */

#ifndef IVR_LANES_ONCE
#define IVR_LANES_ONCE
#ifndef VOXEL
#define VOXEL uchar
#endif
/* The helpers must inline: PoCL passes vector arguments through memory. */
#define IVR_INLINE inline __attribute__((always_inline))
typedef uint __attribute__((aligned(1))) ivr_uint_a1;
#endif

#undef FV
#undef IV
#undef UV
#undef ULV
#undef LANE_FN
#undef IVR_LANES
#undef IVR_LANE
#undef IVR_HW_GATHER
#undef IVR_HALVES
#undef IVR_HALF8

#define IVR_CAT_(a, b) a##b
#define IVR_CAT(a, b) IVR_CAT_(a, b)
#define LANE_FN(name) IVR_CAT(name, LANES)

#if LANES == 1
#define FV float
#define IV int
#define UV uint
#define ULV ulong
#define IVR_LANE(v, n) (v)
#define IVR_LANES(F) F(0)
#else
#define FV IVR_CAT(float, LANES)
#define IV IVR_CAT(int, LANES)
#define UV IVR_CAT(uint, LANES)
#define ULV IVR_CAT(ulong, LANES)
#define IVR_LANE(v, n) ((v).s##n)
#if LANES == 4
#define IVR_LANES(F) F(0), F(1), F(2), F(3)
#elif LANES == 8
#define IVR_LANES(F) F(0), F(1), F(2), F(3), F(4), F(5), F(6), F(7)
#define IVR_HALF8(v, h) (v) /* the 8 lanes of a half: all of them */
#elif LANES == 16
#define IVR_LANES(F)                                                                               \
    F(0), F(1), F(2), F(3), F(4), F(5), F(6), F(7), F(8), F(9), F(a), F(b), F(c), F(d), F(e), F(f)
#define IVR_HALF8(v, h) ((v).h)
#else
#error "LANES must be 1, 4, 8 or 16"
#endif
#endif

#define CONVERT_FV IVR_CAT(convert_, FV)
#define CONVERT_IV IVR_CAT(convert_, IV)
#define CONVERT_UV IVR_CAT(convert_, UV)
#define AS_FV IVR_CAT(as_, FV)
#define AS_IV IVR_CAT(as_, IV)
#define AS_UV IVR_CAT(as_, UV)

/* Gathers: the 32-bit word at byte offset off of each lane (any
 * alignment), a float or a 64-bit word by index. With AVX2 they are the
 * gather instructions (PoCL's LLVM takes a Zen core for a Haswell and
 * builds these from scalar loads instead, ~3 instructions a lane);
 * elsewhere plain loads, which the compiler turns into a gather where the
 * target has a fast one (AVX-512: left to the compiler, as measured there).
 * IVR_NO_HW_GATHER turns them off, for comparisons. */
#if defined(__AVX2__) && !defined(__AVX512F__) && LANES >= 8 && !defined(IVR_NO_HW_GATHER)
#define IVR_HW_GATHER 1
#if LANES == 8
#define IVR_HALVES(F) F(lo)
#else
#define IVR_HALVES(F) F(lo), F(hi)
#endif
#endif

IVR_INLINE UV LANE_FN(gather_word)(__global const uchar *p, IV off) {
#ifdef IVR_HW_GATHER
#define IVR_W(h)                                                                                   \
    as_uint8(__builtin_ia32_gatherd_d256((int8)(0), (__global const int *)p,                       \
                                         as_int8(IVR_HALF8(off, h)), (int8)(-1), 1))
    return (UV)(IVR_HALVES(IVR_W));
#undef IVR_W
#else
#define IVR_W(n) (*(__global const ivr_uint_a1 *)(p + IVR_LANE(off, n)))
    return (UV)(IVR_LANES(IVR_W));
#undef IVR_W
#endif
}

IVR_INLINE FV LANE_FN(gather_float)(__global const float *p, IV i) {
#ifdef IVR_HW_GATHER
#define IVR_W(h)                                                                                   \
    as_float8(__builtin_ia32_gatherd_ps256((float8)(0.0f), p, IVR_HALF8(i, h),                     \
                                           as_float8((int8)(-1)), 4))
    return (FV)(IVR_HALVES(IVR_W));
#undef IVR_W
#else
#define IVR_W(n) p[IVR_LANE(i, n)]
    return (FV)(IVR_LANES(IVR_W));
#undef IVR_W
#endif
}

IVR_INLINE ULV LANE_FN(gather_ulong)(__global const ulong *p, IV i) {
#ifdef IVR_HW_GATHER
#define IVR_Q(v)                                                                                   \
    as_ulong4(__builtin_ia32_gatherd_q256((long4)(0), (__global const long *)p, v, (long4)(-1), 8))
#define IVR_W(h) IVR_Q(IVR_HALF8(i, h).lo), IVR_Q(IVR_HALF8(i, h).hi)
    return (ULV)(IVR_HALVES(IVR_W));
#undef IVR_W
#undef IVR_Q
#else
#define IVR_W(n) p[IVR_LANE(i, n)]
    return (ULV)(IVR_LANES(IVR_W));
#undef IVR_W
#endif
}

/* q clamped to [lo, hi] by plain comparisons, a NaN to lo: what clamp()
 * gives for these operands, as two min/max instructions; PoCL's clamp()
 * adds a blend per bound for its NaN rules. */
IVR_INLINE FV LANE_FN(clamp_to)(FV q, float lo, float hi) {
    q = q > lo ? q : (FV)(lo);
    return q < hi ? q : (FV)(hi);
}

#if LANES > 1
/* Whether any lane of mask m is set: the sign bits of the OR of its halves
 * (one movemask with AVX). PoCL's any() tests the lanes one by one, with a
 * branch each. */
IVR_INLINE int LANE_FN(any_set)(IV m) {
#if LANES == 16
    int8 h = m.lo | m.hi;
#elif LANES == 8
    int8 h = m;
#endif
#if LANES >= 8 && defined(__AVX__)
    return __builtin_ia32_movmskps256(as_float8(h)) != 0;
#else
#if LANES >= 8
    int4 q = h.lo | h.hi;
#else
    int4 q = m;
#endif
    int2 d = q.lo | q.hi;
    return (d.x | d.y) < 0;
#endif
}
#endif

/* Lower corner of the trilinear cell of lattice coordinate q along an axis
 * of d points (clamped to the brick) and the fraction inside it. Clamping
 * first keeps a tiny negative coordinate at box entry from reading out of
 * bounds, and makes truncation the floor (PoCL builds floor() from a
 * truncation and a fix-up). */
IVR_INLINE IV LANE_FN(cell_of)(FV q, int d, FV *frac) {
    float hi = (float)max(d - 1, 0);
    q = LANE_FN(clamp_to)(q, 0.0f, hi);
    IV i = CONVERT_IV(q);
    i = min(i, max(d - 2, 0));
    *frac = q - CONVERT_FV(i);
    return i;
}

/* The transfer function: entry e holds the colour at value lo + e / scale;
 * linear between entries, clamped outside. render.c lays the table out in
 * pairs, 8 floats per entry (a_e, a_e+1, r_e, r_e+1, g_e, g_e+1, b_e,
 * b_e+1), so that a lane's opacity is one 64-bit read and its colour, read
 * only where the opacity is not 0, three more. */
#ifdef __ENDIAN_LITTLE__
#define IVR_FIRST(w) AS_FV(CONVERT_UV(w))
#define IVR_SECOND(w) AS_FV(CONVERT_UV((w) >> 32))
#else
#define IVR_FIRST(w) AS_FV(CONVERT_UV((w) >> 32))
#define IVR_SECOND(w) AS_FV(CONVERT_UV(w))
#endif

/* Pair p (0 opacity, 1..3 colour) of entries e, e+1, interpolated at f. */
IVR_INLINE FV LANE_FN(tf_pair)(__global const float *table, IV e, int p, FV f) {
    ULV w = LANE_FN(gather_ulong)((__global const ulong *)table, e * 4 + p);
    FV v0 = IVR_FIRST(w), v1 = IVR_SECOND(w);
    return v0 + f * (v1 - v0);
}

/* The opacity at value; the entry and fraction for tf_colour in *e, *f. */
IVR_INLINE FV LANE_FN(tf_alpha)(__global const float *table, ivr_tf_params tf, FV value, IV *e,
                                FV *f) {
    FV x = LANE_FN(clamp_to)((value - tf.lo) * tf.scale, 0.0f, (float)(tf.entries - 1));
    *e = min(CONVERT_IV(x), tf.entries - 2);
    *f = x - CONVERT_FV(*e);
    return LANE_FN(tf_pair)(table, *e, 0, *f);
}

IVR_INLINE void LANE_FN(tf_colour)(__global const float *table, IV e, FV f, FV *r, FV *g, FV *b) {
    *r = LANE_FN(tf_pair)(table, e, 1, f);
    *g = LANE_FN(tf_pair)(table, e, 2, f);
    *b = LANE_FN(tf_pair)(table, e, 3, f);
}
#undef IVR_FIRST
#undef IVR_SECOND

/* x^p for the specular term (x >= 0, p >= 0): repeated squaring for a whole
 * p (the usual case), else exp2(p*log2(x)). PoCL's pow() costs ~12 ns a
 * call, more than a whole sample. */
IVR_INLINE FV LANE_FN(spec_pow)(FV x, float p) {
    if (p == floor(p) && p >= 0.0f && p <= 16777216.0f) {
        FV r = 1.0f, b = x;
        for (int n = (int)p; n; n >>= 1) {
            if (n & 1)
                r *= b;
            b *= b;
        }
        return r;
    }
    return exp2(p * log2(x));
}

/* Two-sided Blinn-Phong with a headlight (light and viewer along -d, so the
 * half vector is the light vector) on gradient g; shading = (ka, kd, ks,
 * power). The length and the dot product are not contracted, so every width
 * rounds them alike. */
IVR_INLINE void LANE_FN(shade)(FV *r, FV *g, FV *b, FV gx, FV gy, FV gz, FV dx, FV dy, FV dz,
                               float4 shading) {
    FV len, ndl;
    {
#pragma OPENCL FP_CONTRACT OFF
        len = sqrt(gx * gx + gy * gy + gz * gz);
        ndl = fabs(gx * dx + gy * dy + gz * dz) / len;
    }
    FV spec = ndl > 0.0f ? shading.z * LANE_FN(spec_pow)(ndl, shading.w) : (FV)(0.0f);
    FV lit = shading.x + shading.y * ndl;
    float flat_k = shading.x + shading.y;
    IV flat = len <= 1e-12f;
    *r = flat ? *r * flat_k : *r * lit + spec;
    *g = flat ? *g * flat_k : *g * lit + spec;
    *b = flat ? *b * flat_k : *b * lit + spec;
}

/* Exit distance of the ray ro + t*d (inverse direction ir) from the box
 * [lo, hi]. */
IVR_INLINE FV LANE_FN(box_exit)(FV rox, FV roy, FV roz, FV irx, FV iry, FV irz, FV lox, FV loy,
                                FV loz, FV hix, FV hiy, FV hiz) {
    FV tx = fmax((lox - rox) * irx, (hix - rox) * irx);
    FV ty = fmax((loy - roy) * iry, (hiy - roy) * iry);
    FV tz = fmax((loz - roz) * irz, (hiz - roz) * irz);
    return fmin(fmin(tx, ty), tz);
}
