/* Per-lane math of the renderers, written once for any packet width
 * (docs/design.md: Performance). The host compiles this file twice: after
 * "#define LANES 1" (plain float/int: the scalar kernels and the probes)
 * and after "#define LANES n", n = 4, 8 or 16 (the packet kernels'
 * float_n_ lanes). Each function's name ends in its width (cell_of1,
 * cell_of8, ...). Masks come from comparisons only (1/0 in scalar code, -1/0
 * in vectors) and are used only with ?:, & and any_set, which read them
 * the same way in both. Voxel indices are XV (per lane) and XS (one for
 * all): long in scalar code (any brick), int in packets (the kernels keep
 * packets to bricks of < 2^31 bytes).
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
typedef ulong __attribute__((aligned(4))) ivr_ulong_a4;

/* Component a (0 x, 1 y, 2 z) of v. */
inline float ivr_component(float4 v, int a) {
    return a == 0 ? v.x : a == 1 ? v.y : v.z;
}
inline int ivr_icomponent(int4 v, int a) {
    return a == 0 ? v.x : a == 1 ? v.y : v.z;
}

/* The slice renderer stops a pixel once it is opaque to 1/1024 (what lies
 * behind changes no 8-bit value by more than one, so bricks composite as
 * one). */
#define SLICES_OPAQUE (1.0f - 1.0f / 1024.0f)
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
#undef XV
#undef XS
#undef CONVERT_XV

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
#define XV long
#define XS long
#define CONVERT_XV(x) ((long)(x))
#else
#define FV IVR_CAT(float, LANES)
#define IV IVR_CAT(int, LANES)
#define UV IVR_CAT(uint, LANES)
#define ULV IVR_CAT(ulong, LANES)
#define IVR_LANE(v, n) ((v).s##n)
#define XV IV
#define XS int
#define CONVERT_XV(x) (x)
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

