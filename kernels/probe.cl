/* Test-only entry points into common.cl, so that the kernel tests can check
 * the device's trilinear sampling and table lookup against the C reference
 * at chosen points. Not used when rendering. */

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
