/* libivr: the ivr renderer as a library (docs/library.md), for rendering a
 * running simulation's own arrays (in situ) or a volume file from a
 * program. Every call that takes an ivr_session is collective over the
 * communicator the session was created on: every rank of it makes the
 * same calls in the same order. No call prints or exits; a failed call
 * returns IVR_ERROR on every rank of the communicator and ivr_error()
 * names the problem (the same text on every rank).
 *
 * Axes: x fastest, then y, then z (docs/design.md: World space). A C array
 * float f[nz][ny][nx] has dims {nx, ny, nz} and byte strides
 * {sizeof(float), nx * sizeof(float), nx * ny * sizeof(float)}. */
#ifndef IVR_PUBLIC_H
#define IVR_PUBLIC_H

#include <mpi.h>
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define IVR_API_VERSION 1

#define IVR_OK 0
#define IVR_ERROR (-1)

/* The voxel types the renderer takes (int16 is rendered as float). */
typedef enum {
    IVR_TYPE_UINT8 = 0,
    IVR_TYPE_UINT16 = 1,
    IVR_TYPE_INT16 = 2,
    IVR_TYPE_FLOAT32 = 3
} ivr_type;

typedef struct ivr_session ivr_session;

/* IVR_API_VERSION of the library linked or loaded at run time, for callers
 * (a binding loaded by name) that must refuse a library of another API. */
int ivr_api_version(void);

/* A renderer on comm (duplicated: the session's messages never meet the
 * caller's). argv holds the ivr program's flags, by the same names and
 * values (docs/running.md; argv[0] is not a flag and is skipped, as in
 * main): "--size", "1024x768", "--tf", "hot", ... With a volume file among
 * them the session renders that file; without one, the data come from
 * ivr_set_grid and ivr_set_block. The flags that make the program render
 * many frames (--frames, --orbit, --steps, --serve, --first-frame, --fps,
 * --stats) are refused: the library renders one frame per ivr_render. On
 * failure *out is still a session, holding the message, that
 * ivr_destroy frees (NULL only when out of memory). */
int ivr_create(MPI_Comm comm, int argc, const char *const *argv, ivr_session **out);

/* Replaces the session's flags (the same rules as ivr_create; the volume
 * file, when there is one, may not change). The next ivr_render keeps
 * what the change leaves valid: a new camera renders with the same
 * kernels, data and compositing plan; a new transfer function rebuilds
 * the table (and, with the default opacity filter at i >= 1, reloads the
 * data); a new size or interleaving plans again. */
int ivr_set_options(ivr_session *s, int argc, const char *const *argv);

/* The global grid: voxels along x, y, z, their type, the world distance
 * between voxel centres and the world position of voxel (0, 0, 0).
 * spacing and origin may be NULL (1, 1, 1 and 0, 0, 0). Every rank passes
 * the same values; a disagreement is reported by the next ivr_render. */
int ivr_set_grid(ivr_session *s, const int dims[3], ivr_type type, const double spacing[3],
                 const double origin[3]);

/* This rank's block of the grid: the voxels lo[a] <= index < lo[a] +
 * size[a] on each axis a, voxel lo at data, strides[a] bytes between
 * neighbours along axis a (NULL: packed, x fastest). A sub-block of a
 * larger array (ghost layers) needs no copy: point data at its first
 * interior voxel and pass the larger array's strides. A rank holding
 * nothing passes size {0, 0, 0}. The blocks of all ranks must tile the grid
 * without overlap. ivr reads data during ivr_render only and never writes
 * it; set the block again (or call ivr_data_changed) after the simulation
 * changed the values. */
int ivr_set_block(ivr_session *s, const int lo[3], const int size[3], const void *data,
                  const ptrdiff_t strides[3]);

/* The values under the last ivr_set_block changed in place: the next
 * ivr_render redistributes them. */
int ivr_data_changed(ivr_session *s);

/* After ivr_set_grid (and the flags), the block this rank should hold when
 * it can read any part of the data cheaply (a memory map, an HDF5 or zarr
 * dataset): the boxes of all ranks tile the grid without overlap, each
 * lies within what this rank's share of the renderer needs, and about
 * 1/N of the voxels each. Collective. */
int ivr_wanted_block(ivr_session *s, int lo[3], int size[3]);

/* Renders one frame with the current flags and data. With path non-NULL,
 * rank 0 writes it as PNG there (atomically: a temporary file renamed),
 * creating nothing on failure. Collective. */
int ivr_render(ivr_session *s, const char *path);

/* On rank 0 after a successful ivr_render: the frame, width x height RGB8
 * pixels with row 0 at the top (the PNG's pixels), valid until the next
 * ivr_render or ivr_destroy. NULL on other ranks and before a frame. */
const uint8_t *ivr_image(const ivr_session *s, int *width, int *height);

/* Seconds the last ivr_render spent on this rank: all of it, and its
 * redistribution (load) share. Either may be NULL. */
void ivr_timings(const ivr_session *s, double *total, double *load);

/* The last failure's message ("" after a success). */
const char *ivr_error(const ivr_session *s);

/* Frees the session (collective). NULL is ignored. */
void ivr_destroy(ivr_session *s);

#ifdef __cplusplus
}
#endif

#endif
