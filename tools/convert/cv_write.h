/* Writes a cv_volume as the raw-encoded NRRD ivr reads with MPI-IO:
 * `space:` the volume's world space (cv_space_name), diagonal `space
 * directions` holding the spacings, `space origin`; the volume must be
 * axis-aligned (cv_orient). Attached by default; detached puts the voxels in
 * STEM.raw beside the header (STEM: the output name less .nrrd/.nhdr), named
 * relatively in the header. Files are written in a temporary folder beside
 * the output and renamed into place at the end, so a failure leaves nothing. */
#ifndef CV_WRITE_H
#define CV_WRITE_H

#include "cv_volume.h"

int cv_write_nrrd(const char *path, const cv_volume *vol, int detached, ivr_err *err);

/* The detached data file's name for output `path` (same folder). */
void cv_write_data_name(const char *path, char *out, size_t len);

#endif
