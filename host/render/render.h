/* The render stage: uploads a brick once, classifies its empty space against
 * the transfer function, and casts the rays of a pixel lattice into a
 * compact partial image (premultiplied RGBA float). */
#ifndef IVR_RENDER_H
#define IVR_RENDER_H

#include <stdint.h>

#include "plan/camera.h"
#include "render/device.h"
#include "base/geometry.h"
#include "render/gradient.h"
#include "input/tf.h"
#include "input/volume.h"

#define RENDER_BLOCK 8 /* cells per side of an empty-space-skipping block */

/* A brick as the kernel sees it: a lattice of held points. */
typedef struct {
    int dims[3];       /* lattice points held */
    double origin[3];  /* world position of held point (0,0,0) */
    double spacing[3]; /* world distance between held points */
    double box_lo[3];  /* world box in which this brick takes samples */
    double box_hi[3];
    ivr_voxel_type type; /* memory type: IVR_U8, IVR_U16 or IVR_F32 */
    const void *data;    /* dims[0]*dims[1]*dims[2] voxels, x fastest */
} render_brick;

/* Which pixels a call renders: the compact image of `lattice`, of which
 * only the pixels of `cast` are cast; the rest is transparent. */
typedef struct {
    ivr_pixel_lattice lattice;
    ivr_rect cast;
} render_pixels;

/* The core renderers of the paper (§4.1): the ray caster, and object-aligned
 * slices blended without lighting (kernels/slices.cl). */
enum { RENDER_RAYCAST = 0, RENDER_SLICES = 1 };

/* How samples are classified (--classification): each sample's value
 * looked up in the render table, or the segment from the previous sample
 * in a pre-integration table (host/render/preintegrate.h; the ray caster
 * only). */
enum { RENDER_POST = 0, RENDER_PREINTEGRATED = 1 };

typedef struct {
    double step; /* world distance between samples */
    double ert;  /* early termination threshold, 1 = off */
    int shade;
    double ambient, diffuse, specular, specular_power;
    int skip_empty;   /* empty-space skipping (never changes the image) */
    int renderer;     /* RENDER_RAYCAST or RENDER_SLICES (ignores shading, ert) */
    double mem_limit; /* bytes the brick and its packed gradients may take; 0: the device's */
    int gradients; /* gradient_mode (host/render/gradient.h): how a shaded ray caster takes them */
    int classification; /* RENDER_POST or RENDER_PREINTEGRATED (ray caster only) */
} render_settings;

typedef struct {
    double upload;   /* seconds: brick, grids and table to the device */
    double render;   /* seconds: the kernel */
    double readback; /* seconds: the partial image back to the host */
    uint64_t samples;
    gradient_use gradients; /* what shaded the frames (none for unshaded ones or slices) */
} render_times;

typedef struct render_context render_context;

/* Builds the kernel for the brick's type and uploads the brick and its
 * min/max grid (once). On a CPU device the volume buffer uses brick->data
 * in place (CL_MEM_USE_HOST_PTR): it must stay allocated and unchanged until
 * render_destroy. On other devices it is copied, and the caller may free
 * brick->data once this returns (render_uses_host_voxels says which). */
int render_create(ivr_device *dev, const render_brick *brick, render_context **ctx,
                  render_times *times, ivr_err *err);
void render_destroy(render_context *ctx);

/* Uploads the (opacity-corrected) table and re-classifies empty space. */
int render_set_tf(render_context *ctx, const tf_table *table, render_times *times, ivr_err *err);

int render_uses_host_voxels(const render_context *ctx);

/* Replaces the brick's voxels with another of the same dims and type (the
 * next step of a time series, docs/design.md: Time series) without
 * rebuilding the kernels: a new volume buffer on brick->data (in place on a
 * CPU device, as render_create), its empty-space grid (block_min/max as
 * render_block_ranges made them for this brick, or NULL to compute them
 * here) classified against table. The old voxels are no longer read once
 * this returns; on failure the context keeps them. */
