/* The slice renderer (paper §4.1: the 2D-texture core renderer). The brick
 * is drawn as the stack of its lattice planes along the axis most nearly
 * parallel to the view, each plane bilinearly resampled where the pixel's
 * ray crosses it and blended, unlit. The same pixel lattice as the ray
 * caster, so the compositing, gather and rearrange stages do not change.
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
 * once it is opaque to 1/1024 (SLICES_OPAQUE; --ert is not used); crossings
 * in blocks of the empty-space grid that the transfer function makes clear
 * are not sampled (occ_block 0 turns that off), which never changes the
 * image.
 *
 * Two kernels with the same arguments and the same image, as for the ray
 * caster: slices_scalar, one pixel per work item (GPUs), and slices, a tile
 * of LANES pixels per work item walking the planes together in vector types
 * (CPUs); a tile stops when all its pixels are opaque. Both run
 * lanes.cl's slice_march, at width 1 and LANES. */

/* Narrows the planes k0 <= k < k1 to those the ray can cross inside the
 * box (one plane of margin either side: the crossing test stays exact), so
 * that a pixel does not walk the planes its ray misses. */
inline void clip_planes(float4 ro, float4 rd, const ivr_brick_params *b, int axis, float plane0,
                        float gap, int *k0, int *k1) {
    float t0, t1;
    if (!ray_box(ro, reciprocal(rd), b->box_lo, b->box_hi, &t0, &t1)) {
        *k1 = *k0;
        return;
    }
    t0 = fmax(t0, 0.0f);
    float c0 = (ivr_component(ro + t0 * rd, axis) - plane0) / gap;
    float c1 = (ivr_component(ro + t1 * rd, axis) - plane0) / gap;
    *k0 = max(*k0, (int)floor(fmin(c0, c1)) - 1);
    *k1 = min(*k1, (int)ceil(fmax(c0, c1)) + 2);
}

/* A pixel's walk through the planes: its ray, the first plane, the end
 * (last, exclusive) and the direction, the slab exponent and 1 / d_axis. */
typedef struct {
    float4 ro, rd;
    int k, last, dk, live;
    float exponent, inv_da;
} slice_start;

inline slice_start slice_setup(int u, int v, const ivr_params *p) {
    const ivr_brick_params *b = &p->brick;
    const ivr_march_params *m = &p->march;
    int axis = m->axis, k0 = m->k0, k1 = m->k1;
    slice_start s;
    s.ro = lattice_ray(u, v, &p->view, &s.rd);
    float da = ivr_component(s.rd, axis);
    float plane0 = ivr_component(b->origin, axis), gap = ivr_component(b->spacing, axis);
    if (fabs(da) > 1e-6f)
        clip_planes(s.ro, s.rd, b, axis, plane0, gap, &k0, &k1);
    s.live = fabs(da) > 1e-6f && k1 > k0 && u < p->view.rect.z && v < p->view.rect.w;
    s.exponent = s.live ? m->slab_units / fabs(da) : 0.0f;
    s.inv_da = s.live ? 1.0f / da : 0.0f;
    /* Front to back: the near end of the stack is the one the ray meets first. */
    s.k = da > 0.0f ? k0 : k1 - 1;
    s.last = da > 0.0f ? k1 : k0 - 1;
    s.dk = da > 0.0f ? 1 : -1;
    return s;
}

/* One pixel, one ray: what the packet kernel matches lane by lane. */
inline void slices_pixel(int u, int v, __global const VOXEL *vol, __global const float *table,
                         __global const uchar *occupancy, const ivr_params *p, __global float4 *out,
                         __global uint *samples_out) {
    slice_start s = slice_setup(u, v, p);
    float r, g, bl, a;
    int taken;
    slice_march1(vol, table, occupancy, p, s.ro.x, s.ro.y, s.ro.z, s.rd.x, s.rd.y, s.rd.z, s.k,
                 s.last, s.dk, s.exponent, s.inv_da, s.live, &r, &g, &bl, &a, &taken);
    size_t pixel = (size_t)v * p->view.compact_width + u;
    out[pixel] = (float4)(r, g, bl, a);
    samples_out[pixel] = (uint)taken;
}

