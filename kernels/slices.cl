/* The slice renderer (paper §4.1: the 2D-texture core renderer). The brick
 * is drawn as the stack of its lattice planes along the axis most nearly
 * parallel to the view, each plane bilinearly resampled where the pixel's
 * ray crosses it and blended, unlit. One work item per pixel of the same
 * pixel lattice as the ray caster, so the compositing, gather and rearrange
 * stages do not change.
 *
 * A brick draws the planes k0 <= k < k1 of its held lattice (the host picks
 * them so that neighbouring bricks share none) and only where the crossing
 * lies inside its box on the other two axes, half-open as the host passes
 * it. The table holds the opacity at the opacity unit distance; a plane
 * seen through a ray at |d_axis| stands for a slab spacing / |d_axis| deep,
 * so alpha = 1 - (1 - a)^(spacing / unit / |d_axis|).
 *
 * The planes are blended front to back (the under operator: the same image
 * as drawing them back to front with over, to rounding), so a pixel stops
 * once it is opaque to 1/1024 (what lies behind changes no 8-bit value by
 * more than one, so bricks composite as one; --ert is not used); crossings
 * in blocks of the empty-space grid that the transfer function makes clear
 * are not sampled (occ_block 0 turns that off), which never changes the
 * image. */

#define SLICES_OPAQUE (1.0f - 1.0f / 1024.0f)

inline float component(float4 v, int a) {
    return a == 0 ? v.x : a == 1 ? v.y : v.z;
}

/* Narrows the planes k0 <= k < k1 to those the ray can cross inside the
 * box (one plane of margin either side: the crossing test below stays
 * exact), so that a pixel does not walk the planes its ray misses. */
inline void clip_planes(float4 ro, float4 rd, const ivr_brick_params *b, int axis, float plane0,
                        float gap, int *k0, int *k1) {
    float t0, t1;
    if (!ray_box(ro, reciprocal(rd), b->box_lo, b->box_hi, &t0, &t1)) {
        *k1 = *k0;
        return;
    }
    t0 = fmax(t0, 0.0f);
    float c0 = (component(ro + t0 * rd, axis) - plane0) / gap;
    float c1 = (component(ro + t1 * rd, axis) - plane0) / gap;
    *k0 = max(*k0, (int)floor(fmin(c0, c1)) - 1);
    *k1 = min(*k1, (int)ceil(fmax(c0, c1)) + 2);
}

__kernel void slices(__global const VOXEL *vol, __global const float *table,
                     __global const uchar *occupancy, ivr_params params, __global float4 *out,
                     __global uint *samples_out) {
    const ivr_params *p = &params;
    const ivr_brick_params *b = &p->brick;
    const ivr_march_params *m = &p->march;
    int axis = m->axis, k0 = m->k0, k1 = m->k1;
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
    float plane0 = component(b->origin, axis), gap = component(b->spacing, axis);
    if (fabs(da) > 1e-6f)
        clip_planes(ro, rd, b, axis, plane0, gap, &k0, &k1);
    if (fabs(da) > 1e-6f && k1 > k0) {
        float exponent = m->slab_units / fabs(da);
        float inv_da = 1.0f / da;
        /* Front to back: the near end of the stack is the one the ray meets first. */
        int first = da > 0.0f ? k0 : k1 - 1, last = da > 0.0f ? k1 : k0 - 1,
            dk = da > 0.0f ? 1 : -1;
        for (int k = first; k != last && acc.w < SLICES_OPAQUE; k += dk) {
            float t = (plane0 + (float)k * gap - component(ro, axis)) * inv_da;
            if (t < 0.0f)
                continue;
            float4 q = ro + t * rd;
            int4 inside = isgreaterequal(q, b->box_lo) & isless(q, b->box_hi);
            int others = axis == 0   ? inside.y & inside.z
                         : axis == 1 ? inside.x & inside.z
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
            float4 f;
            int4 c = cell_of(q, b->dims, &f), bk = block_of(c, m->occ_block);
            if (m->occ_block > 0 &&
                !occupancy[((size_t)bk.z * m->occ_dims.y + bk.y) * m->occ_dims.x + bk.x])
                continue;
            taken++;
            int e;
            float ef, s_r, s_g, s_b;
            float s_a = tf_alpha1(table, p->tf, trilinear_cell(vol, b->dims, c, f), &e, &ef);
            if (s_a <= 0.0f)
                continue;
            tf_colour1(table, e, ef, &s_r, &s_g, &s_b);
            /* exp2/log2: PoCL's pow() costs more than the rest of a sample. */
            float alpha = s_a >= 1.0f ? 1.0f : 1.0f - exp2(exponent * log2(1.0f - s_a));
            float w = (1.0f - acc.w) * alpha;
            acc.xyz += w * (float3)(s_r, s_g, s_b);
            acc.w += w;
        }
    }
    out[pixel] = acc;
    samples_out[pixel] = taken;
}
