/* The roofline's device microbenchmarks (docs/benchmarks.md: Roofline):
 * what one ray-casting sample costs at best on this OpenCL device, built by
 * the same compiler as ivr's kernels and in the same 16-lane packets. Not
 * part of ivr (nothing embeds this file); tools/roofline/roofline.c runs it.
 *
 * A work item is a packet of 4 x 4 rays marching a fixed number of steps
 * through a uint8 brick that fits the cache, every step a sample: no
 * empty-space test, no early termination, no bound tests (the host keeps
 * the rays inside). A sample is the trilinear interpolant of its cell's 8
 * corners, read as 4 unaligned 32-bit words (a row's x-neighbours share a
 * word, as in ivr), then 7 lerps.
 *   roofline_gather:    the samples alone, summed per ray;
 *   roofline_composite: the same, then the transfer function (256 RGBA
 *     float entries in ivr's pair layout, linear between entries: 4 64-bit
 *     reads a sample) and front-to-back compositing. */

#define FV float16
#define IV int16
#define UV uint16
/* The helpers must inline (PoCL passes vector arguments through memory). */
#define ROOF_INLINE inline __attribute__((always_inline))
typedef uint __attribute__((aligned(1))) roof_uint_a1;
typedef ulong __attribute__((aligned(4))) roof_ulong_a4;
#define ROOF_LANES(F)                                                                              \
    F(0), F(1), F(2), F(3), F(4), F(5), F(6), F(7), F(8), F(9), F(a), F(b), F(c), F(d), F(e), F(f)

/* With AVX2 only, PoCL's LLVM builds gathers from scalar loads; ivr uses
 * the gather instructions there (kernels/lanes.cl), and so does this. */
#if defined(__AVX2__) && !defined(__AVX512F__)
#define ROOF_HW_GATHER 1
#endif

ROOF_INLINE UV roof_word(__global const uchar *p, IV off) {
#ifdef ROOF_HW_GATHER
#define ROOF_W(h)                                                                                  \
    as_uint8(__builtin_ia32_gatherd_d256((int8)(0), (__global const int *)p, as_int8(off.h),       \
                                         (int8)(-1), 1))
    return (UV)(ROOF_W(lo), ROOF_W(hi));
#undef ROOF_W
#else
#define ROOF_W(n) (*(__global const roof_uint_a1 *)(p + off.s##n))
    return (UV)(ROOF_LANES(ROOF_W));
#undef ROOF_W
#endif
}

ROOF_INLINE ulong16 roof_pair(__global const ulong *p, IV i) {
#ifdef ROOF_HW_GATHER
#define ROOF_Q(v)                                                                                  \
    as_ulong4(__builtin_ia32_gatherd_q256((long4)(0), (__global const long *)p, v, (long4)(-1), 8))
    return (ulong16)(ROOF_Q(i.lo.lo), ROOF_Q(i.lo.hi), ROOF_Q(i.hi.lo), ROOF_Q(i.hi.hi));
#undef ROOF_Q
#else
#define ROOF_W(n) p[i.s##n]
    return (ulong16)(ROOF_LANES(ROOF_W));
#undef ROOF_W
#endif
}

/* The lower corner along an axis of d points and the fraction: q clamped
 * to [0, d - 1], truncated, at most d - 2. */
ROOF_INLINE IV roof_cell(FV q, int d, FV *frac) {
    q = q > 0.0f ? q : (FV)(0.0f);
    q = q < (float)(d - 1) ? q : (FV)((float)(d - 1));
    IV i = min(convert_int16(q), d - 2);
    *frac = q - convert_float16(i);
    return i;
}

ROOF_INLINE FV roof_byte(UV w, uint k) {
    return convert_float16((w >> (8u * k)) & 0xffu);
}