int render_set_volume(render_context *ctx, const render_brick *brick, const float *block_min,
                      const float *block_max, const tf_table *table, render_times *times,
                      ivr_err *err);

/* Renders into rgba (compact_w*compact_h*4 floats, owned by the caller). */
int render_frame(render_context *ctx, const ivr_camera *cam, const render_pixels *pixels,
                 const render_settings *settings, float *rgba, render_times *times, ivr_err *err);

/* A frame cast in `chunks` pieces of rows, one after another, so that it
 * can stop between them (--serve's cancellation, docs/design.md: Serving).
 * After each piece, boundary(user, failed) is called with whether this
 * rank has failed (a piece, or the preparation); its nonzero answer stops
 * the frame. Every call of one frame makes exactly `chunks` boundary calls
 * unless one answers nonzero, so a collective boundary (every rank
 * agreeing) keeps the ranks in step. */
typedef struct {
    int chunks;
    int (*boundary)(void *user, int failed);
    void *user;
} render_chunks;

#define RENDER_STOPPED 1

/* render_frame in pieces (chunks NULL: in one, as render_frame): the same
 * image bit for bit. Returns 0 when done, RENDER_STOPPED when a boundary
 * stopped it (rgba then holds no image), -1 when this rank failed. */
int render_frame_chunked(render_context *ctx, const ivr_camera *cam, const render_pixels *pixels,
                         const render_settings *settings, const render_chunks *chunks, float *rgba,
                         render_times *times, ivr_err *err);

/* The empty-space grid of a brick of dims voxels: blocks of RENDER_BLOCK
 * cells per side, the last one per axis possibly smaller. */
void render_block_grid(const int dims[3], int occ_dims[3]);

/* Blocks of the empty-space grid of a brick of dims voxels. */
size_t render_block_count(const int dims[3]);

/* The min and max of the voxels each block's cells touch (its far faces
 * included, since trilinear interpolation reads them), x-block fastest;
 * NaN voxels are ignored and a block of only NaN keeps FLT_MAX / -FLT_MAX.
 * Separable passes over threads host threads. Exposed for tests; -1 when
 * out of memory. */
int render_block_ranges(const render_brick *brick, int threads, float *block_min, float *block_max);

/* The blocks whose voxels' value range maps to zero opacity in the table:
 * exposed for tests. occupancy gets one byte per block, 1 = must sample. */
void render_classify(const float *block_min, const float *block_max, int blocks,
                     const tf_table *table, unsigned char *occupancy);

/* The host bytes render_create takes for a brick of dims voxels (memory
 * model, host/run/memory.h), besides the voxels, which a CPU device renders in
 * place: the empty-space grid (block min and max, the occupancy and its
 * device copy: 10 bytes a block) and the block-range scan's work rows on
 * the rank's threads. A GPU keeps the device copies in its own memory:
 * there this and the next two are upper bounds. */
size_t render_brick_bytes(const int dims[3]);

/* What render_set_tf takes for a table of `entries`: its device copy and
 * the staging copy (32 bytes an entry each) and the classification's
 * counts (4 bytes an entry). */
size_t render_table_bytes(int entries);
/* What --classification preintegrated adds to it: the pre-integration
 * table's device copy and staging (32 bytes a node each), the built table
 * and its running sums (host/render/preintegrate.h). */
size_t render_preint_bytes(int entries);

/* The same per frame, for a compact image of `pixels`: the device image (16
 * bytes a pixel) and the sample counts with their host copy (4 + 4). */
size_t render_frame_bytes(size_t pixels);

/* The same for the largest image the context has rendered so far. */
size_t render_held_frame_bytes(const render_context *ctx);
/* Frees the frame buffers (the image and sample counts), which otherwise
 * keep the largest frame's size; the next frame allocates its own size.
 * --serve calls it when the size shrinks (docs/design.md: Serving). */
void render_release_frame(render_context *ctx);

/* Bytes of device memory the context holds for the brick. */
uint64_t render_device_bytes(const render_context *ctx);

#endif
