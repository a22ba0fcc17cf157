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

/* Two-sided Blinn-Phong with a headlight (light and viewer along -dir, so
 * the half vector is the light vector); shading = (ka, kd, ks, power). */
inline float3 shade(float3 rgb, float4 grad, float4 dir, float4 shading) {
    float len = length(grad.xyz);
    if (len <= 1e-12f)
        return rgb * (shading.x + shading.y);
    float ndl = fabs(dot(grad.xyz, dir.xyz)) / len;
    float spec = ndl > 0.0f ? shading.z * pow(ndl, shading.w) : 0.0f;
    return rgb * (shading.x + shading.y * ndl) + (float3)(spec);
}
