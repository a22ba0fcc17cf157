/* The ray caster (paper §3.6). One work item per pixel of a pixel lattice:
 * compact pixel (u, v) is screen pixel (sx*u + ox, sy*v + oy). Samples lie
 * on the global lattice t_k = k*step along each ray (from the eye, or from
 * the eye plane when orthographic) and a brick takes exactly those with t in
 * its own [t_enter, t_exit), so adjacent bricks together take every sample
 * once. Front-to-back, premultiplied RGBA out; early ray termination;
 * empty-space skipping over a coarse occupancy grid that stays on the
 * lattice, so skipping never changes the image (occ_block 0 turns it off).
 *
 * Two kernels with the same arguments and the same image:
 *  - raycast_scalar: one work item per pixel (global size = the rect);
 *  - raycast: one work item per tile of RAYCAST_TILE_W x RAYCAST_TILE_H
 *    pixels (global size = the rect in tiles), marching the 16 rays of the
 *    tile together as float16/int16 lanes with per-lane masks. CPU OpenCL
 *    does not vectorise a per-pixel loop; this is ~10x faster on PoCL. Every
 *    lane repeats the scalar arithmetic expression for expression, so the
 *    images and sample counts agree bit for bit (a non-integer specular
 *    power, which goes through exp2/log2, may differ in the last bit). */

#define RAYCAST_TILE_W 4
#define RAYCAST_TILE_H 4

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

#define RAYCAST_ARGS                                                                               \
    __global const VOXEL *vol, int4 dims, float4 origin, float4 spacing, float4 inv_spacing,       \
        float4 box_lo, float4 box_hi, __global const float4 *table, int entries, float tf_lo,      \
        float tf_scale, __global const uchar *occupancy, int4 occ_dims, int occ_block, float4 eye, \
        float4 forward, float4 right, float4 up, float half_w, float half_h, int width,            \
        int height, int perspective, int4 lattice, int4 rect, int compact_width, float step,       \
        float ert, int shade_on, float4 shading, __global float4 *out, __global uint *samples_out
#define RAYCAST_PASS                                                                               \
    vol, dims, origin, spacing, inv_spacing, box_lo, box_hi, table, entries, tf_lo, tf_scale,      \
        occupancy, occ_dims, occ_block, eye, forward, right, up, half_w, half_h, width, height,    \
        perspective, lattice, rect, compact_width, step, ert, shade_on, shading, out, samples_out

/* The ray of compact pixel (u, v); returns 1 with its first lattice step k
 * and exit distance t1 if it meets the box. */
inline int ray_setup(int u, int v, float4 eye, float4 forward, float4 right, float4 up,
                     float half_w, float half_h, int width, int height, int perspective,
                     int4 lattice, float4 box_lo, float4 box_hi, float step, float4 *ro_out,
                     float4 *rd_out, float4 *inv_rd_out, float *t1_out, int *k_out) {
    float4 rd;
    float4 ro = pixel_ray((float)(lattice.x * u + lattice.z), (float)(lattice.y * v + lattice.w),
                          width, height, half_w, half_h, perspective, eye, forward, right, up, &rd);
    float4 inv_rd = reciprocal(rd);
    float t0, t1;
    *ro_out = ro;
    *rd_out = rd;
    *inv_rd_out = inv_rd;
    if (!ray_box(ro, inv_rd, box_lo, box_hi, &t0, &t1))
        return 0;
    *t1_out = t1;
    *k_out = first_step(fmax(t0, 0.0f), step);
    return 1;
}

