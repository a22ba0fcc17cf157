/* Device helpers shared by the renderers: voxel fetch, trilinear sampling,
 * gradients, transfer-function lookup, shading. The C reference in
 * tests/kernel/reference.c repeats this arithmetic step for step.
 *
 * Built with -DVOXEL=uchar|ushort|float (the brick's memory type). */

#ifndef VOXEL
#define VOXEL uchar
#endif

/* A brick: `dims` lattice points, held point (0,0,0) at world `origin`,
 * `inv_spacing` the reciprocal of the world distance between points. */
typedef struct {
    int4 dims;
    float4 origin;
    float4 inv_spacing;
} brick_geometry;

inline float voxel_at(__global const VOXEL *vol, int4 dims, int x, int y, int z) {
    return (float)vol[((size_t)z * dims.y + y) * dims.x + x];
}

/* Lower corner of the trilinear cell of lattice coordinate q (clamped to
 * the brick) and the fractions inside it. Clamping first keeps floor() of a
 * tiny negative coordinate at box entry from reading out of bounds. */
inline int4 cell_of(float4 q, int4 dims, float4 *frac) {
    float4 hi = convert_float4(max(dims - 1, (int4)(0)));
    q = clamp(q, (float4)(0.0f), hi);
    int4 i = convert_int4(floor(q));
    i = min(i, max(dims - 2, (int4)(0)));
    *frac = q - convert_float4(i);
    return i;
}

inline float trilinear_cell(__global const VOXEL *vol, int4 dims, int4 i, float4 f) {
    int x1 = min(i.x + 1, dims.x - 1), y1 = min(i.y + 1, dims.y - 1), z1 = min(i.z + 1, dims.z - 1);
    float c000 = voxel_at(vol, dims, i.x, i.y, i.z), c100 = voxel_at(vol, dims, x1, i.y, i.z);
    float c010 = voxel_at(vol, dims, i.x, y1, i.z), c110 = voxel_at(vol, dims, x1, y1, i.z);
    float c001 = voxel_at(vol, dims, i.x, i.y, z1), c101 = voxel_at(vol, dims, x1, i.y, z1);
    float c011 = voxel_at(vol, dims, i.x, y1, z1), c111 = voxel_at(vol, dims, x1, y1, z1);
    float c00 = c000 + f.x * (c100 - c000), c10 = c010 + f.x * (c110 - c010);
    float c01 = c001 + f.x * (c101 - c001), c11 = c011 + f.x * (c111 - c011);
    float c0 = c00 + f.y * (c10 - c00), c1 = c01 + f.y * (c11 - c01);
    return c0 + f.z * (c1 - c0);
}

inline float trilinear(__global const VOXEL *vol, int4 dims, float4 q) {
    float4 f;
    int4 i = cell_of(q, dims, &f);
    return trilinear_cell(vol, dims, i, f);
}

/* Central differences one lattice step either side, in world units. */
inline float4 gradient(__global const VOXEL *vol, int4 dims, float4 q, float4 inv_spacing) {
    float gx = trilinear(vol, dims, q + (float4)(1, 0, 0, 0)) -
               trilinear(vol, dims, q - (float4)(1, 0, 0, 0));
    float gy = trilinear(vol, dims, q + (float4)(0, 1, 0, 0)) -
               trilinear(vol, dims, q - (float4)(0, 1, 0, 0));
    float gz = trilinear(vol, dims, q + (float4)(0, 0, 1, 0)) -
               trilinear(vol, dims, q - (float4)(0, 0, 1, 0));
    return (float4)(gx, gy, gz, 0.0f) * 0.5f * inv_spacing;
}

/* Table entry e holds the colour at value lo + e / scale; linear between
 * entries, clamped outside. */
inline float4 tf_lookup(__global const float4 *table, int entries, float lo, float scale,
                        float value) {
    float x = clamp((value - lo) * scale, 0.0f, (float)(entries - 1));
    int e = min((int)x, entries - 2);
    float f = x - (float)e;
    float4 a = table[e], b = table[e + 1];
    return a + f * (b - a);
}

/* x^p for the specular term (x >= 0, p >= 0): repeated squaring for a
 * whole p (the usual case; the same products, so the same rounding, in the
 * scalar and the packet kernel), else exp2(p*log2(x)). PoCL's pow() costs
 * ~12 ns a call, more than a whole sample. */
inline float spec_pow(float x, float p) {
    if (p == floor(p) && p >= 0.0f && p <= 16777216.0f) {
        float r = 1.0f, b = x;
        for (int n = (int)p; n; n >>= 1) {
            if (n & 1)
                r *= b;
            b *= b;
        }
        return r;
    }
    return exp2(p * log2(x));
}

/* Two-sided Blinn-Phong with a headlight (light and viewer along -dir, so
 * the half vector is the light vector); shading = (ka, kd, ks, power). */
