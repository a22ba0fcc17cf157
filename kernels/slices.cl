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

__kernel void slices(__global const VOXEL *vol, __global const float *table,
                     ivr_params params, __global float4 *out, __global uint *samples_out) {
    const ivr_params *p = &params;
    const ivr_brick_params *b = &p->brick;
    int axis = p->march.axis, k0 = p->march.k0, k1 = p->march.k1;
    int4 rect = p->view.rect;
    int u = rect.x + (int)get_global_id(0), v = rect.y + (int)get_global_id(1);
    if (u >= rect.z || v >= rect.w)
        return;
    size_t pixel = (size_t)v * p->view.compact_width + u;
    float4 rd;
    float4 ro = lattice_ray(u, v, &p->view, &rd);
    float da = component(rd, axis);
    float4 acc = (float4)(0.0f);
    uint taken = 0;
    if (fabs(da) > 1e-6f && k1 > k0) {
        float exponent = p->march.slab_units / fabs(da);
        float inv_da = 1.0f / da;
        /* Back to front: the far end of the stack is the one the ray meets last. */
        int first = da > 0.0f ? k1 - 1 : k0, last = da > 0.0f ? k0 - 1 : k1, dk = da > 0.0f ? -1 : 1;
        float plane0 = component(b->origin, axis), gap = component(b->spacing, axis);
        for (int k = first; k != last; k += dk) {
            float t = (plane0 + (float)k * gap - component(ro, axis)) * inv_da;
            if (t < 0.0f)
                continue;
            float4 q = ro + t * rd;
            int4 inside = isgreaterequal(q, b->box_lo) & isless(q, b->box_hi);
            int others = axis == 0 ? inside.y & inside.z : axis == 1 ? inside.x & inside.z
                                                                      : inside.x & inside.y;
            if (!others)
                continue;
            q = (q - b->origin) * b->inv_spacing;
            if (axis == 0)
                q.x = (float)k;
            else if (axis == 1)
                q.y = (float)k;
            else
                q.z = (float)k;
            float4 s = tf_lookup(table, p->tf, trilinear(vol, b->dims, q));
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
