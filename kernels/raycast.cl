/* The ray caster (paper §3.6). One work item per pixel of a pixel lattice:
 * compact pixel (u, v) is screen pixel (sx*u + ox, sy*v + oy). Samples lie
 * on the global lattice t_k = k*step along each ray (from the eye, or from
 * the eye plane when orthographic) and a brick takes exactly those with t in
 * its own [t_enter, t_exit), so adjacent bricks together take every sample
 * once. Front-to-back, premultiplied RGBA out; early ray termination;
 * empty-space skipping over a coarse occupancy grid that stays on the
 * lattice, so skipping never changes the image (occ_block 0 turns it off).
 *
 * Two kernels with the same arguments (ivr_params, kernels/params.h) and
 * the same image:
 *  - raycast_scalar: one work item per pixel (global size = the rect), for
 *    GPUs;
 *  - raycast: one work item per tile of RAYCAST_TILE_W x RAYCAST_TILE_H =
 *    LANES pixels (global size = the rect in tiles), marching the tile's
 *    rays together as float_LANES_/int_LANES_ vectors with per-lane masks.
 *    CPU OpenCL does not vectorise a per-pixel loop; this is ~10x faster on
 *    PoCL. The host picks LANES (4, 8 or 16) and the tile width to fit the
 *    device's vector registers (docs/design.md: Performance). Every lane
 *    repeats the scalar arithmetic expression for expression (lanes.cl holds
 *    it once for both), so the images and sample counts agree bit for bit (a
 *    non-integer specular power, through exp2/log2, may differ in the last
 *    bit). */

#ifndef RAYCAST_TILE_W
#define RAYCAST_TILE_W 4
#endif
#define RAYCAST_TILE_H (LANES / RAYCAST_TILE_W)
#define VLOAD IVR_CAT(vload, LANES)
#define VSTORE IVR_CAT(vstore, LANES)

/* Slab test; the same arithmetic on both sides of a shared face gives the
 * same t, which is what makes the half-open intervals tile. */