inline float3 shade(float3 rgb, float4 grad, float4 dir, float4 shading) {
    float len = length(grad.xyz);
    if (len <= 1e-12f)
        return rgb * (shading.x + shading.y);
    float ndl = fabs(dot(grad.xyz, dir.xyz)) / len;
    float spec = ndl > 0.0f ? shading.z * spec_pow(ndl, shading.w) : 0.0f;
    return rgb * (shading.x + shading.y * ndl) + (float3)(spec);
}

/* ---- Packets of 16 rays (raycast.cl's packet kernel) ----
 * The same arithmetic as above on float16/int16 lanes, written expression
 * for expression like the scalar helpers so that every lane rounds as the
 * scalar code does (the compiler contracts a*b+c the same way in both). */

#define IVR_LANES16(F)                                                                             \
    F(0), F(1), F(2), F(3), F(4), F(5), F(6), F(7), F(8), F(9), F(a), F(b), F(c), F(d), F(e), F(f)

typedef uint __attribute__((aligned(1))) ivr_uint_a1;

/* The packet helpers must inline: PoCL passes float16 through memory. */
#define IVR_INLINE inline __attribute__((always_inline))

/* The 32-bit word at byte offset off of each lane (any alignment): the
 * compiler turns this into one vector gather where the target has one. */
IVR_INLINE uint16 gather_word16(__global const uchar *p, int16 off) {
#define IVR_W(n) (*(__global const ivr_uint_a1 *)(p + off.s##n))
    return (uint16)(IVR_LANES16(IVR_W));
#undef IVR_W
}

IVR_INLINE float16 gather_float16(__global const float *p, int16 i) {
#define IVR_W(n) p[i.s##n]
    return (float16)(IVR_LANES16(IVR_W));
#undef IVR_W
}

IVR_INLINE ulong16 gather_ulong16(__global const ulong *p, int16 i) {
#define IVR_W(n) p[i.s##n]
    return (ulong16)(IVR_LANES16(IVR_W));
#undef IVR_W
}

/* Bit offset of item o (of `bits` bits) in a word read from memory. */
#ifdef __ENDIAN_LITTLE__
#define IVR_ITEM_SHIFT(o, bits, items) (as_uint16(o) * (bits))
#else
#define IVR_ITEM_SHIFT(o, bits, items) (as_uint16((items)-1 - (o)) * (bits))
#endif

/* Four consecutive voxels of a row, from voxel index idx on, per lane:
 * one word for 8-bit data, two for 16-bit, four floats for float data. */
typedef struct {
    uint16 w0, w1;
    float16 f0, f1, f2, f3;
} voxel_row16;

IVR_INLINE voxel_row16 row_load16(__global const VOXEL *vol, int16 idx) {
    voxel_row16 r;
    __global const uchar *bytes = (__global const uchar *)vol;
    r.w0 = r.w1 = (uint16)(0);
    r.f0 = r.f1 = r.f2 = r.f3 = (float16)(0.0f);
    if (sizeof(VOXEL) == 1) {
        r.w0 = gather_word16(bytes, idx);
    } else if (sizeof(VOXEL) == 2) {
        r.w0 = gather_word16(bytes, idx * 2);
        r.w1 = gather_word16(bytes, idx * 2 + 4);
    } else {
        __global const float *f = (__global const float *)vol;
        r.f0 = gather_float16(f, idx);
        r.f1 = gather_float16(f, idx + 1);
        r.f2 = gather_float16(f, idx + 2);
        r.f3 = gather_float16(f, idx + 3);
    }
    return r;
}

/* Voxel o (0..3) of a row, as float. */
IVR_INLINE float16 row_pick16(voxel_row16 r, int16 o) {
    if (sizeof(VOXEL) == 1)
        return convert_float16((r.w0 >> IVR_ITEM_SHIFT(o, 8u, 4)) & 0xffu);
    if (sizeof(VOXEL) == 2) {
        uint16 w = o >= 2 ? r.w1 : r.w0;
        return convert_float16((w >> IVR_ITEM_SHIFT(o & 1, 16u, 2)) & 0xffffu);
    }
    return o == 0 ? r.f0 : o == 1 ? r.f1 : o == 2 ? r.f2 : r.f3;
}

/* cell_of along one axis of d lattice points. */
IVR_INLINE int16 cell_of16(float16 q, int d, float16 *frac) {
    float hi = (float)max(d - 1, 0);
    q = clamp(q, 0.0f, hi);
    int16 i = convert_int16(floor(q));
    i = min(i, max(d - 2, 0));
    *frac = q - convert_float16(i);
    return i;
}

/* The x-lerp of one row of a cell (trilinear_cell's first step): voxels o0
 * and o1 of the row, fraction f. */
IVR_INLINE float16 row_lerp16(voxel_row16 r, int16 o0, int16 o1, float16 f) {
    float16 c0 = row_pick16(r, o0), c1 = row_pick16(r, o1);
    return c0 + f * (c1 - c0);
}

/* trilinear_cell's y and z steps from the x-lerps of rows (y0,z0), (y1,z0),
 * (y0,z1), (y1,z1). */
