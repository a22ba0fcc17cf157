/* The parameter block the host hands the render kernels, one struct passed
 * by value (docs/design.md: Performance). This header is compiled twice: as
 * C by host/render/render.c and as OpenCL C ahead of the kernels (device_build
 * passes it as the first source). Members are only 4-component vectors
 * (16 bytes, 16-aligned on both sides: cl_float4 / float4) and 4-byte
 * scalars in groups of four, so host and device lay the struct out alike;
 * tests/kernel/test_raycast.c checks sizes and offsets with a probe kernel. */
#ifndef IVR_PARAMS_H
#define IVR_PARAMS_H

#ifdef __OPENCL_VERSION__
typedef float4 ivr_float4;
typedef int4 ivr_int4;
#else
#include <CL/cl.h>
typedef cl_float4 ivr_float4;
typedef cl_int4 ivr_int4;
#endif

/* A brick: `dims` lattice points, point (0,0,0) at world `origin`; samples
 * are taken inside the world box [box_lo, box_hi). */
typedef struct {
    ivr_int4 dims;
    ivr_float4 origin, spacing, inv_spacing;
    ivr_float4 box_lo, box_hi;
} ivr_brick_params;

/* The camera and the pixel lattice: compact pixel (u, v) is screen pixel
 * (lattice.x*u + lattice.z, lattice.y*v + lattice.w); only rect
 * (u0, v0, u1, v1) is cast. */
typedef struct {
    ivr_float4 eye, forward, right, up;
    ivr_int4 lattice, rect;
    float half_w, half_h;
    int width, height;
    int perspective, compact_width, pad0, pad1;
} ivr_view_params;

/* Transfer-function table: entry e holds the colour at value lo + e/scale.
 * With pre-integrated classification (pre_entries > 0) the pre-integration
 * table follows it in the same buffer: node (i, j) of pre_entries a side
 * is the segment from value lo + i/pre_scale to lo + j/pre_scale
 * (host/render/preintegrate.h). */
typedef struct {
    int entries;
    float lo, scale;
    int pre_entries; /* 0: post-classification */
    float pre_scale;
    int pad0, pad1, pad2;
} ivr_tf_params;

/* How rays march (the ray caster) or planes are drawn (the slice renderer). */
typedef struct {
    ivr_int4 occ_dims;    /* the empty-space grid, in blocks */
    ivr_float4 shading;   /* ambient, diffuse, specular, specular power */
    float step, ert;      /* sample spacing along rays; termination opacity */
    int shade, occ_block; /* occ_block cells per block side, 0 = no skipping */
    int axis, k0, k1;     /* slices: the axis and planes k0 <= k < k1 */
    float slab_units;     /* slices: plane spacing in opacity units */
    int gradients;        /* 1: shade from the packed gradient buffer (host/render/gradient.h) */
    int pad0, pad1, pad2;
} ivr_march_params;

typedef struct {
    ivr_brick_params brick;
    ivr_view_params view;
    ivr_tf_params tf;
    ivr_march_params march;
} ivr_params;

#endif
