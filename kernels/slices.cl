/* The slice renderer (paper §4.1: the 2D-texture core renderer). The brick
 * is drawn as the stack of its lattice planes along the axis most nearly
 * parallel to the view, back to front, each plane bilinearly resampled where
 * the pixel's ray crosses it, blended with the over operator, unlit. One
 * work item per pixel of the same pixel lattice as the ray caster, so the
 * compositing, gather and rearrange stages do not change.
 *
 * A brick draws the planes k0 <= k < k1 of its held lattice (the host picks
 * them so that neighbouring bricks share none) and only where the crossing
 * lies inside its box on the other two axes, half-open as the host passes
 * it. The table holds the opacity at the opacity unit distance; a plane
 * seen through a ray at |d_axis| stands for a slab spacing / |d_axis| deep,
 * so alpha = 1 - (1 - a)^(spacing / unit / |d_axis|). */

inline float component(float4 v, int a) {
    return a == 0 ? v.x : a == 1 ? v.y : v.z;
}

__kernel void slices(__global const VOXEL *vol, int4 dims, float4 origin, float4 spacing,
                     float4 inv_spacing, float4 box_lo, float4 box_hi,
                     __global const float4 *table, int entries, float tf_lo, float tf_scale,
                     int axis, int k0, int k1, float slab_units, float4 eye, float4 forward,
                     float4 right, float4 up, float half_w, float half_h, int width, int height,
                     int perspective, int4 lattice, int4 rect, int compact_width,
                     __global float4 *out, __global uint *samples_out) {
    int u = rect.x + (int)get_global_id(0), v = rect.y + (int)get_global_id(1);
    if (u >= rect.z || v >= rect.w)
        return;
    size_t pixel = (size_t)v * compact_width + u;
    float4 rd;
    float4 ro = pixel_ray((float)(lattice.x * u + lattice.z), (float)(lattice.y * v + lattice.w),
                           width, height, half_w, half_h, perspective, eye, forward, right, up,
                           &rd);
    float da = component(rd, axis);
    float4 acc = (float4)(0.0f);
    uint taken = 0;
    if (fabs(da) > 1e-6f && k1 > k0) {
        float exponent = slab_units / fabs(da);
        float inv_da = 1.0f / da;
        /* Back to front: the far end of the stack is the one the ray meets last. */
        int first = da > 0.0f ? k1 - 1 : k0, last = da > 0.0f ? k0 - 1 : k1, dk = da > 0.0f ? -1 : 1;
        float plane0 = component(origin, axis), gap = component(spacing, axis);
        for (int k = first; k != last; k += dk) {
            float t = (plane0 + (float)k * gap - component(ro, axis)) * inv_da;
            if (t < 0.0f)
                continue;
            float4 p = ro + t * rd;
            int4 inside = isgreaterequal(p, box_lo) & isless(p, box_hi);
            int others = axis == 0 ? inside.y & inside.z : axis == 1 ? inside.x & inside.z
                                                                      : inside.x & inside.y;
            if (!others)
                continue;
            float4 q = (p - origin) * inv_spacing;
            if (axis == 0)
                q.x = (float)k;
            else if (axis == 1)
                q.y = (float)k;
            else
                q.z = (float)k;
            float4 s = tf_lookup(table, entries, tf_lo, tf_scale, trilinear(vol, dims, q));
            taken++;
            if (s.w <= 0.0f)
                continue;
            /* exp2/log2: PoCL's pow() costs more than the rest of a sample. */
            float alpha = s.w >= 1.0f ? 1.0f : 1.0f - exp2(exponent * log2(1.0f - s.w));
            acc.xyz = alpha * s.xyz + (1.0f - alpha) * acc.xyz;
            acc.w = alpha + (1.0f - alpha) * acc.w;
        }
    }
    out[pixel] = acc;
    samples_out[pixel] = taken;
}
