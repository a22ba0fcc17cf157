/* Writes a cv_volume as the raw-encoded NRRD ivr reads with MPI-IO:
 * `space:` the volume's world space (cv_space_name), diagonal `space
 * directions` holding the spacings, `space origin`; the volume must be
 * axis-aligned (cv_orient). Attached by default; detached puts the voxels in
 * STEM.raw beside the header (STEM: the output name less .nrrd/.nhdr), named
 * relatively in the header. Files are written in a temporary folder beside
 * the output and renamed into place at the end, so a failure leaves nothing. */
#ifndef CV_WRITE_H
#define CV_WRITE_H

#include <stdio.h>

#include "cv_volume.h"

int cv_write_nrrd(const char *path, const cv_volume *vol, int detached, ivr_err *err);

/* The detached data file's name for output `path` (same folder). */
void cv_write_data_name(const char *path, char *out, size_t len);

/* Whether output `path` is written detached (--detached, or a .nhdr name). */
int cv_write_is_detached(const char *path, int detached);

/* n converted values (cv_convert_values) packed as `type` in host order. */
void cv_pack(const float *src, size_t n, cv_type type, void *dst);

/* Streamed output (cv_stream.h): `data` writes the voxels, packed as
 * geom->type, to f (after the header, or into the detached data file). The
 * header is the one cv_write_nrrd writes for a volume of geom's geometry,
 * so the files are byte for byte the same. */
typedef int (*cv_write_data_fn)(FILE *f, void *ctx, ivr_err *err);
int cv_write_nrrd_stream(const char *path, const cv_volume *geom, int detached,
                         cv_write_data_fn data, void *ctx, ivr_err *err);

/* A detached header naming voxels already in a file (a raw dump in place):
 * `data file` names data_path relative to the header's folder (absolute
 * when no relative path can be made), `byte skip` is skip, `endian` the
 * file's byte order. Only the header is written. */
typedef struct {
    const char *data_path;
    long long skip;
    int big_endian;
} cv_write_in_place;
int cv_write_nrrd_in_place(const char *path, const cv_volume *geom, const cv_write_in_place *place,
                           ivr_err *err);

/* Rewrites Teem's detached header at `header` (written beside its final
 * place) to name place's data file, skip and byte order (write_place.c). */
int cv_write_patch_in_place(const char *header, const cv_write_in_place *place, ivr_err *err);
/* The name of data_path as written in a header in folder header_dir. */
int cv_write_relative(const char *header_dir, const char *data_path, char *out, size_t len,
                      ivr_err *err);

/* Refuses an output (header, or its detached data when it is written) that
 * is the file at `input` (compared by device and inode). */
int cv_write_refuse_input(const char *output, int writes_data, int detached, const char *input,
                          ivr_err *err);

#endif
