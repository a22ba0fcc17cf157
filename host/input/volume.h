/* The volume as ivr knows it: what the NRRD header (nrrd_header.c) or the
 * HDF5 dataset (hdf5_header.c) says and the one function that reads the
 * voxels of an index box (volume_read.c, hdf5_read.c). Neither OpenCL nor
 * MPI calls (HDF5's parallel build only brings mpi.h along). */
#ifndef IVR_VOLUME_H
#define IVR_VOLUME_H

#include <stddef.h>
#include <stdint.h>

#include "base/error.h"

#define IVR_PATH_LEN 4096

/* Voxel types in the file. In memory ivr keeps U8, U16 and F32; I16 voxels
 * are converted to F32 on read (values unchanged). */
typedef enum { IVR_U8 = 0, IVR_U16 = 1, IVR_I16 = 2, IVR_F32 = 3 } ivr_voxel_type;

/* Missing voxels of float (and int16) volumes (docs/design.md: Missing
 * values): when `active`, a NaN voxel or one equal to `fill` (has_fill)
 * becomes `reserved`, the render table's transparent first entry, and the
 * others are raised to `floor`, the transfer function's first point, below
 * which its colour is constant. Set after the value-range scan found some. */
typedef struct {
    int active;
    int has_fill;
    float fill;
    float reserved, floor;
} ivr_missing;

/* Where the voxels are: a raw block at data_offset of data_path (NRRD), an
 * HDF5 dataset that the HDF5 library reads and converts, or the library's
 * caller's arrays, a block on each rank (docs/library.md). */
typedef enum { IVR_SOURCE_RAW = 0, IVR_SOURCE_HDF5 = 1, IVR_SOURCE_MEMORY = 2 } ivr_source_kind;

/* How the ranks read a file (--read, docs/cluster.md: The volume on a
 * parallel file system): collective MPI-IO (two-phase aggregation, for
 * many nodes on a parallel file system) or independent reads of each
 * rank's own view (one node: one page cache serves them all, and the
 * aggregation only sorts and copies); auto picks independent on one node. */
typedef enum { IVR_READ_AUTO = 0, IVR_READ_COLLECTIVE = 1, IVR_READ_INDEPENDENT = 2 } ivr_read_mode;

/* An index box of voxels, half-open: lo <= idx < hi on every axis. */
typedef struct {
    int lo[3];
    int hi[3];
} ivr_box3i;

/* IVR_SOURCE_MEMORY: this rank's block of the grid in its caller's memory,
 * voxel box.lo at data, stride[a] bytes between neighbours along axis a,
 * in host byte order; an empty box holds nothing. The blocks of all ranks
 * tile the grid (memory_blocks_check). */
typedef struct {
    ivr_box3i box;
    const void *data;
    long long stride[3];
} ivr_memory_block;

#define IVR_DATASET_LEN 1024
#define IVR_SOURCE_NOTE_LEN 512

typedef struct {
    int dims[3];       /* voxels along x, y, z (fastest first) */
    double spacing[3]; /* world distance between voxel centres */
    double origin[3];  /* world position of voxel (0,0,0)'s centre */
    ivr_voxel_type type;
    int big_endian;               /* byte order of the data in the file */
    char data_path[IVR_PATH_LEN]; /* file that holds the raw voxels */
    long long data_offset;        /* byte offset of voxel (0,0,0) in data_path */
    /* World directions of the anatomical axes when the NRRD `space` names
     * them (RAS, LAS, LPS), else zero: the default camera looks at the face
     * with superior up (docs/design.md: World space). */
    double anterior[3], superior[3];
    ivr_missing missing;
    /* HDF5 (docs/formats.md: HDF5): the dataset's path in data_path; the
     * library delivers `type` in host order (big_endian is the host's, so
     * no swap), float64 already converted to float32. chunk_bytes: one
     * chunk in that type, 0 when contiguous. */
    ivr_source_kind source;
    char dataset[IVR_DATASET_LEN];
    int volume_index; /* 4-D: the volume read, on the slowest axis; -1: 3-D */
    size_t chunk_bytes;
    ivr_memory_block block;  /* IVR_SOURCE_MEMORY: this rank's */
    ivr_read_mode read_mode; /* --read, from the request */
    /* What --stats says of the source: format, layout, file type, axes. */
    char source_note[IVR_SOURCE_NOTE_LEN];
} ivr_volume_info;

/* What the command line asks of the volume beyond its header
 * (docs/running.md): --spacing and --origin replace the header's geometry,
 * --volume K picks volume K of a 4-D HDF5 dataset (its first, slowest
 * axis), --read how the ranks read it; the same for every step of a series. */
typedef struct {
    int has_spacing, has_origin, has_volume;
    double spacing[3], origin[3];
    int volume;
    int read_mode; /* ivr_read_mode */
} volume_request;

/* Reads and checks the header of `path`: an HDF5 dataset when
 * hdf5_is_name says so (hdf5.h), else a NRRD header. The NRRD reader
 * (Teem, data skipped) refuses anything
 * ivr cannot read with MPI-IO (non-raw encodings, oblique axes, not 3-D,
 * unsupported types, data shorter than the header says), naming the dataset
 * tool where it can fix the problem. */
int volume_read_header(const char *path, ivr_volume_info *info, ivr_err *err);

/* volume_read_header with the request applied (volume_request.c; req may be
 * NULL): a --volume that does not fit the volume (NRRD, a 3-D dataset) is
 * refused, the geometry given replaces the header's and the source note
 * says so. */
int volume_read_header_as(const char *path, const volume_request *req, ivr_volume_info *info,
                          ivr_err *err);

size_t voxel_type_size(ivr_voxel_type type);           /* bytes per voxel in the file */
ivr_voxel_type voxel_memory_type(ivr_voxel_type type); /* I16 -> F32, others unchanged */
const char *voxel_type_name(ivr_voxel_type type);      /* "uint8", "uint16", "int16", "float" */

/* Number of voxels in a box, 0 if empty. */
size_t box_voxels(const ivr_box3i *box);

/* The box both a and b hold (empty, box_voxels 0, when they do not meet). */
static inline ivr_box3i box_meet(const ivr_box3i *a, const ivr_box3i *b) {
    ivr_box3i m;
    for (int k = 0; k < 3; k++) {
        m.lo[k] = a->lo[k] > b->lo[k] ? a->lo[k] : b->lo[k];
        m.hi[k] = a->hi[k] < b->hi[k] ? a->hi[k] : b->hi[k];
    }
    return m;
}

/* Reads the voxels of box (which must lie inside the volume) into dst, x
 * fastest, in voxel_memory_type(info->type), byte-swapped to host order.
 * The parallel loader replaces this by an MPI-IO read of the same box. */
int volume_read_box(const ivr_volume_info *info, const ivr_box3i *box, void *dst, ivr_err *err);

/* Converts n voxels of file type `type`, as read from the file, into memory
 * type, byte-swapping them first if swap is non-zero (see volume_needs_swap).
 * In place (src == dst) where sizes agree; int16 -> float needs a separate,
 * non-overlapping dst. Shared by the serial and the MPI-IO reader. */
void voxels_to_memory(ivr_voxel_type type, const void *src, void *dst, size_t n, int swap);

/* Missing voxels to m->reserved, the others to at least m->floor, when m
 * is active; n float voxels in memory type. */
void volume_mark_missing(const ivr_missing *m, float *v, size_t n);

/* Non-zero when the file's byte order differs from the host's for this type
 * (never for 1-byte voxels): the swap argument of voxels_to_memory. */
int volume_needs_swap(const ivr_volume_info *info);

#endif
