/* The ray caster (paper §3.6). One work item per pixel of a pixel lattice:
 * compact pixel (u, v) is screen pixel (sx*u + ox, sy*v + oy). Samples lie
 * on the global lattice t_k = k*step along each ray (from the eye, or from
 * the eye plane when orthographic) and a brick takes exactly those with t in
 * its own [t_enter, t_exit), so adjacent bricks together take every sample
 * once. Front-to-back, premultiplied RGBA out; early ray termination;
 * empty-space skipping over a coarse occupancy grid that stays on the
 * lattice, so skipping never changes the image (occ_block 0 turns it off). */

/* Slab test; the same arithmetic on both sides of a shared face gives the
 * same t, which is what makes the half-open intervals tile. */
inline int ray_box(float4 ro, float4 inv_rd, float4 lo, float4 hi, float *t0, float *t1) {
    float4 ta = (lo - ro) * inv_rd, tb = (hi - ro) * inv_rd;
    float4 tmin = fmin(ta, tb), tmax = fmax(ta, tb);
    *t0 = fmax(fmax(tmin.x, tmin.y), tmin.z);
    *t1 = fmin(fmin(tmax.x, tmax.y), tmax.z);
    return *t0 < *t1;
}

/* Exit distance of the ray from the world box [lo, hi]. */
inline float box_exit(float4 ro, float4 inv_rd, float4 lo, float4 hi) {
    float4 ta = (lo - ro) * inv_rd, tb = (hi - ro) * inv_rd;
    float4 tmax = fmax(ta, tb);
    return fmin(fmin(tmax.x, tmax.y), tmax.z);
}

/* Reciprocal direction; a zero component becomes a huge value of the right
 * sign so that the slabs of that axis span everything or nothing. */
inline float4 reciprocal(float4 d) {
    float4 r;
    r.x = d.x != 0.0f ? 1.0f / d.x : copysign(1e30f, d.x);
    r.y = d.y != 0.0f ? 1.0f / d.y : copysign(1e30f, d.y);
    r.z = d.z != 0.0f ? 1.0f / d.z : copysign(1e30f, d.z);
    r.w = 0.0f;
    return r;
}

/* First k with k*step >= t, computed so that every brick agrees. */
inline int first_step(float t, float step) {
    int k = (int)ceil(t / step);
    while ((float)k * step < t)
        k++;
    while ((float)(k - 1) * step >= t)
        k--;
    return k;
}

__kernel void raycast(__global const VOXEL *vol, int4 dims, float4 origin, float4 spacing,
                      float4 inv_spacing, float4 box_lo, float4 box_hi,
                      __global const float4 *table, int entries, float tf_lo, float tf_scale,
                      __global const uchar *occupancy, int4 occ_dims, int occ_block,
                      float4 eye, float4 forward, float4 right, float4 up, float half_w,
                      float half_h, int width, int height, int perspective, int4 lattice,
                      int4 rect, int compact_width, float step, float ert, int shade_on,
                      float4 shading, __global float4 *out, __global uint *samples_out) {
    int u = rect.x + (int)get_global_id(0), v = rect.y + (int)get_global_id(1);
    if (u >= rect.z || v >= rect.w)
        return;
    size_t pixel = (size_t)v * compact_width + u;
    float px = (float)(lattice.x * u + lattice.z), py = (float)(lattice.y * v + lattice.w);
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
    float4 inv_rd = reciprocal(rd);
    float t0, t1;
    float4 acc = (float4)(0.0f);
    uint taken = 0;
    if (ray_box(ro, inv_rd, box_lo, box_hi, &t0, &t1)) {
        int k = first_step(fmax(t0, 0.0f), step);
        for (;;) {
            float t = (float)k * step;
            if (t >= t1)
                break;
            float4 q = (ro + t * rd - origin) * inv_spacing;
            float4 f;
            int4 c = cell_of(q, dims, &f);
            int4 b = c / max(occ_block, 1);
            if (occ_block > 0 && !occupancy[((size_t)b.z * occ_dims.y + b.y) * occ_dims.x + b.x]) {
                /* Jump to the last lattice step before the block's exit; that
                 * one is taken normally, which keeps rounding at the face safe. */
                float4 blo = origin + convert_float4(b * occ_block) * spacing;
                float4 bhi = origin + convert_float4(min((b + 1) * occ_block, dims - 1)) * spacing;
                int kn = (int)floor(box_exit(ro, inv_rd, blo, bhi) / step);
                k = max(k + 1, kn);
                continue;
            }
            taken++;
            float4 s = tf_lookup(table, entries, tf_lo, tf_scale, trilinear_cell(vol, dims, c, f));
            if (s.w > 0.0f) {
                float3 rgb = s.xyz;
                if (shade_on)
                    rgb = shade(rgb, gradient(vol, dims, q, inv_spacing), rd, shading);
                float w = (1.0f - acc.w) * s.w;
                acc.xyz += w * rgb;
                acc.w += w;
                if (acc.w >= ert)
                    break;
            }
            k++;
        }
    }
    out[pixel] = acc;
    samples_out[pixel] = taken;
}
