/* The packed gradient buffer of an 8-bit brick, which the ray caster
 * interpolates instead of differencing six interpolated samples when it
 * shades (docs/design.md: Performance). Per lattice point, the central
 * differences D(x+1) - D(x-1) along x, y and z, each neighbour clamped to
 * the brick (so a difference at a face is one-sided): integers in
 * [-255, 255], as 9-bit two's complement fields gx | gy << 9 | gz << 18.
 * Trilinear interpolation of these at a sample is the difference of the
 * interpolated volume one lattice step either side of it (the gradient
 * kernels/common.cl takes), up to float rounding. */
#ifndef IVR_GRADIENT_H
#define IVR_GRADIENT_H

#include <stdint.h>

#define GRADIENT_FIELD_BITS 9

/* Fills out (dims[0]*dims[1]*dims[2] words, x fastest) from vox on up to
 * threads host threads. */
void gradient_pack_u8(const uint8_t *vox, const int dims[3], int threads, uint32_t *out);

/* Field a (0 x, 1 y, 2 z) of a packed word. */
static inline int gradient_field(uint32_t w, int a) {
    return (int32_t)(w << (32 - GRADIENT_FIELD_BITS * (a + 1))) >> (32 - GRADIENT_FIELD_BITS);
}

#endif