IVR_INLINE float16 lerp_yz16(float16 c00, float16 c10, float16 c01, float16 c11, float16 fy,
                             float16 fz) {
    float16 c0 = c00 + fy * (c10 - c00), c1 = c01 + fy * (c11 - c01);
    return c0 + fz * (c1 - c0);
}

/* Per lane: a if sel < 0, b if 0, c if 1, d otherwise. */
IVR_INLINE float16 select4_16(int16 sel, float16 a, float16 b, float16 c, float16 d) {
    return sel < 0 ? a : sel == 0 ? b : sel == 1 ? c : d;
}

/* tf_lookup per lane; each entry read as two 64-bit halves (r,g), (b,a),
 * half the gathered elements of reading four floats. */
IVR_INLINE void tf_lookup16(__global const float4 *table, int entries, float lo, float scale,
                            float16 value, float16 *r, float16 *g, float16 *b, float16 *a) {
    __global const ulong *t = (__global const ulong *)table;
    float16 x = clamp((value - lo) * scale, 0.0f, (float)(entries - 1));
    int16 e = min(convert_int16(x), entries - 2);
    float16 f = x - convert_float16(e);
    int16 i = e * 2;
    ulong16 rg0 = gather_ulong16(t, i), ba0 = gather_ulong16(t, i + 1);
    ulong16 rg1 = gather_ulong16(t, i + 2), ba1 = gather_ulong16(t, i + 3);
#ifdef __ENDIAN_LITTLE__
#define IVR_FIRST(w) as_float16(convert_uint16(w))
#define IVR_SECOND(w) as_float16(convert_uint16((w) >> 32))
#else
#define IVR_FIRST(w) as_float16(convert_uint16((w) >> 32))
#define IVR_SECOND(w) as_float16(convert_uint16(w))
#endif
    float16 r0 = IVR_FIRST(rg0), g0 = IVR_SECOND(rg0), b0 = IVR_FIRST(ba0), a0 = IVR_SECOND(ba0);
    float16 r1 = IVR_FIRST(rg1), g1 = IVR_SECOND(rg1), b1 = IVR_FIRST(ba1), a1 = IVR_SECOND(ba1);
#undef IVR_FIRST
#undef IVR_SECOND
    *r = r0 + f * (r1 - r0);
    *g = g0 + f * (g1 - g0);
    *b = b0 + f * (b1 - b0);
    *a = a0 + f * (a1 - a0);
}

/* length() and dot() as the built-ins round them (no contraction). */
IVR_INLINE float16 length16(float16 x, float16 y, float16 z) {
#pragma OPENCL FP_CONTRACT OFF
    return sqrt(x * x + y * y + z * z);
}

IVR_INLINE float16 dot16(float16 ax, float16 ay, float16 az, float16 bx, float16 by, float16 bz) {
#pragma OPENCL FP_CONTRACT OFF
    return ax * bx + ay * by + az * bz;
}

/* spec_pow() per lane. */
IVR_INLINE float16 spec_pow16(float16 x, float p) {
    if (p == floor(p) && p >= 0.0f && p <= 16777216.0f) {
        float16 r = 1.0f, b = x;
        for (int n = (int)p; n; n >>= 1) {
            if (n & 1)
                r *= b;
            b *= b;
        }
        return r;
    }
    return exp2(p * log2(x));
}

/* shade() per lane. */
IVR_INLINE void shade16(float16 *r, float16 *g, float16 *b, float16 gx, float16 gy, float16 gz,
                        float16 dx, float16 dy, float16 dz, float4 shading) {
    float16 len = length16(gx, gy, gz);
    int16 flat = len <= 1e-12f;
    float16 ndl = fabs(dot16(gx, gy, gz, dx, dy, dz)) / len;
    float16 spec = ndl > 0.0f ? shading.z * spec_pow16(ndl, shading.w) : (float16)(0.0f);
    float16 lit = shading.x + shading.y * ndl;
    float flat_k = shading.x + shading.y;
    *r = flat ? *r * flat_k : *r * lit + spec;
    *g = flat ? *g * flat_k : *g * lit + spec;
    *b = flat ? *b * flat_k : *b * lit + spec;
}

/* The ray through screen pixel (px, py): from the eye (perspective) or the
 * eye plane (orthographic); *dir is unit length. camera_ray in host/camera.c
 * is the same in double precision. */
inline float4 pixel_ray(float px, float py, int width, int height, float half_w, float half_h,
                         int perspective, float4 eye, float4 forward, float4 right, float4 up,
                         float4 *dir) {
    float x = ((px + 0.5f) * 2.0f / (float)width - 1.0f) * half_w;
    float y = (1.0f - (py + 0.5f) * 2.0f / (float)height) * half_h;
    float4 ro, rd;
    if (perspective) {
        ro = eye;
        rd = forward + x * right + y * up;
        rd.w = 0.0f;
        rd = normalize(rd);
    } else {
        ro = eye + x * right + y * up;
        rd = forward;
    }
    ro.w = 0.0f;
    *dir = rd;
    return ro;
}
