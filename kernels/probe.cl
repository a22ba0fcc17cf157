/* Test-only entry points, so that the kernel tests can check the device's
 * trilinear sampling and gradient against the C reference at chosen points,
 * and that host and device lay out the parameter block alike. Not used when
 * rendering. */

__kernel void probe_trilinear(__global const VOXEL *vol, int4 dims, __global const float4 *points,
                              __global float *values) {
    size_t i = get_global_id(0);
    values[i] = trilinear(vol, dims, points[i]);
}

__kernel void probe_gradient(__global const VOXEL *vol, int4 dims, float4 inv_spacing,
                             __global const float4 *points, __global float4 *grads) {
    size_t i = get_global_id(0);
    grads[i] = gradient(vol, dims, points[i], inv_spacing);
}

/* The device's sizes and offsets of the parameter block (in the order the
 * test lists them), and a few members as it reads them from a block the
 * host filled. */
__kernel void probe_params(ivr_params params, __global uint *layout, __global float *seen) {
    uint n = 0;
    layout[n++] = sizeof(ivr_params);
    layout[n++] = sizeof(ivr_brick_params);
    layout[n++] = sizeof(ivr_view_params);
    layout[n++] = sizeof(ivr_tf_params);
    layout[n++] = sizeof(ivr_march_params);
    layout[n++] = __builtin_offsetof(ivr_params, view);
    layout[n++] = __builtin_offsetof(ivr_params, tf);
    layout[n++] = __builtin_offsetof(ivr_params, march);
    layout[n++] = __builtin_offsetof(ivr_view_params, half_w);
    layout[n++] = __builtin_offsetof(ivr_view_params, compact_width);
    layout[n++] = __builtin_offsetof(ivr_march_params, step);
    layout[n++] = __builtin_offsetof(ivr_march_params, slab_units);
    layout[n++] = __builtin_offsetof(ivr_march_params, gradients);
    seen[0] = (float)params.brick.dims.z;
    seen[1] = params.brick.box_hi.z;
    seen[2] = params.view.up.y;
    seen[3] = (float)params.view.rect.w;
    seen[4] = params.view.half_h;
    seen[5] = (float)params.view.compact_width;
    seen[6] = params.tf.scale;
    seen[7] = params.march.shading.w;
    seen[8] = params.march.ert;
    seen[9] = (float)params.march.occ_block;
    seen[10] = params.march.slab_units;
    seen[11] = (float)params.march.gradients;
}