inline int ray_box(float4 ro, float4 inv_rd, float4 lo, float4 hi, float *t0, float *t1) {
    float4 ta = (lo - ro) * inv_rd, tb = (hi - ro) * inv_rd;
    float4 tmin = fmin(ta, tb), tmax = fmax(ta, tb);
    *t0 = fmax(fmax(tmin.x, tmin.y), tmin.z);
    *t1 = fmin(fmin(tmax.x, tmax.y), tmax.z);
    return *t0 < *t1;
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

/* The kernels' buffers: the brick, the table, the empty-space grid, the
 * packed gradients (host/render/gradient.h; read only where march.gradients is
 * 1), the partial image and the per-pixel sample counts. */
#define RAYCAST_ARGS                                                                               \
    __global const VOXEL *vol, __global const float *table, __global const uchar *occupancy,       \
        __global const uint *gradients, const ivr_params *p, __global float4 *out,                 \
        __global uint *samples_out
#define RAYCAST_PASS vol, table, occupancy, gradients, p, out, samples_out

/* A ray of compact pixel (u, v), its first lattice step k and exit t1. */
typedef struct {
    float4 ro, rd, inv_rd;
    float t1;
    int k, hit;
} ray_start;

inline ray_start ray_setup(int u, int v, const ivr_params *p) {
    ray_start r;
    float t0;
    r.ro = lattice_ray(u, v, &p->view, &r.rd);
    r.inv_rd = reciprocal(r.rd);
    r.t1 = 0.0f;
    r.k = 0;
    r.hit = ray_box(r.ro, r.inv_rd, p->brick.box_lo, p->brick.box_hi, &t0, &r.t1);
    if (r.hit)
        r.k = first_step(fmax(t0, 0.0f), p->march.step);
    else
        r.t1 = 0.0f;
    return r;
}

/* One pixel, one ray: the reference the packet kernel matches. */
inline void raycast_pixel(int u, int v, RAYCAST_ARGS) {
    const ivr_brick_params *b = &p->brick;
    const ivr_march_params *m = &p->march;
    size_t pixel = (size_t)v * p->view.compact_width + u;
    ray_start r = ray_setup(u, v, p);
    float4 acc = (float4)(0.0f);
    uint taken = 0;
    /* Pre-integration (docs/design.md: Pre-integrated classification): the
     * value of the previous lattice step, `need_prev` when it must be read
     * afresh (the ray's first sample, after a skip), and `open` while the
     * segment from it may be visible, which no skip may then jump. */
    int pre = p->tf.pre_entries > 0, need_prev = 1, open = 1;
    float prev = 0.0f;
    for (int k = r.k; r.hit;) {
        float t = (float)k * m->step;
        if (t >= r.t1)
            break;
        float4 q = (r.ro + t * r.rd - b->origin) * b->inv_spacing;
        float4 f;
        int4 c = cell_of(q, b->dims, &f);
        int4 bk = block_of(c, m->occ_block);
        int in_empty = m->occ_block > 0 &&
                       !occupancy[((size_t)bk.z * m->occ_dims.y + bk.y) * m->occ_dims.x + bk.x];
        if (in_empty && !(pre && open)) {
            /* Jump to the last lattice step before the block's exit; that
             * one is taken normally, which keeps rounding at the face safe. */
            float4 blo = b->origin + convert_float4(bk * m->occ_block) * b->spacing;
            float4 bhi =
                b->origin + convert_float4(min((bk + 1) * m->occ_block, b->dims - 1)) * b->spacing;
            float ex = box_exit1(r.ro.x, r.ro.y, r.ro.z, r.inv_rd.x, r.inv_rd.y, r.inv_rd.z, blo.x,
                                 blo.y, blo.z, bhi.x, bhi.y, bhi.z);
            k = max(k + 1, (int)floor(ex / m->step));
            need_prev = 1;
            continue;
        }
        taken++;
        float value = trilinear_cell(vol, b->dims, c, f);
        float4 s;
        if (pre) {
            if (need_prev) {
                float4 qp = (r.ro + (float)(k - 1) * m->step * r.rd - b->origin) * b->inv_spacing;
                prev = trilinear(vol, b->dims, qp);
            }
            s = pre_lookup(table, p->tf, prev, value);
            prev = value, need_prev = 0, open = !in_empty;
        } else {
            s = tf_lookup(table, p->tf, value);
        }
        if (s.w > 0.0f) {
            if (m->shade) {
                float4 g;
                if (m->gradients) {
                    int4 d = b->dims;
                    float gx, gy, gz;
                    gradient_packed1(gradients, ((long)c.z * d.y + c.y) * d.x + c.x,
                                     d.y > 1 ? d.x : 0, d.z > 1 ? (long)d.x * d.y : 0, d.x > 1, f.x,
                                     f.y, f.z, &gx, &gy, &gz);
                    g = (float4)(gx, gy, gz, 0.0f) * (0.5f * b->inv_spacing);
                } else {
                    g = gradient(vol, b->dims, q, b->inv_spacing);
                }
                float sr = s.x, sg = s.y, sb = s.z;
                shade1(&sr, &sg, &sb, g.x, g.y, g.z, r.rd.x, r.rd.y, r.rd.z, m->shading);
                s.xyz = (float3)(sr, sg, sb);
            }
            float w = (1.0f - acc.w) * s.w;
            acc.xyz += w * s.xyz;
            acc.w += w;
            if (acc.w >= m->ert)
                break;
        }
        k++;
    }
    out[pixel] = acc;
    samples_out[pixel] = taken;
}

__kernel void raycast_scalar(__global const VOXEL *vol, __global const float *table,
                             __global const uchar *occupancy, __global const uint *gradients,
                             ivr_params params, __global float4 *out, __global uint *samples_out) {
    const ivr_params *p = &params;
    int u = p->view.rect.x + (int)get_global_id(0), v = p->view.rect.y + (int)get_global_id(1);
    if (u >= p->view.rect.z || v >= p->view.rect.w)
        return;
    raycast_pixel(u, v, RAYCAST_PASS);
}

/* ---- The packet kernel: LANES rays per work item ---- */

/* Four consecutive voxels of a row, from voxel index idx on, per lane:
 * one word for 8-bit data, two for 16-bit, four floats for float data. */
typedef struct {
    UV w0, w1;
    FV f0, f1, f2, f3;
} voxel_row;

IVR_INLINE voxel_row row_load(__global const VOXEL *vol, IV idx) {
    voxel_row r;
    __global const uchar *bytes = (__global const uchar *)vol;
    r.w0 = r.w1 = (UV)(0);
    r.f0 = r.f1 = r.f2 = r.f3 = (FV)(0.0f);
    if (sizeof(VOXEL) == 1) {
        r.w0 = LANE_FN(gather_word)(bytes, idx);
    } else if (sizeof(VOXEL) == 2) {
        r.w0 = LANE_FN(gather_word)(bytes, idx * 2);
        r.w1 = LANE_FN(gather_word)(bytes, idx * 2 + 4);
    } else {
        __global const float *f = (__global const float *)vol;
        r.f0 = LANE_FN(gather_float)(f, idx);
        r.f1 = LANE_FN(gather_float)(f, idx + 1);
        r.f2 = LANE_FN(gather_float)(f, idx + 2);
        r.f3 = LANE_FN(gather_float)(f, idx + 3);
    }
    return r;
}

/* Voxel o (0..3) of a row, as float. */
IVR_INLINE FV row_pick(voxel_row r, IV o) {
    if (sizeof(VOXEL) == 1)
        return CONVERT_FV((r.w0 >> IVR_ITEM_SHIFT(o, 8u, 4)) & 0xffu);
    if (sizeof(VOXEL) == 2) {
        UV w = o >= 2 ? r.w1 : r.w0;
        return CONVERT_FV((w >> IVR_ITEM_SHIFT(o & 1, 16u, 2)) & 0xffffu);
    }
    return o == 0 ? r.f0 : o == 1 ? r.f1 : o == 2 ? r.f2 : r.f3;
}

/* The x-lerp of one row of a cell (trilinear_cell's first step): voxels o0
 * and o1 of the row, fraction f. */
IVR_INLINE FV row_lerp(voxel_row r, IV o0, IV o1, FV f) {
    FV c0 = row_pick(r, o0), c1 = row_pick(r, o1);
    return c0 + f * (c1 - c0);
}

/* row_lerp with voxel o0's value c0 already picked. */
IVR_INLINE FV pick_lerp(FV c0, voxel_row r, IV o1, FV f) {
    FV c1 = row_pick(r, o1);
    return c0 + f * (c1 - c0);
}

/* trilinear_cell's y and z steps from the x-lerps of rows (y0,z0), (y1,z0),
 * (y0,z1), (y1,z1). */
IVR_INLINE FV lerp_yz(FV c00, FV c10, FV c01, FV c11, FV fy, FV fz) {
    FV c0 = c00 + fy * (c10 - c00), c1 = c01 + fy * (c11 - c01);
    return c0 + fz * (c1 - c0);
}

/* Per lane: a if sel < 0, b if 0, c if 1, d otherwise. */
IVR_INLINE FV select4(IV sel, FV a, FV b, FV c, FV d) {
    return sel < 0 ? a : sel == 0 ? b : sel == 1 ? c : d;
}

/* A sample's cell: its corner, fractions, the four rows read from column wb
 * on (wb..wb+3 covers the columns of this cell and of the cells one step
 * either side in x), their x-lerps (l) and y-lerps (m). oy and oz step to
 * the cell's far row and plane, the same for every lane: cell_of keeps a
 * cell's corner below the brick's last point on an axis of two points or
 * more (so trilinear_cell's min(i + 1, d - 1) is i + 1), and on an axis
 * of one point the far row is the near one. Likewise o1 = o0 + 1, as the
 * packet kernel runs on bricks 4 or more points wide. */
typedef struct {
    IV ix, iy, iz, wb, base, o0, o1;
    int oy, oz;
    FV qx, qy, qz, fx, fy, fz;
    voxel_row r00, r10, r01, r11;
    FV p00, p10, p01, p11; /* voxel o1 of each row (voxel 2 in the gradient's inner case) */
    FV l00, l10, l01, l11, m0, m1;
} packet_cell;

/* Reads the cell of lattice point q and interpolates it as trilinear_cell
 * does; returns the value. */
IVR_INLINE FV packet_sample(__global const VOXEL *vol, int4 dims, FV qx, FV qy, FV qz, IV ix, IV iy,
                            IV iz, FV fx, FV fy, FV fz, packet_cell *c) {
    int slice = dims.x * dims.y;
    c->qx = qx, c->qy = qy, c->qz = qz, c->fx = fx, c->fy = fy, c->fz = fz;
    c->ix = ix, c->iy = iy, c->iz = iz;
    c->wb = clamp(ix - 1, 0, dims.x - 4);
    c->base = (iz * dims.y + iy) * dims.x + c->wb;
    c->oy = dims.y > 1 ? dims.x : 0, c->oz = dims.z > 1 ? slice : 0;
    c->r00 = row_load(vol, c->base);
    c->r10 = row_load(vol, c->base + c->oy);
    c->r01 = row_load(vol, c->base + c->oz);
    c->r11 = row_load(vol, c->base + c->oy + c->oz);
    c->o0 = ix - c->wb, c->o1 = c->o0 + 1;
    c->p00 = row_pick(c->r00, c->o1), c->p10 = row_pick(c->r10, c->o1);
    c->p01 = row_pick(c->r01, c->o1), c->p11 = row_pick(c->r11, c->o1);
    FV a = row_pick(c->r00, c->o0);
    c->l00 = a + fx * (c->p00 - a);
    a = row_pick(c->r10, c->o0);
    c->l10 = a + fx * (c->p10 - a);
    a = row_pick(c->r01, c->o0);
    c->l01 = a + fx * (c->p01 - a);
    a = row_pick(c->r11, c->o0);
    c->l11 = a + fx * (c->p11 - a);
    c->m0 = c->l00 + fy * (c->l10 - c->l00), c->m1 = c->l01 + fy * (c->l11 - c->l01);
    return c->m0 + fz * (c->m1 - c->m0);
}

/* gradient() of the lanes in vis at the cell c, in lattice units (times 2). */
IVR_INLINE void packet_gradient(__global const VOXEL *vol, int4 dims, const packet_cell *c, IV vis,
                                FV *gx, FV *gy, FV *gz) {
    int slice = dims.x * dims.y;
    /* gradient(): the six neighbours' cells, as cell_of finds
     * them, lie within one row either side (a cell two ahead
     * only when its fraction is 0, whose far voxel then has
     * weight 0 and any finite value will do). Each is
     * interpolated exactly as trilinear_cell does; the x-lerps of
     * rows and y-lerps of planes it shares with this cell are
     * reused, not recomputed. Rows iy-1, iy+2 and planes iz-1,
     * iz+2 (clamped) complete the neighbourhood. */
    IV om = (max(c->iy - 1, 0) - c->iy) * dims.x,
       op = (min(c->iy + 2, dims.y - 1) - c->iy) * dims.x;
    voxel_row rm0 = row_load(vol, c->base + om), rm1 = row_load(vol, c->base + om + c->oz);
    voxel_row rp0 = row_load(vol, c->base + op), rp1 = row_load(vol, c->base + op + c->oz);
    om = (max(c->iz - 1, 0) - c->iz) * slice, op = (min(c->iz + 2, dims.z - 1) - c->iz) * slice;
    voxel_row pm0 = row_load(vol, c->base + om), pm1 = row_load(vol, c->base + om + c->oy);
    voxel_row pp0 = row_load(vol, c->base + op), pp1 = row_load(vol, c->base + op + c->oy);
    FV fpx, fpy, fpz;
    IV ipx = LANE_FN(cell_of)(c->qx + 1.0f, dims.x, &fpx);
    IV ipy = LANE_FN(cell_of)(c->qy + 1.0f, dims.y, &fpy);
    IV ipz = LANE_FN(cell_of)(c->qz + 1.0f, dims.z, &fpz);
    IV inner = (c->ix >= 1) & (c->ix <= dims.x - 3) & (c->iy >= 1) & (c->iy <= dims.y - 3) &
               (c->iz >= 1) & (c->iz <= dims.z - 3) & (ipx == c->ix + 1) & (ipy == c->iy + 1) &
               (ipz == c->iz + 1);
    FV mm, mp;
    if (!LANE_FN(any_set)(vis & ~inner)) {
        /* Every lane one cell inside every face: cell_of(q - e)
         * is i - 1 with the same fraction (q - 1 and both
         * differences are exact), cell_of(q + e) is i + 1
         * (checked: q + 1 may round up to an integer), the rows
         * and planes are iy-1..iy+2 and iz-1..iz+2 in order, and
         * wb = ix - 1, so voxels 0..3 of a row are columns
         * ix-1..ix+2. The same arithmetic, fixed positions. */
        const IV v0 = 0, v1 = 1, v2 = 2, v3 = 3;
        *gx =
            lerp_yz(pick_lerp(c->p00, c->r00, v3, fpx), pick_lerp(c->p10, c->r10, v3, fpx),
                    pick_lerp(c->p01, c->r01, v3, fpx), pick_lerp(c->p11, c->r11, v3, fpx), c->fy,
                    c->fz) -
            lerp_yz(row_lerp(c->r00, v0, v1, c->fx), row_lerp(c->r10, v0, v1, c->fx),
                    row_lerp(c->r01, v0, v1, c->fx), row_lerp(c->r11, v0, v1, c->fx), c->fy, c->fz);
        FV lm0 = row_lerp(rm0, v1, v2, c->fx), lm1 = row_lerp(rm1, v1, v2, c->fx);
        FV lp0 = row_lerp(rp0, v1, v2, c->fx), lp1 = row_lerp(rp1, v1, v2, c->fx);
        *gy = lerp_yz(c->l10, lp0, c->l11, lp1, fpy, c->fz) -
              lerp_yz(lm0, c->l00, lm1, c->l01, c->fy, c->fz);
        FV a0 = row_lerp(pm0, v1, v2, c->fx), a1 = row_lerp(pm1, v1, v2, c->fx);
        mm = a0 + c->fy * (a1 - a0);
        a0 = row_lerp(pp0, v1, v2, c->fx), a1 = row_lerp(pp1, v1, v2, c->fx);
        mp = a0 + c->fy * (a1 - a0);
        *gz = (c->m1 + fpz * (mp - c->m1)) - (mm + c->fz * (c->m0 - mm));
    } else {
        FV fm;
        IV ip, im, jp, jm;
        /* x: the same rows, other columns. */
        im = LANE_FN(cell_of)(c->qx - 1.0f, dims.x, &fm);
        jp = min(min(ipx + 1, dims.x - 1) - c->wb, 3);
        jm = clamp(min(im + 1, dims.x - 1) - c->wb, 0, 3);
        ip = min(ipx - c->wb, 3);
        im = clamp(im - c->wb, 0, 3);
        *gx = lerp_yz(row_lerp(c->r00, ip, jp, fpx), row_lerp(c->r10, ip, jp, fpx),
                      row_lerp(c->r01, ip, jp, fpx), row_lerp(c->r11, ip, jp, fpx), c->fy, c->fz) -
              lerp_yz(row_lerp(c->r00, im, jm, fm), row_lerp(c->r10, im, jm, fm),
                      row_lerp(c->r01, im, jm, fm), row_lerp(c->r11, im, jm, fm), c->fy, c->fz);
        /* y: the x-lerps of rows iy-1 .. iy+2. */
        FV lm0 = row_lerp(rm0, c->o0, c->o1, c->fx), lm1 = row_lerp(rm1, c->o0, c->o1, c->fx);
        FV lp0 = row_lerp(rp0, c->o0, c->o1, c->fx), lp1 = row_lerp(rp1, c->o0, c->o1, c->fx);
        im = LANE_FN(cell_of)(c->qy - 1.0f, dims.y, &fm);
        jp = min(ipy + 1, dims.y - 1) - c->iy, jm = min(im + 1, dims.y - 1) - c->iy;
        ip = ipy - c->iy, im -= c->iy;
        *gy = lerp_yz(select4(ip, lm0, c->l00, c->l10, lp0), select4(jp, lm0, c->l00, c->l10, lp0),
                      select4(ip, lm1, c->l01, c->l11, lp1), select4(jp, lm1, c->l01, c->l11, lp1),
                      fpy, c->fz) -
              lerp_yz(select4(im, lm0, c->l00, c->l10, lp0), select4(jm, lm0, c->l00, c->l10, lp0),
                      select4(im, lm1, c->l01, c->l11, lp1), select4(jm, lm1, c->l01, c->l11, lp1),
                      fm, c->fz);
        /* z: the y-lerps of planes iz-1 .. iz+2. */
        FV a0 = row_lerp(pm0, c->o0, c->o1, c->fx), a1 = row_lerp(pm1, c->o0, c->o1, c->fx);
        mm = a0 + c->fy * (a1 - a0);
        a0 = row_lerp(pp0, c->o0, c->o1, c->fx), a1 = row_lerp(pp1, c->o0, c->o1, c->fx);
        mp = a0 + c->fy * (a1 - a0);
        im = LANE_FN(cell_of)(c->qz - 1.0f, dims.z, &fm);
        jp = min(ipz + 1, dims.z - 1) - c->iz, jm = min(im + 1, dims.z - 1) - c->iz;
        ip = ipz - c->iz, im -= c->iz;
        FV c0 = select4(ip, mm, c->m0, c->m1, mp), c1 = select4(jp, mm, c->m0, c->m1, mp);
        *gz = c0 + fpz * (c1 - c0);
        c0 = select4(im, mm, c->m0, c->m1, mp), c1 = select4(jm, mm, c->m0, c->m1, mp);
        *gz = *gz - (c0 + fm * (c1 - c0));
    }
}

/* The rays of the tile at compact pixel (ub, vb). `shaded` is a constant
 * where inlined, so that the unshaded loop is compiled apart and carries
 * none of the gradient's register pressure (~10% faster). */
IVR_INLINE void raycast_packet(int ub, int vb, const int shaded, RAYCAST_ARGS) {
    const ivr_brick_params *b = &p->brick;
    const ivr_march_params *m = &p->march;
    int4 dims = b->dims;
    /* Set up each lane's ray exactly as the scalar kernel does. */
    float a_rox[LANES], a_roy[LANES], a_roz[LANES], a_rdx[LANES], a_rdy[LANES], a_rdz[LANES];
    float a_irx[LANES], a_iry[LANES], a_irz[LANES], a_t1[LANES];
    int a_k[LANES], a_live[LANES];
    for (int l = 0; l < LANES; l++) {
        int u = ub + l % RAYCAST_TILE_W, v = vb + l / RAYCAST_TILE_W;
        ray_start r = ray_setup(u, v, p);
        a_live[l] = u < p->view.rect.z && v < p->view.rect.w && r.hit ? -1 : 0;
        a_rox[l] = r.ro.x, a_roy[l] = r.ro.y, a_roz[l] = r.ro.z;
        a_rdx[l] = r.rd.x, a_rdy[l] = r.rd.y, a_rdz[l] = r.rd.z;
        a_irx[l] = r.inv_rd.x, a_iry[l] = r.inv_rd.y, a_irz[l] = r.inv_rd.z;
        a_t1[l] = r.t1, a_k[l] = r.k;
    }
    FV rox = VLOAD(0, a_rox), roy = VLOAD(0, a_roy), roz = VLOAD(0, a_roz);
    FV rdx = VLOAD(0, a_rdx), rdy = VLOAD(0, a_rdy), rdz = VLOAD(0, a_rdz);
    FV irx = VLOAD(0, a_irx), iry = VLOAD(0, a_iry), irz = VLOAD(0, a_irz);
    FV t1 = VLOAD(0, a_t1);
    IV k = VLOAD(0, a_k), live = VLOAD(0, a_live);

    FV acc_r = 0.0f, acc_g = 0.0f, acc_b = 0.0f, acc_a = 0.0f;
    IV taken = 0;
    int occ_block = m->occ_block;
    int4 occ_dims = m->occ_dims;
    int blocks = occ_dims.x * occ_dims.y * occ_dims.z;
    int occ_shift = 31 - clz(max(occ_block, 1));
    int occ_pow2 = occ_block > 0 && (1 << occ_shift) == occ_block;
    IV cur_block = -1, cur_occ = 0;
    /* Pre-integration, per lane as raycast_pixel: prev, need_prev, open. */
    int pre = p->tf.pre_entries > 0;
    FV prev = 0.0f;
    IV need_prev = -1, open = -1, in_empty = 0;

    while (LANE_FN(any_set)(live)) {
        FV t = CONVERT_FV(k) * m->step;
        live &= ~(t >= t1);
        if (!LANE_FN(any_set)(live))
            break;
        FV qx = (rox + t * rdx - b->origin.x) * b->inv_spacing.x;
        FV qy = (roy + t * rdy - b->origin.y) * b->inv_spacing.y;
        FV qz = (roz + t * rdz - b->origin.z) * b->inv_spacing.z;
        FV fx, fy, fz;
        IV ix = LANE_FN(cell_of)(qx, dims.x, &fx);
        IV iy = LANE_FN(cell_of)(qy, dims.y, &fy);
        IV iz = LANE_FN(cell_of)(qz, dims.z, &fz);
        IV smp = live;
        if (occ_block > 0) {
            IV bx, by, bz;
            if (occ_pow2) {
                bx = ix >> occ_shift, by = iy >> occ_shift, bz = iz >> occ_shift;
            } else {
                bx = ix / occ_block, by = iy / occ_block, bz = iz / occ_block;
            }
            /* Read the grid only when a lane has entered another block. */
            IV bi = (bz * occ_dims.y + by) * occ_dims.x + bx;
            IV moved = live & (bi != cur_block);
            if (LANE_FN(any_set)(moved)) {
                cur_occ = moved ? LANE_FN(occupancy_of)(occupancy, blocks, bi) : cur_occ;
                cur_block = moved ? bi : cur_block;
            }
            in_empty = live & (cur_occ == 0);
            IV empty = pre ? in_empty & ~open : in_empty;
            if (LANE_FN(any_set)(empty)) {
                FV lox = b->origin.x + CONVERT_FV(bx * occ_block) * b->spacing.x;
                FV loy = b->origin.y + CONVERT_FV(by * occ_block) * b->spacing.y;
                FV loz = b->origin.z + CONVERT_FV(bz * occ_block) * b->spacing.z;
                FV hix =
                    b->origin.x + CONVERT_FV(min((bx + 1) * occ_block, dims.x - 1)) * b->spacing.x;
                FV hiy =
                    b->origin.y + CONVERT_FV(min((by + 1) * occ_block, dims.y - 1)) * b->spacing.y;
                FV hiz =
                    b->origin.z + CONVERT_FV(min((bz + 1) * occ_block, dims.z - 1)) * b->spacing.z;
                FV ex =
                    LANE_FN(box_exit)(rox, roy, roz, irx, iry, irz, lox, loy, loz, hix, hiy, hiz);
                IV kn = CONVERT_IV(floor(ex / m->step));
                k = empty ? max(k + 1, kn) : k;
                need_prev |= empty;
                smp &= ~empty;
                if (!LANE_FN(any_set)(smp))
                    continue;
            }
        }
        taken -= smp;

        packet_cell c;
        FV value = packet_sample(vol, dims, qx, qy, qz, ix, iy, iz, fx, fy, fz, &c);
        IV entry;
        FV frac, front_frac = 0.0f, sr, sg, sb, sa;
        if (pre) {
            IV fetch = smp & need_prev;
            if (LANE_FN(any_set)(fetch)) {
                /* The previous lattice step's value, as the step before computed it. */
                FV tp = CONVERT_FV(k - 1) * m->step;
                FV px = (rox + tp * rdx - b->origin.x) * b->inv_spacing.x;
                FV py = (roy + tp * rdy - b->origin.y) * b->inv_spacing.y;
                FV pz = (roz + tp * rdz - b->origin.z) * b->inv_spacing.z;
                FV gx, gy, gz;
                IV jx = LANE_FN(cell_of)(px, dims.x, &gx);
                IV jy = LANE_FN(cell_of)(py, dims.y, &gy);
                IV jz = LANE_FN(cell_of)(pz, dims.z, &gz);
                packet_cell cp;
                FV pv = packet_sample(vol, dims, px, py, pz, jx, jy, jz, gx, gy, gz, &cp);
                prev = fetch ? pv : prev;
            }
            sa = LANE_FN(pre_alpha)(table, p->tf, prev, value, &entry, &front_frac, &frac);
            prev = smp ? value : prev;
            need_prev &= ~smp;
            open = smp ? ~in_empty : open;
        } else {
            sa = LANE_FN(tf_alpha)(table, p->tf, value, &entry, &frac);
        }
        IV vis = smp & (sa > 0.0f);
        if (LANE_FN(any_set)(vis)) {
            if (pre)
                LANE_FN(pre_colour)(table, p->tf, entry, frac, &sr, &sg, &sb);
            else
                LANE_FN(tf_colour)(table, entry, frac, &sr, &sg, &sb);
            if (shaded) {
                FV gx, gy, gz;
                if (m->gradients)
                    LANE_FN(gradient_packed)
                (gradients, c.base + c.o0, c.oy, c.oz, 1, c.fx, c.fy, c.fz, &gx, &gy, &gz);
                else packet_gradient(vol, dims, &c, vis, &gx, &gy, &gz);
                /* (g * 0.5) * s as one product: halving is exact. */
                gx = gx * (0.5f * b->inv_spacing.x);
                gy = gy * (0.5f * b->inv_spacing.y);
                gz = gz * (0.5f * b->inv_spacing.z);
                LANE_FN(shade)(&sr, &sg, &sb, gx, gy, gz, rdx, rdy, rdz, m->shading);
            }
            /* The weight masked to +0 outside vis adds exactly nothing: one AND
             * instead of a select per channel (PoCL's LLVM narrows and widens
             * the mask for each). Unshaded colours come from the table and
             * are finite; shaded ones of lanes outside vis may not be (their
             * gradient is not computed), so they are masked too. */
            FV w = AS_FV(AS_IV((1.0f - acc_a) * sa) & vis);
            if (shaded) {
                sr = AS_FV(AS_IV(sr) & vis);
                sg = AS_FV(AS_IV(sg) & vis);
                sb = AS_FV(AS_IV(sb) & vis);
            }
            acc_r = acc_r + w * sr;
            acc_g = acc_g + w * sg;
            acc_b = acc_b + w * sb;
            acc_a = acc_a + w;
            live &= ~(vis & (acc_a >= m->ert));
        }
        k -= smp;
    }

    float a_r[LANES], a_g[LANES], a_b[LANES], a_a[LANES];
    uint a_n[LANES];
    VSTORE(acc_r, 0, a_r);
    VSTORE(acc_g, 0, a_g);
    VSTORE(acc_b, 0, a_b);
    VSTORE(acc_a, 0, a_a);
    VSTORE(AS_UV(taken), 0, a_n);
    for (int l = 0; l < LANES; l++) {
        int u = ub + l % RAYCAST_TILE_W, v = vb + l / RAYCAST_TILE_W;
        if (u < p->view.rect.z && v < p->view.rect.w) {
            size_t pixel = (size_t)v * p->view.compact_width + u;
            out[pixel] = (float4)(a_r[l], a_g[l], a_b[l], a_a[l]);
            samples_out[pixel] = a_n[l];
        }
    }
}

__kernel void raycast(__global const VOXEL *vol, __global const float *table,
                      __global const uchar *occupancy, __global const uint *gradients,
                      ivr_params params, __global float4 *out, __global uint *samples_out) {
    const ivr_params *p = &params;
    int4 rect = p->view.rect, dims = p->brick.dims;
    int ub = rect.x + RAYCAST_TILE_W * (int)get_global_id(0);
    int vb = rect.y + RAYCAST_TILE_H * (int)get_global_id(1);
    if (ub >= rect.z || vb >= rect.w)
        return;
    /* Rows are read four voxels at a time with 32-bit indices: bricks too
     * narrow or too large for that take the scalar path, pixel by pixel. */
    long words = (long)dims.x * dims.y * dims.z * (sizeof(VOXEL) == 2 ? 2 : 1);
    if (dims.x < 4 || words > 0x7fffff00L) {
        for (int l = 0; l < LANES; l++) {
            int u = ub + l % RAYCAST_TILE_W, v = vb + l / RAYCAST_TILE_W;
            if (u < rect.z && v < rect.w)
                raycast_pixel(u, v, RAYCAST_PASS);
        }
        return;
    }
    if (p->march.shade)
        raycast_packet(ub, vb, 1, RAYCAST_PASS);
    else
        raycast_packet(ub, vb, 0, RAYCAST_PASS);
}