/* The trilinear sample at voxel coordinates (qx, qy, qz). */
ROOF_INLINE FV roof_sample(__global const uchar *vol, int4 dims, FV qx, FV qy, FV qz) {
    FV fx, fy, fz;
    IV ix = roof_cell(qx, dims.x, &fx), iy = roof_cell(qy, dims.y, &fy);
    IV iz = roof_cell(qz, dims.z, &fz);
    int slice = dims.x * dims.y;
    IV base = (iz * dims.y + iy) * dims.x + ix;
    UV w00 = roof_word(vol, base), w10 = roof_word(vol, base + dims.x);
    UV w01 = roof_word(vol, base + slice), w11 = roof_word(vol, base + slice + dims.x);
    FV a, b;
    a = roof_byte(w00, 0), b = roof_byte(w00, 1);
    FV l00 = a + fx * (b - a);
    a = roof_byte(w10, 0), b = roof_byte(w10, 1);
    FV l10 = a + fx * (b - a);
    a = roof_byte(w01, 0), b = roof_byte(w01, 1);
    FV l01 = a + fx * (b - a);
    a = roof_byte(w11, 0), b = roof_byte(w11, 1);
    FV l11 = a + fx * (b - a);
    FV m0 = l00 + fy * (l10 - l00), m1 = l01 + fy * (l11 - l01);
    return m0 + fz * (m1 - m0);
}

/* Ray (u, v) of an nu x nv grid starts at (u * ray.x, v * ray.y, 0) and
 * moves by dir.xyz a step (voxel units); dir.w unused. */
#define ROOF_ARGS                                                                                  \
    __global const uchar *vol, int4 dims, float4 ray, float4 dir, int steps, int nu
#define ROOF_LANE_U (FV)(0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3)
#define ROOF_LANE_V (FV)(0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3)

/* The out index of each lane of the packet at (gu, gv). */
ROOF_INLINE void roof_store(__global float *out, int nu, int gu, int gv, int comp, int c, FV v) {
    float a[16];
    vstore16(v, 0, a);
    for (int l = 0; l < 16; l++) {
        size_t ray = (size_t)(4 * gv + l / 4) * nu + 4 * gu + l % 4;
        out[ray * comp + c] = a[l];
    }
}

__kernel void roofline_gather(ROOF_ARGS, __global float *out) {
    int gu = (int)get_global_id(0), gv = (int)get_global_id(1);
    FV sx = (4.0f * gu + ROOF_LANE_U) * ray.x, sy = (4.0f * gv + ROOF_LANE_V) * ray.y;
    FV sum = 0.0f;
    for (int k = 0; k < steps; k++) {
        float t = (float)k;
        sum += roof_sample(vol, dims, sx + t * dir.x, sy + t * dir.y, (FV)(t * dir.z));
    }
    roof_store(out, nu, gu, gv, 1, 0, sum);
}

/* Entry e's pair p (0 opacity, 1..3 red, green, blue) at fraction f:
 * table[8e + 2p], table[8e + 2p + 1] are the values at entries e, e + 1. */
ROOF_INLINE FV roof_tf(__global const float *table, IV e, int p, FV f) {
    ulong16 w = roof_pair((__global const ulong *)table, e * 4 + p);
    FV v0 = as_float16(convert_uint16(w)), v1 = as_float16(convert_uint16(w >> 32));
    return v0 + f * (v1 - v0);
}

__kernel void roofline_composite(ROOF_ARGS, __global const float *table, __global float *out) {
    int gu = (int)get_global_id(0), gv = (int)get_global_id(1);
    FV sx = (4.0f * gu + ROOF_LANE_U) * ray.x, sy = (4.0f * gv + ROOF_LANE_V) * ray.y;
    FV acc_r = 0.0f, acc_g = 0.0f, acc_b = 0.0f, acc_a = 0.0f;
    for (int k = 0; k < steps; k++) {
        float t = (float)k;
        FV value = roof_sample(vol, dims, sx + t * dir.x, sy + t * dir.y, (FV)(t * dir.z));
        /* value is in [0, 255]: entry e in [0, 254], f in [0, 1]. */
        IV e = min(convert_int16(value), 254);
        FV f = value - convert_float16(e);
        FV a = roof_tf(table, e, 0, f);
        FV w = (1.0f - acc_a) * a;
        acc_r += w * roof_tf(table, e, 1, f);
        acc_g += w * roof_tf(table, e, 2, f);
        acc_b += w * roof_tf(table, e, 3, f);
        acc_a += w;
    }
    roof_store(out, nu, gu, gv, 4, 0, acc_r);
    roof_store(out, nu, gu, gv, 4, 1, acc_g);
    roof_store(out, nu, gu, gv, 4, 2, acc_b);
    roof_store(out, nu, gu, gv, 4, 3, acc_a);
}
