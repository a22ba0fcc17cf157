/* The packed gradient buffer of an 8-bit brick, which the ray caster
 * interpolates instead of differencing six interpolated samples when it
 * shades (docs/design.md: Performance). Per lattice point, the central
 * differences D(x+1) - D(x-1) along x, y and z, each neighbour clamped to
 * the brick (so a difference at a face is one-sided): integers in
 * [-255, 255], as 9-bit two's complement fields gx | gy << 9 | gz << 18, gz
 * sign-extended to the top bits (so that the kernels take it with one
 * shift).
 * Trilinear interpolation of these at a sample is the difference of the
 * interpolated volume one lattice step either side of it (the gradient
 * kernels/common.cl takes), up to float rounding. */
#ifndef IVR_GRADIENT_H
#define IVR_GRADIENT_H

#include <stddef.h>
#include <stdint.h>

#define GRADIENT_FIELD_BITS 9

/* How a shaded ray caster takes its gradients (--gradients): differencing
 * six interpolated samples (no memory beyond the brick), or from the packed
 * buffer (4 bytes per voxel, opt-in; docs/design.md: Shading). */
typedef enum { GRADIENT_SAMPLED = 0, GRADIENT_PACKED = 1 } gradient_mode;

/* Why packed gradients were asked for and a brick shaded by sampling
 * instead; larger codes win when ranks are combined (gradient_use_add, the
 * statistics' MPI_MAX). */
typedef enum {
    GRADIENT_USED = 0,
    GRADIENT_NOT_8_BIT,     /* the brick's voxels are not 8-bit */
    GRADIENT_DEVICE_LIMIT,  /* above the device's CL_DEVICE_MAX_MEM_ALLOC_SIZE */
    GRADIENT_MEM_LIMIT,     /* brick plus buffer above --mem-limit */
    GRADIENT_OUT_OF_MEMORY, /* the host or the device could not allocate it */
    GRADIENT_REFUSAL_COUNT
} gradient_refusal;

/* What shaded a rank's frames: render_frame fills one frame's, the
 * statistics sum them (host/run/stats.h). */
typedef struct {
    uint64_t frames_sampled, frames_packed;
    int refused; /* gradient_refusal, the largest seen */
} gradient_use;

const char *gradient_mode_name(gradient_mode mode);
/* A short phrase saying why (for --stats and --verbose). */
const char *gradient_refusal_text(int refusal);
void gradient_use_add(gradient_use *sum, const gradient_use *frame);

/* Bytes of the packed gradients of a brick of dims lattice points (what
 * --gradients packed adds per rank at the first shaded frame). */
size_t gradient_bytes(const size_t dims[3]);

/* Fills out (dims[0]*dims[1]*dims[2] words, x fastest) from vox on up to
 * threads host threads. */
void gradient_pack_u8(const uint8_t *vox, const int dims[3], int threads, uint32_t *out);

/* Field a (0 x, 1 y, 2 z) of a packed word. */
static inline int gradient_field(uint32_t w, int a) {
    return (int32_t)(w << (32 - GRADIENT_FIELD_BITS * (a + 1))) >> (32 - GRADIENT_FIELD_BITS);
}

#endif
