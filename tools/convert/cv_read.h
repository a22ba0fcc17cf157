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
    CV_FORMAT_RAW
} cv_format;

/* What a headerless raw file cannot say about itself. */
typedef struct {
    int dims[3];
    cv_type type;
    int big_endian;
    long long skip; /* bytes before voxel (0,0,0) */
} cv_raw_params;

/* raw is NULL unless the input is headerless raw data. */
int cv_read(const char *path, const cv_raw_params *raw, cv_volume *vol, ivr_err *err);
int cv_detect_format(const char *path, cv_format *format, ivr_err *err);

int cv_read_nifti(const char *path, cv_volume *vol, ivr_err *err);
int cv_read_nrrd(const char *path, cv_volume *vol, ivr_err *err);
int cv_read_meta(const char *path, cv_volume *vol, ivr_err *err);
int cv_read_vtk(const char *path, cv_volume *vol, ivr_err *err);
int cv_read_raw(const char *path, const cv_raw_params *raw, cv_volume *vol, ivr_err *err);

#endif