/* One pixel, one ray: the reference the packet kernel matches. */
inline void raycast_pixel(int u, int v, RAYCAST_ARGS) {
    size_t pixel = (size_t)v * compact_width + u;
    float4 ro, rd, inv_rd;
    float t1;
    int k;
    float4 acc = (float4)(0.0f);
    uint taken = 0;
    if (ray_setup(u, v, eye, forward, right, up, half_w, half_h, width, height, perspective,
                  lattice, box_lo, box_hi, step, &ro, &rd, &inv_rd, &t1, &k)) {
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

__kernel void raycast_scalar(RAYCAST_ARGS) {
    int u = rect.x + (int)get_global_id(0), v = rect.y + (int)get_global_id(1);
    if (u >= rect.z || v >= rect.w)
        return;
    raycast_pixel(u, v, RAYCAST_PASS);
}

/* box_exit per lane. */
IVR_INLINE float16 box_exit16(float16 rox, float16 roy, float16 roz, float16 irx, float16 iry,
                              float16 irz, float16 lox, float16 loy, float16 loz, float16 hix,
                              float16 hiy, float16 hiz) {
    float16 tx = fmax((lox - rox) * irx, (hix - rox) * irx);
    float16 ty = fmax((loy - roy) * iry, (hiy - roy) * iry);
    float16 tz = fmax((loz - roz) * irz, (hiz - roz) * irz);
    return fmin(fmin(tx, ty), tz);
}

/* Occupancy byte of block index bi per lane, read as words that stay inside
 * the grid (it has at least 4 bytes) so no padding is needed. */
IVR_INLINE int16 occupancy16(__global const uchar *occupancy, int blocks, int16 bi) {
    if (blocks < 4) {
#define IVR_W(n) (int)occupancy[bi.s##n]
        return (int16)(IVR_LANES16(IVR_W));
#undef IVR_W
    }
    int16 base = min(bi, blocks - 4);
    uint16 w = gather_word16(occupancy, base);
    return as_int16((w >> IVR_ITEM_SHIFT(bi - base, 8u, 4)) & 0xffu);
}

/* Voxel index of the 4-voxel row (y, z) starting at column wb. */
IVR_INLINE int16 row_index16(int4 dims, int16 wb, int16 y, int16 z) {
    return (z * dims.y + y) * dims.x + wb;
}

/* The 16 rays of the tile at compact pixel (ub, vb). `shaded` (shade_on)
 * is a constant where inlined, so that the unshaded loop is compiled apart
 * and carries none of the gradient's register pressure (~10% faster). */
IVR_INLINE void raycast_packet(int ub, int vb, const int shaded, RAYCAST_ARGS) {
    /* Set up each lane's ray exactly as the scalar kernel does. */
    float a_rox[16], a_roy[16], a_roz[16], a_rdx[16], a_rdy[16], a_rdz[16];
    float a_irx[16], a_iry[16], a_irz[16], a_t1[16];
    int a_k[16], a_live[16];
    for (int l = 0; l < 16; l++) {
        int u = ub + l % RAYCAST_TILE_W, v = vb + l / RAYCAST_TILE_W;
        float4 ro, rd, ir;
        float t1 = 0.0f;
        int k = 0;
        int hit = ray_setup(u, v, eye, forward, right, up, half_w, half_h, width, height,
                            perspective, lattice, box_lo, box_hi, step, &ro, &rd, &ir, &t1, &k);
        a_live[l] = u < rect.z && v < rect.w && hit ? -1 : 0;
        a_rox[l] = ro.x, a_roy[l] = ro.y, a_roz[l] = ro.z;
        a_rdx[l] = rd.x, a_rdy[l] = rd.y, a_rdz[l] = rd.z;
        a_irx[l] = ir.x, a_iry[l] = ir.y, a_irz[l] = ir.z;
        a_t1[l] = t1, a_k[l] = k;
    }
    float16 rox = vload16(0, a_rox), roy = vload16(0, a_roy), roz = vload16(0, a_roz);
    float16 rdx = vload16(0, a_rdx), rdy = vload16(0, a_rdy), rdz = vload16(0, a_rdz);
    float16 irx = vload16(0, a_irx), iry = vload16(0, a_iry), irz = vload16(0, a_irz);
    float16 t1 = vload16(0, a_t1);
    int16 k = vload16(0, a_k), live = vload16(0, a_live);

    float16 acc_r = 0.0f, acc_g = 0.0f, acc_b = 0.0f, acc_a = 0.0f;
    int16 taken = 0;
    int blocks = occ_dims.x * occ_dims.y * occ_dims.z;
    int occ_shift = 31 - clz(max(occ_block, 1));
    int occ_pow2 = occ_block > 0 && (1 << occ_shift) == occ_block;
    int16 cur_block = -1, cur_occ = 0;
    int slice = dims.x * dims.y;

    while (any(live)) {
        float16 t = convert_float16(k) * step;
        live &= ~(t >= t1);
        if (!any(live))
            break;
        float16 qx = (rox + t * rdx - origin.x) * inv_spacing.x;
        float16 qy = (roy + t * rdy - origin.y) * inv_spacing.y;
        float16 qz = (roz + t * rdz - origin.z) * inv_spacing.z;
        float16 fx, fy, fz;
        int16 ix = cell_of16(qx, dims.x, &fx);
        int16 iy = cell_of16(qy, dims.y, &fy);
        int16 iz = cell_of16(qz, dims.z, &fz);
        int16 smp = live;
        if (occ_block > 0) {
            int16 bx, by, bz;
            if (occ_pow2) {
                bx = ix >> occ_shift, by = iy >> occ_shift, bz = iz >> occ_shift;
            } else {
                bx = ix / occ_block, by = iy / occ_block, bz = iz / occ_block;
            }
            /* Read the grid only when a lane has entered another block. */
            int16 bi = (bz * occ_dims.y + by) * occ_dims.x + bx;
            int16 moved = live & (bi != cur_block);
            if (any(moved)) {
                cur_occ = moved ? occupancy16(occupancy, blocks, bi) : cur_occ;
                cur_block = moved ? bi : cur_block;
            }
            int16 empty = live & (cur_occ == 0);
            if (any(empty)) {
                float16 lox = origin.x + convert_float16(bx * occ_block) * spacing.x;
                float16 loy = origin.y + convert_float16(by * occ_block) * spacing.y;
                float16 loz = origin.z + convert_float16(bz * occ_block) * spacing.z;
                float16 hix =
                    origin.x + convert_float16(min((bx + 1) * occ_block, dims.x - 1)) * spacing.x;
                float16 hiy =
                    origin.y + convert_float16(min((by + 1) * occ_block, dims.y - 1)) * spacing.y;
                float16 hiz =
                    origin.z + convert_float16(min((bz + 1) * occ_block, dims.z - 1)) * spacing.z;
                float16 ex = box_exit16(rox, roy, roz, irx, iry, irz, lox, loy, loz, hix, hiy, hiz);
                int16 kn = convert_int16(floor(ex / step));
                k = empty ? max(k + 1, kn) : k;
                smp &= ~empty;
                if (!any(smp))
                    continue;
            }
        }
        taken -= smp;

        /* The cell's four rows, read from column wb on: wb..wb+3 covers the
         * columns of this cell and of the cells one step either side in x. */
        int16 wb = clamp(ix - 1, 0, dims.x - 4);
        int16 y1 = min(iy + 1, dims.y - 1), z1 = min(iz + 1, dims.z - 1);
        int16 base = row_index16(dims, wb, iy, iz);
        int16 oy = (y1 != iy) & dims.x, oz = (z1 != iz) & slice;
        voxel_row16 r00 = row_load16(vol, base);
        voxel_row16 r10 = row_load16(vol, base + oy);
        voxel_row16 r01 = row_load16(vol, base + oz);
        voxel_row16 r11 = row_load16(vol, base + oy + oz);
        int16 o0 = ix - wb, o1 = min(ix + 1, dims.x - 1) - wb;
        /* trilinear_cell, keeping its x-lerps (l) and y-lerps (m): the
         * gradient's cells share them. */
        float16 l00 = row_lerp16(r00, o0, o1, fx), l10 = row_lerp16(r10, o0, o1, fx);
        float16 l01 = row_lerp16(r01, o0, o1, fx), l11 = row_lerp16(r11, o0, o1, fx);
        float16 m0 = l00 + fy * (l10 - l00), m1 = l01 + fy * (l11 - l01);
        float16 value = m0 + fz * (m1 - m0);
        float16 sr, sg, sb, sa;
        tf_lookup16(table, entries, tf_lo, tf_scale, value, &sr, &sg, &sb, &sa);
        int16 vis = smp & (sa > 0.0f);
        if (any(vis)) {
            if (shaded) {
                /* gradient(): the six neighbours' cells, as cell_of finds
                 * them, lie within one row either side (a cell two ahead
                 * only when its fraction is 0, whose far voxel then has
                 * weight 0 and any finite value will do). Each is
                 * interpolated exactly as trilinear_cell does; the x-lerps of
                 * rows and y-lerps of planes it shares with this cell are
                 * reused, not recomputed. Rows iy-1, iy+2 and planes iz-1,
                 * iz+2 (clamped) complete the neighbourhood. */
                int16 om = (max(iy - 1, 0) - iy) * dims.x,
                      op = (min(iy + 2, dims.y - 1) - iy) * dims.x;
                voxel_row16 rm0 = row_load16(vol, base + om), rm1 = row_load16(vol, base + om + oz);
                voxel_row16 rp0 = row_load16(vol, base + op), rp1 = row_load16(vol, base + op + oz);
                om = (max(iz - 1, 0) - iz) * slice, op = (min(iz + 2, dims.z - 1) - iz) * slice;
                voxel_row16 pm0 = row_load16(vol, base + om), pm1 = row_load16(vol, base + om + oy);
                voxel_row16 pp0 = row_load16(vol, base + op), pp1 = row_load16(vol, base + op + oy);
                float16 fpx, fpy, fpz;
                int16 ipx = cell_of16(qx + 1.0f, dims.x, &fpx);
                int16 ipy = cell_of16(qy + 1.0f, dims.y, &fpy);
                int16 ipz = cell_of16(qz + 1.0f, dims.z, &fpz);
                int16 inner = (ix >= 1) & (ix <= dims.x - 3) & (iy >= 1) & (iy <= dims.y - 3) &
                              (iz >= 1) & (iz <= dims.z - 3) & (ipx == ix + 1) & (ipy == iy + 1) &
                              (ipz == iz + 1);
                float16 gx, gy, gz, mm, mp;
                if (!any(vis & ~inner)) {
                    /* Every lane one cell inside every face: cell_of(q - e)
                     * is i - 1 with the same fraction (q - 1 and both
                     * differences are exact), cell_of(q + e) is i + 1
                     * (checked: q + 1 may round up to an integer), the rows
                     * and planes are iy-1..iy+2 and iz-1..iz+2 in order, and
                     * wb = ix - 1, so voxels 0..3 of a row are columns
                     * ix-1..ix+2. The same arithmetic, fixed positions. */
                    const int16 v0 = 0, v1 = 1, v2 = 2, v3 = 3;
                    gx =
                        lerp_yz16(row_lerp16(r00, v2, v3, fpx), row_lerp16(r10, v2, v3, fpx),
                                  row_lerp16(r01, v2, v3, fpx), row_lerp16(r11, v2, v3, fpx), fy,
                                  fz) -
                        lerp_yz16(row_lerp16(r00, v0, v1, fx), row_lerp16(r10, v0, v1, fx),
                                  row_lerp16(r01, v0, v1, fx), row_lerp16(r11, v0, v1, fx), fy, fz);
                    float16 lm0 = row_lerp16(rm0, v1, v2, fx), lm1 = row_lerp16(rm1, v1, v2, fx);
                    float16 lp0 = row_lerp16(rp0, v1, v2, fx), lp1 = row_lerp16(rp1, v1, v2, fx);
                    gy = lerp_yz16(l10, lp0, l11, lp1, fpy, fz) -
                         lerp_yz16(lm0, l00, lm1, l01, fy, fz);
                    float16 a0 = row_lerp16(pm0, v1, v2, fx), a1 = row_lerp16(pm1, v1, v2, fx);
                    mm = a0 + fy * (a1 - a0);
                    a0 = row_lerp16(pp0, v1, v2, fx), a1 = row_lerp16(pp1, v1, v2, fx);
                    mp = a0 + fy * (a1 - a0);
                    gz = (m1 + fpz * (mp - m1)) - (mm + fz * (m0 - mm));
                } else {
                    float16 fm;
                    int16 ip, im, jp, jm;
                    /* x: the same rows, other columns. */
                    im = cell_of16(qx - 1.0f, dims.x, &fm);
                    jp = min(min(ipx + 1, dims.x - 1) - wb, 3);
                    jm = clamp(min(im + 1, dims.x - 1) - wb, 0, 3);
                    ip = min(ipx - wb, 3);
                    im = clamp(im - wb, 0, 3);
                    gx =
                        lerp_yz16(row_lerp16(r00, ip, jp, fpx), row_lerp16(r10, ip, jp, fpx),
                                  row_lerp16(r01, ip, jp, fpx), row_lerp16(r11, ip, jp, fpx), fy,
                                  fz) -
                        lerp_yz16(row_lerp16(r00, im, jm, fm), row_lerp16(r10, im, jm, fm),
                                  row_lerp16(r01, im, jm, fm), row_lerp16(r11, im, jm, fm), fy, fz);
                    /* y: the x-lerps of rows iy-1 .. iy+2. */
                    float16 lm0 = row_lerp16(rm0, o0, o1, fx), lm1 = row_lerp16(rm1, o0, o1, fx);
                    float16 lp0 = row_lerp16(rp0, o0, o1, fx), lp1 = row_lerp16(rp1, o0, o1, fx);
                    im = cell_of16(qy - 1.0f, dims.y, &fm);
                    jp = min(ipy + 1, dims.y - 1) - iy, jm = min(im + 1, dims.y - 1) - iy;
                    ip = ipy - iy, im -= iy;
                    gy = lerp_yz16(select4_16(ip, lm0, l00, l10, lp0),
                                   select4_16(jp, lm0, l00, l10, lp0),
                                   select4_16(ip, lm1, l01, l11, lp1),
                                   select4_16(jp, lm1, l01, l11, lp1), fpy, fz) -
                         lerp_yz16(select4_16(im, lm0, l00, l10, lp0),
                                   select4_16(jm, lm0, l00, l10, lp0),
                                   select4_16(im, lm1, l01, l11, lp1),
                                   select4_16(jm, lm1, l01, l11, lp1), fm, fz);
                    /* z: the y-lerps of planes iz-1 .. iz+2. */
                    float16 a0 = row_lerp16(pm0, o0, o1, fx), a1 = row_lerp16(pm1, o0, o1, fx);
                    mm = a0 + fy * (a1 - a0);
                    a0 = row_lerp16(pp0, o0, o1, fx), a1 = row_lerp16(pp1, o0, o1, fx);
                    mp = a0 + fy * (a1 - a0);
                    im = cell_of16(qz - 1.0f, dims.z, &fm);
                    jp = min(ipz + 1, dims.z - 1) - iz, jm = min(im + 1, dims.z - 1) - iz;
                    ip = ipz - iz, im -= iz;
                    float16 c0 = select4_16(ip, mm, m0, m1, mp),
                            c1 = select4_16(jp, mm, m0, m1, mp);
                    gz = c0 + fpz * (c1 - c0);
                    c0 = select4_16(im, mm, m0, m1, mp), c1 = select4_16(jm, mm, m0, m1, mp);
                    gz = gz - (c0 + fm * (c1 - c0));
                }
                gx = gx * 0.5f * inv_spacing.x;
                gy = gy * 0.5f * inv_spacing.y;
                gz = gz * 0.5f * inv_spacing.z;
                shade16(&sr, &sg, &sb, gx, gy, gz, rdx, rdy, rdz, shading);
            }
            float16 w = (1.0f - acc_a) * sa;
            acc_r = vis ? acc_r + w * sr : acc_r;
            acc_g = vis ? acc_g + w * sg : acc_g;
            acc_b = vis ? acc_b + w * sb : acc_b;
            acc_a = vis ? acc_a + w : acc_a;
            live &= ~(vis & (acc_a >= ert));
        }
        k = smp ? k + 1 : k;
    }

    float a_r[16], a_g[16], a_b[16], a_a[16];
    uint a_n[16];
    vstore16(acc_r, 0, a_r);
    vstore16(acc_g, 0, a_g);
    vstore16(acc_b, 0, a_b);
    vstore16(acc_a, 0, a_a);
    vstore16(as_uint16(taken), 0, a_n);
    for (int l = 0; l < 16; l++) {
        int u = ub + l % RAYCAST_TILE_W, v = vb + l / RAYCAST_TILE_W;
        if (u < rect.z && v < rect.w) {
            size_t pixel = (size_t)v * compact_width + u;
            out[pixel] = (float4)(a_r[l], a_g[l], a_b[l], a_a[l]);
            samples_out[pixel] = a_n[l];
        }
    }
}

__kernel void raycast(RAYCAST_ARGS) {
    int ub = rect.x + RAYCAST_TILE_W * (int)get_global_id(0);
    int vb = rect.y + RAYCAST_TILE_H * (int)get_global_id(1);
    if (ub >= rect.z || vb >= rect.w)
        return;
    /* Rows are read four voxels at a time with 32-bit indices: bricks too
     * narrow or too large for that take the scalar path, pixel by pixel. */
    long words = (long)dims.x * dims.y * dims.z * (sizeof(VOXEL) == 2 ? 2 : 1);
    if (dims.x < 4 || words > 0x7fffff00L) {
        for (int l = 0; l < 16; l++) {
            int u = ub + l % RAYCAST_TILE_W, v = vb + l / RAYCAST_TILE_W;
            if (u < rect.z && v < rect.w)
                raycast_pixel(u, v, RAYCAST_PASS);
        }
        return;
    }
    if (shade_on)
        raycast_packet(ub, vb, 1, RAYCAST_PASS);
    else
        raycast_packet(ub, vb, 0, RAYCAST_PASS);
}