__kernel void slices_scalar(__global const VOXEL *vol, __global const float *table,
                            __global const uchar *occupancy, __global const uint *gradients,
                            ivr_params params, __global float4 *out, __global uint *samples_out) {
    (void)gradients; /* unlit */
    const ivr_params *p = &params;
    int u = p->view.rect.x + (int)get_global_id(0), v = p->view.rect.y + (int)get_global_id(1);
    if (u >= p->view.rect.z || v >= p->view.rect.w)
        return;
    slices_pixel(u, v, vol, table, occupancy, p, out, samples_out);
}

/* The tile of compact pixels from (ub, vb), as the ray caster's tiles. */
__kernel void slices(__global const VOXEL *vol, __global const float *table,
                     __global const uchar *occupancy, __global const uint *gradients,
                     ivr_params params, __global float4 *out, __global uint *samples_out) {
    (void)gradients; /* unlit */
    const ivr_params *p = &params;
    int4 rect = p->view.rect, dims = p->brick.dims;
    int ub = rect.x + RAYCAST_TILE_W * (int)get_global_id(0);
    int vb = rect.y + RAYCAST_TILE_H * (int)get_global_id(1);
    if (ub >= rect.z || vb >= rect.w)
        return;
    /* Packets index voxels with 32-bit ints: a larger brick goes pixel by pixel. */
    long words = (long)dims.x * dims.y * dims.z * (long)sizeof(VOXEL);
    if (words > 0x7fffff00L) {
        for (int l = 0; l < LANES; l++) {
            int u = ub + l % RAYCAST_TILE_W, v = vb + l / RAYCAST_TILE_W;
            if (u < rect.z && v < rect.w)
                slices_pixel(u, v, vol, table, occupancy, p, out, samples_out);
        }
        return;
    }
    float a_rox[LANES], a_roy[LANES], a_roz[LANES], a_rdx[LANES], a_rdy[LANES], a_rdz[LANES];
    float a_exp[LANES], a_ida[LANES];
    int a_k[LANES], a_last[LANES], a_dk[LANES], a_live[LANES];
    for (int l = 0; l < LANES; l++) {
        slice_start s = slice_setup(ub + l % RAYCAST_TILE_W, vb + l / RAYCAST_TILE_W, p);
        a_rox[l] = s.ro.x, a_roy[l] = s.ro.y, a_roz[l] = s.ro.z;
        a_rdx[l] = s.rd.x, a_rdy[l] = s.rd.y, a_rdz[l] = s.rd.z;
        a_exp[l] = s.exponent, a_ida[l] = s.inv_da;
        a_k[l] = s.k, a_last[l] = s.last, a_dk[l] = s.dk, a_live[l] = s.live ? -1 : 0;
    }
    FV r, g, bl, a;
    IV taken;
    LANE_FN(slice_march)
    (vol, table, occupancy, p, VLOAD(0, a_rox), VLOAD(0, a_roy), VLOAD(0, a_roz), VLOAD(0, a_rdx),
     VLOAD(0, a_rdy), VLOAD(0, a_rdz), VLOAD(0, a_k), VLOAD(0, a_last), VLOAD(0, a_dk),
     VLOAD(0, a_exp), VLOAD(0, a_ida), VLOAD(0, a_live), &r, &g, &bl, &a, &taken);
    float a_r[LANES], a_g[LANES], a_b[LANES], a_a[LANES];
    int a_n[LANES];
    VSTORE(r, 0, a_r);
    VSTORE(g, 0, a_g);
    VSTORE(bl, 0, a_b);
    VSTORE(a, 0, a_a);
    VSTORE(taken, 0, a_n);
    for (int l = 0; l < LANES; l++) {
        int u = ub + l % RAYCAST_TILE_W, v = vb + l / RAYCAST_TILE_W;
        if (u < rect.z && v < rect.w) {
            size_t pixel = (size_t)v * p->view.compact_width + u;
            out[pixel] = (float4)(a_r[l], a_g[l], a_b[l], a_a[l]);
            samples_out[pixel] = (uint)a_n[l];
        }
    }
}
