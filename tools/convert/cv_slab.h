/* A volume read slab by slab: groups of whole z-planes, so that a conversion
 * holds one slab at a time whatever the volume's size (docs/formats.md,
 * "Memory"). A source is the voxels' place in a file (uncompressed, x
 * fastest, z slowest, one byte order) with the geometry the whole-volume
 * reader would give; formats that cannot say that (compressed, ASCII,
 * permuted axes) have no source and are read whole. */
#ifndef CV_SLAB_H
#define CV_SLAB_H

#include <stdio.h>

#include "cv_read.h"
#include "input/volume.h"

#define CV_SLAB_PATH 4096

typedef struct {
    char path[CV_SLAB_PATH]; /* the file holding the voxels */
    long long offset;        /* byte of voxel (0,0,0) */
    cv_type type;            /* stored type */
    int big_endian;
    int nonfinite_zero; /* NaN and infinities read as 0 (nifticlib's rule) */
    cv_volume geom;     /* dims, geometry, space and type; data NULL */
    /* An HDF5 dataset (path is its file): read through ivr's serial reader
     * (host/input/hdf5.h) plane by plane instead of at an offset, in the
     * host's byte order, float64 as float32. */
    int hdf5;
    ivr_volume_info h5;
} cv_slab_source;

/* The source of a headerless raw file (its size checked as cv_read_raw
 * checks it, a longer file noted on stderr). */
int cv_slab_source_raw(const char *path, const cv_raw_params *raw, cv_slab_source *src,
                       ivr_err *err);

/* The source of a raw-encoded NRRD (attached or one detached data file,
 * either byte order): 1 with src filled, 0 when the file cannot stream
 * (another encoding, a list of data files, too short, a bad header: the
 * whole-volume reader then says what is wrong). Defined in read_nrrd.c. */
int cv_nrrd_source(const char *path, cv_slab_source *src);

/* The same for MetaImage with raw voxels (.mha, or .mhd and its data
 * file). Defined in read_meta.c. */
int cv_meta_source(const char *path, cv_slab_source *src);

/* The same for uncompressed NIfTI (.nii, .hdr/.img) whose values need no
 * scl_slope/scl_inter; volume as for cv_read_nifti. In read_nifti.c. */
int cv_nifti_source(const char *path, long long volume, cv_slab_source *src);

/* The same for VTK legacy STRUCTURED_POINTS in BINARY. In read_vtk.c. */
int cv_vtk_source(const char *path, cv_slab_source *src);

/* The same for MRC/CCP4 maps stored in x,y,z order (MAPC/MAPR/MAPS 1,2,3)
 * with an orthogonal cell, any mode but float16. In read_mrc.c. */
int cv_mrc_source(const char *path, cv_slab_source *src);

/* The same for an HDF5 dataset (FILE.h5:/DATASET; volume as for
 * cv_read_hdf5): always 1, or -1 with err naming what ivr refuses in it.
 * In read_hdf5.c. */
int cv_hdf5_source(const char *path, long long volume, cv_slab_source *src, ivr_err *err);

/* The source of INPUT (raw when raw is not NULL, else found by content as
 * cv_read does): 1 with src filled, 0 when it must be read whole, -1 on a
 * raw dump that does not fit its flags. */
int cv_slab_source_find(const char *path, const cv_raw_params *raw, const cv_read_choice *choice,
                        cv_slab_source *src, ivr_err *err);

/* z-planes per slab: about CV_SLAB_BYTES of float voxels, at least one;
 * IVR_CONVERT_SLAB_PLANES=N forces N (docs/tests.md). */
#define CV_SLAB_BYTES (32u << 20)
int cv_slab_planes(const cv_slab_source *src);

/* Whether the whole-volume path is forced (IVR_CONVERT_SLAB_PLANES=0). */
int cv_slab_disabled(void);

/* Reads planes z0 .. z0+nz-1 as stored bytes into dst (nz * plane bytes)
 * from f, open on src->path; fails naming the short read. */
int cv_slab_read_bytes(FILE *f, const cv_slab_source *src, int z0, int nz, void *dst, ivr_err *err);

/* Bytes of one z-plane as stored. */
size_t cv_slab_plane_bytes(const cv_slab_source *src);

#endif