IVR_INLINE UV LANE_FN(gather_word)(__global const uchar *p, XV off) {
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

IVR_INLINE FV LANE_FN(gather_float)(__global const float *p, XV i) {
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

/* Whether any lane of mask m is set: the sign bits of the OR of its halves
 * (one movemask with AVX). PoCL's any() tests the lanes one by one, with a
 * branch each. */
IVR_INLINE int LANE_FN(any_set)(IV m) {
#if LANES == 1
    return m != 0;
#else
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
#endif
}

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
/* The two 32-bit halves of each lane's 64-bit word w, as floats: *first
 * the one at the lower address. With clang (PoCL's compiler) each is one
 * two-source shuffle of w's 32-bit words (vpermt2d on AVX-512); narrowing
 * each half instead costs PoCL's LLVM two moves, a shift and an insert a
 * half (docs/design.md: Performance). */
#if defined(__ENDIAN_LITTLE__)
#define IVR_LOW_FIRST 1
#else
#define IVR_LOW_FIRST 0
#endif
#if defined(__clang__) && LANES == 16
#define IVR_EVEN(a, b)                                                                             \
    __builtin_shufflevector(a, b, 0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30)
#define IVR_ODD(a, b)                                                                              \
    __builtin_shufflevector(a, b, 1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31)
#define IVR_WORDS_A(w) as_uint16((w).lo)
#define IVR_WORDS_B(w) as_uint16((w).hi)
#elif defined(__clang__) && LANES == 8
#define IVR_EVEN(a, b) __builtin_shufflevector(a, b, 0, 2, 4, 6, 8, 10, 12, 14)
#define IVR_ODD(a, b) __builtin_shufflevector(a, b, 1, 3, 5, 7, 9, 11, 13, 15)
#define IVR_WORDS_A(w) as_uint16(w)
#define IVR_WORDS_B(w) as_uint16(w)
#elif defined(__clang__) && LANES == 4
#define IVR_EVEN(a, b) __builtin_shufflevector(a, b, 0, 2, 4, 6)
#define IVR_ODD(a, b) __builtin_shufflevector(a, b, 1, 3, 5, 7)
#define IVR_WORDS_A(w) as_uint8(w)
#define IVR_WORDS_B(w) as_uint8(w)
#endif
IVR_INLINE void LANE_FN(split_words)(ULV w, FV *first, FV *second) {
#ifdef IVR_EVEN
    UV lo = IVR_EVEN(IVR_WORDS_A(w), IVR_WORDS_B(w)), hi = IVR_ODD(IVR_WORDS_A(w), IVR_WORDS_B(w));
#else
    UV lo = CONVERT_UV(w), hi = CONVERT_UV(w >> 32);
#endif
    *first = AS_FV(IVR_LOW_FIRST ? lo : hi);
    *second = AS_FV(IVR_LOW_FIRST ? hi : lo);
}
#undef IVR_EVEN
#undef IVR_ODD
#undef IVR_WORDS_A
#undef IVR_WORDS_B
#undef IVR_LOW_FIRST

/* Pair p (0 opacity, 1..3 colour) of entries e, e+1, interpolated at f. */
IVR_INLINE FV LANE_FN(tf_pair)(__global const float *table, IV e, int p, FV f) {
    FV v0, v1;
    LANE_FN(split_words)(LANE_FN(gather_ulong)((__global const ulong *)table, e * 4 + p), &v0, &v1);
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

/* Pre-integrated classification (docs/design.md: Pre-integrated
 * classification): the segment from value front to value back, bilinear
 * between the nodes of the table that follows the render table
 * (kernels/params.h), laid out as the render table in pairs along the back
 * value: node (i, j) holds (a, r, g, b of (i, j) and (i, j+1)). */
IVR_INLINE FV LANE_FN(pre_coord)(ivr_tf_params tf, FV value, IV *i) {
    FV x = LANE_FN(clamp_to)((value - tf.lo) * tf.pre_scale, 0.0f, (float)(tf.pre_entries - 1));
    *i = min(CONVERT_IV(x), tf.pre_entries - 2);
    return x - CONVERT_FV(*i);
}

/* The segment's opacity; its node and fractions for pre_colour. The front
 * value's nearest row is read first: its opacity pair's first value
 * carries in its sign bit whether a neighbouring row is not transparent
 * there (render.c: render_pre_pairs), so where that row is transparent
 * and the bit clear the bilinear opacity is exactly 0 and the other row
 * is not read (docs/design.md: Pre-integrated classification). */
IVR_INLINE FV LANE_FN(pre_alpha)(__global const float *table, ivr_tf_params tf, FV front, FV back,
                                 IV *node, FV *fi, FV *fj) {
    __global const float *pre = table + 8 * tf.entries;
    IV i, j;
    *fi = LANE_FN(pre_coord)(tf, front, &i);
    *fj = LANE_FN(pre_coord)(tf, back, &j);
    IV base = i * tf.pre_entries + j;
    IV upper = *fi >= 0.5f; /* the nearest row is i + 1 */
    IV near = upper ? base + tf.pre_entries : base;
    *node = near;
    FV v0, v1;
    LANE_FN(split_words)(LANE_FN(gather_ulong)((__global const ulong *)pre, near * 4), &v0, &v1);
    IV first = AS_IV(v0);
    v0 = AS_FV(first & 0x7fffffff);
    FV rn = v0 + *fj * (v1 - v0);
    IV flagged = first < 0;
    IV need = flagged | (rn != 0.0f);
    if (!LANE_FN(any_set)(need))
        return (FV)(0.0f);
    /* The other row's first opacity carries its own bit, cleared here too. */
    FV o0, o1;
    LANE_FN(split_words)(LANE_FN(gather_ulong)((__global const ulong *)pre,
                                               (upper ? base : base + tf.pre_entries) * 4),
                         &o0, &o1);
    o0 = AS_FV(AS_IV(o0) & 0x7fffffff);
    FV ro = o0 + *fj * (o1 - o0);
    FV r0 = upper ? ro : rn, r1 = upper ? rn : ro;
    FV a = r0 + *fi * (r1 - r0);
    return need ? a : (FV)(0.0f);
}

/* The segment's colour at the front value's nearest row (pre_alpha's
 * node), linear along the back value: the colour, a sigma-weighted mean,
 * is smooth along the front value (docs/design.md: Pre-integrated
 * classification). */
IVR_INLINE void LANE_FN(pre_colour)(__global const float *table, ivr_tf_params tf, IV node, FV fj,
                                    FV *r, FV *g, FV *b) {
    __global const float *pre = table + 8 * tf.entries;
    *r = LANE_FN(tf_pair)(pre, node, 1, fj);
    *g = LANE_FN(tf_pair)(pre, node, 2, fj);
    *b = LANE_FN(tf_pair)(pre, node, 3, fj);
}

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
    IV flat = len <= 1e-12f;
    /* A flat sample: r * (ka + kd) + 0, the same bits as r * (ka + kd). */
    FV lit = flat ? (FV)(shading.x + shading.y) : shading.x + shading.y * ndl;
    spec = AS_FV(AS_IV(spec) & ~flat);
    *r = *r * lit + spec;
    *g = *g * lit + spec;
    *b = *b * lit + spec;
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

/* ---- Voxels and the empty-space grid ---- */

/* Bit offset of item o (of `bits` bits) in a word read from memory. */
#undef IVR_ITEM_SHIFT
#ifdef __ENDIAN_LITTLE__
#define IVR_ITEM_SHIFT(o, bits, items) (AS_UV(o) * (bits))
#else
#define IVR_ITEM_SHIFT(o, bits, items) (AS_UV((items)-1 - (o)) * (bits))
#endif

/* Voxels idx and idx + d1 (d1 = 0 or 1, idx + d1 < n, the brick's voxel
 * count) of each lane as floats, in one read where they share a 32-bit
 * word: the word of 8-bit data from min(idx, n - 4) on, of 16-bit data from
 * min(idx, n - 2) on, so that it stays inside the buffer; voxel by voxel in
 * a brick of fewer than 4. */
IVR_INLINE void LANE_FN(voxel_pair)(__global const VOXEL *vol, XS n, XV idx, IV d1, FV *a, FV *b) {
    __global const uchar *bytes = (__global const uchar *)vol;
    if (n < 4) {
#define IVR_W(k) (float)vol[IVR_LANE(idx, k)]
        *a = (FV)(IVR_LANES(IVR_W));
#undef IVR_W
#define IVR_W(k) (float)vol[IVR_LANE(idx, k) + IVR_LANE(d1, k)]
        *b = (FV)(IVR_LANES(IVR_W));
#undef IVR_W
    } else if (sizeof(VOXEL) == 4) {
        __global const float *f = (__global const float *)vol;
        *a = LANE_FN(gather_float)(f, idx);
        *b = LANE_FN(gather_float)(f, idx + CONVERT_XV(d1));
    } else if (sizeof(VOXEL) == 2) {
        XV base = min(idx, n - 2);
        IV o = (IV)(idx - base);
        UV w = LANE_FN(gather_word)(bytes, base * 2);
        *a = CONVERT_FV((w >> IVR_ITEM_SHIFT(o, 16u, 2)) & 0xffffu);
        *b = CONVERT_FV((w >> IVR_ITEM_SHIFT(o + d1, 16u, 2)) & 0xffffu);
    } else {
        XV base = min(idx, n - 4);
        IV o = (IV)(idx - base);
        UV w = LANE_FN(gather_word)(bytes, base);
        *a = CONVERT_FV((w >> IVR_ITEM_SHIFT(o, 8u, 4)) & 0xffu);
        *b = CONVERT_FV((w >> IVR_ITEM_SHIFT(o + d1, 8u, 4)) & 0xffu);
    }
}

/* Occupancy byte of block index bi per lane, read as words that stay inside
 * the grid (it has at least 4 bytes) so no padding is needed. */
IVR_INLINE IV LANE_FN(occupancy_of)(__global const uchar *occupancy, int blocks, IV bi) {
#if LANES == 1
    return occupancy[bi];
#else
    if (blocks < 4) {
#define IVR_W(n) (int)occupancy[IVR_LANE(bi, n)]
        return (IV)(IVR_LANES(IVR_W));
#undef IVR_W
    }
    IV base = min(bi, blocks - 4);
    UV w = LANE_FN(gather_word)(occupancy, base);
    return AS_IV((w >> IVR_ITEM_SHIFT(bi - base, 8u, 4)) & 0xffu);
#endif
}

/* ---- The packed gradient buffer (host/render/gradient.h) ---- */

/* Words idx and idx + 1 of each lane as one 64-bit value (words of the same
 * row: a cell's corners along x); in scalar code two reads, the second at
 * idx + d1 (0 on an axis of one point). */
IVR_INLINE ULV LANE_FN(gather_pair)(__global const uint *g, XV idx, int d1) {
#if LANES == 1
    return (ulong)g[idx] | (ulong)g[idx + d1] << 32; /* first word low, as read below */
#elif defined(IVR_HW_GATHER)
    (void)d1;
#define IVR_Q(v)                                                                                   \
    as_ulong4(__builtin_ia32_gatherd_q256((long4)(0), (__global const long *)g, v, (long4)(-1), 4))
#define IVR_W(h) IVR_Q(IVR_HALF8(idx, h).lo), IVR_Q(IVR_HALF8(idx, h).hi)
    return (ULV)(IVR_HALVES(IVR_W));
#undef IVR_W
#undef IVR_Q
#else
    (void)d1;
#define IVR_W(n) (*(__global const ivr_ulong_a4 *)(g + IVR_LANE(idx, n)))
    return (ULV)(IVR_LANES(IVR_W));
#undef IVR_W
#endif
}

/* The two words of a pair: the first (lower address) and the second. */
#if LANES == 1 || defined(__ENDIAN_LITTLE__)
#define IVR_PAIR_FIRST(w) CONVERT_UV(w)
#define IVR_PAIR_SECOND(w) CONVERT_UV((w) >> 32)
#else
#define IVR_PAIR_FIRST(w) CONVERT_UV((w) >> 32)
#define IVR_PAIR_SECOND(w) CONVERT_UV(w)
#endif

/* Field a (0 x, 1 y, 2 z) of packed words, as float: x times 2^23 (the
 * field shifted to the top, converted exactly; gradient_packed scales
 * the interpolated value back, exactly, one multiply instead of a shift
 * per corner), y shifted down, and z, which the host
 * sign-extends to the top bits, with one shift. Two shifts a word fewer
 * than three fields shifted alike (-14 M instructions on the 256^2 brain). */
#define IVR_GFIELD(w, a)                                                                           \
    ((a) == 0   ? CONVERT_FV(AS_IV((w) << 23u))                                                   \
     : (a) == 1 ? CONVERT_FV(AS_IV((w) << 14u) >> 23)                                             \
                : CONVERT_FV(AS_IV(w) >> 18))

/* Field a of the cell's corners (first and second words of its four rows)
 * interpolated as trilinear_cell does. */
IVR_INLINE FV LANE_FN(gradient_field)(UV a00, UV b00, UV a10, UV b10, UV a01, UV b01, UV a11,
                                      UV b11, int a, FV fx, FV fy, FV fz) {
    FV c000 = IVR_GFIELD(a00, a), c100 = IVR_GFIELD(b00, a);
    FV c010 = IVR_GFIELD(a10, a), c110 = IVR_GFIELD(b10, a);
    FV c001 = IVR_GFIELD(a01, a), c101 = IVR_GFIELD(b01, a);
    FV c011 = IVR_GFIELD(a11, a), c111 = IVR_GFIELD(b11, a);
    FV c00 = c000 + fx * (c100 - c000), c10 = c010 + fx * (c110 - c010);
    FV c01 = c001 + fx * (c101 - c001), c11 = c011 + fx * (c111 - c011);
    FV c0 = c00 + fy * (c10 - c00), c1 = c01 + fy * (c11 - c01);
    return c0 + fz * (c1 - c0);
}

/* The gradient at the cell with corner index idx (rows oy, planes oz apart)
 * and fractions f: the packed differences interpolated as trilinear_cell
 * does, in lattice units (times 2, as packet_gradient). */
IVR_INLINE void LANE_FN(gradient_packed)(__global const uint *grad, XV idx, XS oy, XS oz, int d1,
                                         FV fx, FV fy, FV fz, FV *gx, FV *gy, FV *gz) {
    ULV r00 = LANE_FN(gather_pair)(grad, idx, d1), r10 = LANE_FN(gather_pair)(grad, idx + oy, d1);
    ULV r01 = LANE_FN(gather_pair)(grad, idx + oz, d1);
    ULV r11 = LANE_FN(gather_pair)(grad, idx + oy + oz, d1);
    UV a00 = IVR_PAIR_FIRST(r00), b00 = IVR_PAIR_SECOND(r00);
    UV a10 = IVR_PAIR_FIRST(r10), b10 = IVR_PAIR_SECOND(r10);
    UV a01 = IVR_PAIR_FIRST(r01), b01 = IVR_PAIR_SECOND(r01);
    UV a11 = IVR_PAIR_FIRST(r11), b11 = IVR_PAIR_SECOND(r11);
    *gx = LANE_FN(gradient_field)(a00, b00, a10, b10, a01, b01, a11, b11, 0, fx, fy, fz) *
          0x1p-23f;
    *gy = LANE_FN(gradient_field)(a00, b00, a10, b10, a01, b01, a11, b11, 1, fx, fy, fz);
    *gz = LANE_FN(gradient_field)(a00, b00, a10, b10, a01, b01, a11, b11, 2, fx, fy, fz);
}
#undef IVR_GFIELD
#undef IVR_PAIR_FIRST
#undef IVR_PAIR_SECOND

/* ---- The slice renderer (kernels/slices.cl) ---- */

/* The value on lattice plane k of `axis` (0 x, 1 y, 2 z) at the cells
 * (i1, f1), (i2, f2) of the plane's two axes, in the order x, y, z without
 * `axis`: bilinear, x first, then y, then z, as trilinear_cell with the
 * axis's fraction 0. Two reads of voxel pairs along x for a y or z plane,
 * four single voxels for an x plane. */
IVR_INLINE FV LANE_FN(plane_sample)(__global const VOXEL *vol, int4 dims, int axis, IV k, IV i1,
                                    FV f1, IV i2, FV f2) {
    XS n = (XS)dims.x * dims.y * dims.z;
    XS row = dims.x, slice = (XS)dims.x * dims.y;
    IV x, y, z, s1, s2; /* the corner and the steps to the far voxel (0 or 1) */
    if (axis == 0) {
        x = k, y = i1, z = i2;
        s1 = min(i1 + 1, dims.y - 1) - i1, s2 = min(i2 + 1, dims.z - 1) - i2;
    } else {
        x = i1, y = axis == 1 ? k : i2, z = axis == 1 ? i2 : k;
        s1 = min(i1 + 1, dims.x - 1) - i1;
        s2 = axis == 1 ? min(i2 + 1, dims.z - 1) - i2 : min(i2 + 1, dims.y - 1) - i2;
    }
    XV idx = (CONVERT_XV(z) * dims.y + CONVERT_XV(y)) * row + CONVERT_XV(x);
    FV c00, c10, c01, c11; /* corners (plane axis 1, plane axis 2) */
    if (axis == 0) {
        /* Steps along y and z are not adjacent in memory: four voxels. */
        XV oy = CONVERT_XV(s1) * row, oz = CONVERT_XV(s2) * slice;
        FV unused;
        LANE_FN(voxel_pair)(vol, n, idx, (IV)(0), &c00, &unused);
        LANE_FN(voxel_pair)(vol, n, idx + oy, (IV)(0), &c10, &unused);
        LANE_FN(voxel_pair)(vol, n, idx + oz, (IV)(0), &c01, &unused);
        LANE_FN(voxel_pair)(vol, n, idx + oy + oz, (IV)(0), &c11, &unused);
    } else {
        XV o2 = CONVERT_XV(s2) * (axis == 1 ? slice : row);
        LANE_FN(voxel_pair)(vol, n, idx, s1, &c00, &c10);
        LANE_FN(voxel_pair)(vol, n, idx + o2, s1, &c01, &c11);
    }
    FV c0 = c00 + f1 * (c10 - c00), c1 = c01 + f1 * (c11 - c01);
    return c0 + f2 * (c1 - c0);
}

/* One ray per lane through the lattice planes of the brick (slices.cl has
 * the setup): plane k from `k` on in steps of dk while k != last, crossing
 * at t = (plane k - ro_axis) * inv_da; a crossing behind the eye, outside
 * the box on the other two axes, or in an empty block is not sampled; the
 * opacity of a sample is corrected for the slab it stands for,
 * 1 - (1 - a)^exponent. Front to back until SLICES_OPAQUE. */
IVR_INLINE void LANE_FN(slice_march)(__global const VOXEL *vol, __global const float *table,
                                     __global const uchar *occupancy, const ivr_params *p, FV rox,
                                     FV roy, FV roz, FV rdx, FV rdy, FV rdz, IV k, IV last, IV dk,
                                     FV exponent, FV inv_da, IV live, FV *out_r, FV *out_g,
                                     FV *out_b, FV *out_a, IV *out_taken) {
    const ivr_brick_params *b = &p->brick;
    const ivr_march_params *m = &p->march;
    int axis = m->axis;
    int4 dims = b->dims;
    int a1 = axis == 0 ? 1 : 0, a2 = axis == 2 ? 1 : 2; /* the plane's axes */
    float plane0 = ivr_component(b->origin, axis), gap = ivr_component(b->spacing, axis);
    float o1 = ivr_component(b->origin, a1), o2 = ivr_component(b->origin, a2);
    float is1 = ivr_component(b->inv_spacing, a1), is2 = ivr_component(b->inv_spacing, a2);
    float lo1 = ivr_component(b->box_lo, a1), hi1 = ivr_component(b->box_hi, a1);
    float lo2 = ivr_component(b->box_lo, a2), hi2 = ivr_component(b->box_hi, a2);
    int d1 = ivr_icomponent(dims, a1), d2 = ivr_icomponent(dims, a2);
    int plane_last = ivr_icomponent(dims, axis) - 1, da_last = max(plane_last - 1, 0);
    FV roa = axis == 0 ? rox : axis == 1 ? roy : roz;
    FV ro1 = axis == 0 ? roy : rox, rd1 = axis == 0 ? rdy : rdx;
    FV ro2 = axis == 2 ? roy : roz, rd2 = axis == 2 ? rdy : rdz;
    int occ_block = m->occ_block;
    int4 occ_dims = m->occ_dims;
    int blocks = occ_dims.x * occ_dims.y * occ_dims.z;
    int occ_shift = 31 - clz(max(occ_block, 1));
    int occ_pow2 = occ_block > 0 && (1 << occ_shift) == occ_block;
    FV acc_r = 0.0f, acc_g = 0.0f, acc_b = 0.0f, acc_a = 0.0f;
    IV taken = 0, cur_block = -1, cur_occ = 0;
    for (;;) {
        live = live & (k != last) & (acc_a < SLICES_OPAQUE);
        if (!LANE_FN(any_set)(live))
            break;
        FV t = (plane0 + CONVERT_FV(k) * gap - roa) * inv_da;
        FV q1 = ro1 + t * rd1, q2 = ro2 + t * rd2;
        IV cross = live & (t >= 0.0f) & (q1 >= lo1) & (q1 < hi1) & (q2 >= lo2) & (q2 < hi2);
        FV f1, f2;
        IV i1 = LANE_FN(cell_of)((q1 - o1) * is1, d1, &f1);
        IV i2 = LANE_FN(cell_of)((q2 - o2) * is2, d2, &f2);
        /* The plane read: a lane that has walked off the stack (k = -1 or
         * dims, its walk done) still reads with the others, so its read is
         * kept inside the brick; its result is never used. */
        IV kr = min(max(k, 0), plane_last);
        if (occ_block > 0 && LANE_FN(any_set)(cross)) {
            /* The block of cell (min(k, d - 2), i1, i2) in axis order. */
            IV ka = min(kr, da_last);
            IV cx = axis == 0 ? ka : i1,
               cy = axis == 0   ? i1
                    : axis == 1 ? ka
                                : i2,
               cz = axis == 2 ? ka : i2;
            IV bx = occ_pow2 ? cx >> occ_shift : cx / occ_block;
            IV by = occ_pow2 ? cy >> occ_shift : cy / occ_block;
            IV bz = occ_pow2 ? cz >> occ_shift : cz / occ_block;
            IV bi = (bz * occ_dims.y + by) * occ_dims.x + bx;
            /* Read the grid only when a lane has entered another block. */
            IV moved = cross & (bi != cur_block);
            if (LANE_FN(any_set)(moved)) {
                cur_occ = moved ? LANE_FN(occupancy_of)(occupancy, blocks, bi) : cur_occ;
                cur_block = moved ? bi : cur_block;
            }
            cross = cross & (cur_occ != 0);
        }
        if (LANE_FN(any_set)(cross)) {
            taken = cross ? taken + 1 : taken;
            FV value = LANE_FN(plane_sample)(vol, dims, axis, kr, i1, f1, i2, f2);
            IV e;
            FV ef, sr, sg, sb;
            FV sa = LANE_FN(tf_alpha)(table, p->tf, value, &e, &ef);
            IV vis = cross & (sa > 0.0f);
            if (LANE_FN(any_set)(vis)) {
                LANE_FN(tf_colour)(table, e, ef, &sr, &sg, &sb);
                /* exp2/log2: PoCL's pow() costs more than the rest of a sample. */
                FV alpha = sa >= 1.0f ? (FV)(1.0f) : 1.0f - exp2(exponent * log2(1.0f - sa));
                FV w = (1.0f - acc_a) * alpha;
                acc_r = vis ? acc_r + w * sr : acc_r;
                acc_g = vis ? acc_g + w * sg : acc_g;
                acc_b = vis ? acc_b + w * sb : acc_b;
                acc_a = vis ? acc_a + w : acc_a;
            }
        }
        k = live ? k + dk : k;
    }
    *out_r = acc_r, *out_g = acc_g, *out_b = acc_b, *out_a = acc_a;
    *out_taken = taken;
}
