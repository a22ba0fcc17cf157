/* HDF5 volumes (docs/formats.md: HDF5): `FILE.h5:/path/to/dataset`, or
 * FILE.h5 alone when it holds exactly one 3-D dataset. The header part
 * (hdf5_header.c) checks the dataset and finds its geometry; the serial
 * reader (hdf5_read.c) serves volume_read_box and the value-range scan.
 * The load stage's collective reader is host/load/load_source_hdf5.c. */
#ifndef IVR_HDF5_H
#define IVR_HDF5_H

#include <stddef.h>

#include "input/volume.h"

/* Non-zero when `name` is for the HDF5 reader: FILE:/DATASET where FILE
 * exists (and `name` itself does not), a name ending .h5, .hdf5, .he5 or
 * .vtkhdf, or a file that starts with the HDF5 signature. */
int hdf5_is_name(const char *name);

/* Checks the dataset and fills info (source IVR_SOURCE_HDF5); every
 * refusal names the file and the dataset. volume: K of --volume K, the
 * volume of a 4-D dataset's first axis to read (refused for a 3-D one), or
 * -1 (a 4-D dataset is then refused, its shape and --volume named). */
int hdf5_read_header(const char *name, int volume, ivr_volume_info *info, ivr_err *err);

/* Silences HDF5's own error printing (ivr reports its errors itself) and
 * copies the innermost message of the error stack into why. */
void hdf5_quiet(void);
void hdf5_why(char *why, size_t len);

/* One dataset open for serial reads (the sec2 driver; independent of the
 * other ranks). */
typedef struct ivr_hdf5_reader ivr_hdf5_reader;

ivr_hdf5_reader *hdf5_reader_open(const ivr_volume_info *info, ivr_err *err);
/* n voxels from linear index idx (x fastest) into dst, in info->type as
 * the library delivers it (host order: volume_needs_swap is 0). */
int hdf5_reader_run(ivr_hdf5_reader *r, size_t idx, size_t n, void *dst, ivr_err *err);
/* The voxels of box, x fastest, in info->type as delivered. */
int hdf5_reader_box(ivr_hdf5_reader *r, const ivr_box3i *box, void *dst, ivr_err *err);
void hdf5_reader_close(ivr_hdf5_reader *r);

/* volume_read_box's HDF5 branch (same contract). */
int hdf5_read_box(const ivr_volume_info *info, const ivr_box3i *box, void *dst, ivr_err *err);

/* HDF5's chunk cache per open dataset (docs/memory.md: HDF5). */
#define IVR_HDF5_CHUNK_CACHE ((size_t)4 << 20)
#define IVR_HDF5_CHUNK_SLOTS 1021

#endif
