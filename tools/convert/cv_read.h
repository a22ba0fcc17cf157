/* Readers: one per input format, each filling a cv_volume (data as float,
 * geometry as documented in ivr-convert --help). cv_read picks the reader
 * from the file's first bytes and its name. On failure a reader leaves no
 * data behind and says what was wrong; cv_read prefixes the path. */
#ifndef CV_READ_H
#define CV_READ_H

#include "cv_volume.h"

typedef enum {
    CV_FORMAT_UNKNOWN,
    CV_FORMAT_NIFTI,
    CV_FORMAT_NRRD,
    CV_FORMAT_META,
    CV_FORMAT_VTK,
    CV_FORMAT_MRC,
    CV_FORMAT_DX,
    CV_FORMAT_VTI,
    CV_FORMAT_CUBE,
    CV_FORMAT_TIFF,
    CV_FORMAT_DICOM, /* recognised only to be refused with the way out */
    CV_FORMAT_HDF5,
    CV_FORMAT_RAW
} cv_format;

/* What a headerless raw file cannot say about itself. */
typedef struct {
    int dims[3];
    cv_type type;
    int big_endian;
    long long skip; /* bytes before voxel (0,0,0) */
} cv_raw_params;

/* Which part of a many-part input to read (the command line's choice). */
typedef struct {
    long long volume;  /* --volume K of a 4-D NIfTI; -1: none given */
    const char *array; /* --array NAME of a .vti's point data; NULL: the default */
} cv_read_choice;

#define CV_READ_CHOICE_NONE ((cv_read_choice){-1, NULL})

/* raw is NULL unless the input is headerless raw data; cv_read reads with
 * CV_READ_CHOICE_NONE. A choice the input's format has no use for is refused. */
int cv_read(const char *path, const cv_raw_params *raw, cv_volume *vol, ivr_err *err);
int cv_read_chosen(const char *path, const cv_raw_params *raw, const cv_read_choice *choice,
                   cv_volume *vol, ivr_err *err);
/* Refuses a DICOM file or any folder with the dcm2niix command to run. */
int cv_detect_format(const char *path, cv_format *format, ivr_err *err);

/* volume: which volume of a 4-D file (-1: the file must be 3-D). */
int cv_read_nifti(const char *path, long long volume, cv_volume *vol, ivr_err *err);
int cv_read_nrrd(const char *path, cv_volume *vol, ivr_err *err);
/* An HDF5 dataset as ivr reads it (read_hdf5.c): FILE.h5:/DATASET, volume
 * as ivr's --volume K of a 4-D dataset (-1: none). */
int cv_is_hdf5(const char *path);
int cv_read_hdf5(const char *path, long long volume, cv_volume *vol, ivr_err *err);
int cv_read_meta(const char *path, cv_volume *vol, ivr_err *err);
int cv_read_vtk(const char *path, cv_volume *vol, ivr_err *err);
int cv_read_mrc(const char *path, cv_volume *vol, ivr_err *err);
int cv_read_dx(const char *path, cv_volume *vol, ivr_err *err);
/* array: the point-data array to read (NULL: the active scalars, else the
 * first one-component array). */
int cv_read_vti(const char *path, const char *array, cv_volume *vol, ivr_err *err);
/* Gaussian cube (read_cube.c). */
int cv_read_cube(const char *path, cv_volume *vol, ivr_err *err);
/* A TIFF stack (read_tiff.c): a multi-page TIFF, a folder of 2-D TIFFs, a
 * printf pattern (slice_%04d.tif) or a glob (slices/slice_*.tif, quoted). */
int cv_read_tiff(const char *path, cv_volume *vol, ivr_err *err);
/* Whether path names a TIFF stack that is no single file: a folder holding
 * .tif/.tiff files, or a pattern or glob ending in .tif/.tiff. */
int cv_tiff_is_stack(const char *path);
int cv_read_raw(const char *path, const cv_raw_params *raw, cv_volume *vol, ivr_err *err);
/* Refuses a raw file with fewer than `bytes` after raw->skip; notes on stderr
 * that the rest of a longer one is ignored. */
int cv_raw_check_size(const char *path, const cv_raw_params *raw, size_t bytes, ivr_err *err);

#endif
