/* Scalar sampling shared by the renderers: voxel fetch, trilinear
 * sampling, the gradient, and the ray of a pixel. Comes after lanes.cl's
 * one-lane helpers (cell_of1, ...). The C reference in
 * tests/kernel/reference.c repeats this arithmetic step for step. */

inline float voxel_at(__global const VOXEL *vol, int4 dims, int x, int y, int z) {
    return (float)vol[((size_t)z * dims.y + y) * dims.x + x];
}

/* cell_of1 along each axis of q: the cell's lower corner, fractions in *frac. */
inline int4 cell_of(float4 q, int4 dims, float4 *frac) {
    float fx, fy, fz;
    int4 i = (int4)(cell_of1(q.x, dims.x, &fx), cell_of1(q.y, dims.y, &fy),
                    cell_of1(q.z, dims.z, &fz), 0);
    *frac = (float4)(fx, fy, fz, 0.0f);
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

/* The colour and opacity at value, as one float4 (lanes.cl's tf_alpha and
 * tf_colour). */
inline float4 tf_lookup(__global const float *table, ivr_tf_params tf, float value) {
    int e;
    float f, r, g, b, a = tf_alpha1(table, tf, value, &e, &f);
    tf_colour1(table, e, f, &r, &g, &b);
    return (float4)(r, g, b, a);
}

/* The colour and opacity of the segment from value front to value back
 * (lanes.cl's pre_alpha and pre_colour). */
inline float4 pre_lookup(__global const float *table, ivr_tf_params tf, float front, float back) {
    int node;
    float fi, fj, r, g, b, a = pre_alpha1(table, tf, front, back, &node, &fi, &fj);
    pre_colour1(table, tf, node, fj, &r, &g, &b);
    return (float4)(r, g, b, a);
}

/* The ray through screen pixel (px, py): from the eye (perspective) or the
 * eye plane (orthographic); *dir is unit length. camera_ray in host/plan/camera.c
 * is the same in double precision. */
inline float4 pixel_ray(float px, float py, const ivr_view_params *view, float4 *dir) {
    float x = ((px + 0.5f) * 2.0f / (float)view->width - 1.0f) * view->half_w;
    float y = (1.0f - (py + 0.5f) * 2.0f / (float)view->height) * view->half_h;
    float4 ro, rd;
    if (view->perspective) {
        ro = view->eye;
        rd = view->forward + x * view->right + y * view->up;
        rd.w = 0.0f;
        rd = normalize(rd);
    } else {
        ro = view->eye + x * view->right + y * view->up;
        rd = view->forward;
    }
    ro.w = 0.0f;
    *dir = rd;
    return ro;
}

/* The empty-space block of cell c: a shift for a power-of-two block (the
 * usual 8), since a vector division costs more than a sample. */
inline int4 block_of(int4 c, int occ_block) {
    int b = max(occ_block, 1), shift = 31 - clz(b);
    return (1 << shift) == b ? c >> shift : c / b;
}

/* The ray of compact pixel (u, v). */
inline float4 lattice_ray(int u, int v, const ivr_view_params *view, float4 *dir) {
    int4 l = view->lattice;
    return pixel_ray((float)(l.x * u + l.z), (float)(l.y * v + l.w), view, dir);
}
