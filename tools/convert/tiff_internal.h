/* Shared by the TIFF stack reader's files (read_tiff.c: pages to voxels;
 * tiff_stack.c: which files a stack is; tiff_spacing.c: the voxel size the
 * files state). Private to tools/convert. */
#ifndef CV_TIFF_INTERNAL_H
#define CV_TIFF_INTERNAL_H

#include <stddef.h>

#include "base/error.h"

/* The most files a folder, pattern or glob may name (slices of a stack). */
#define TIFF_MAX_FILES 100000

/* The files of a stack, in z order. */
typedef struct {
    char **names;
    size_t count;
} tiff_files;

/* The files `path` names: itself (one file, maybe multi-page), a folder's
 * .tif/.tiff files, a printf pattern's numbers from 0 (or 1) up to the
 * first missing one, or a glob's matches; folders and globs in natural
 * order (slice_2 before slice_10). Fails when none is found. */
int tiff_files_list(const char *path, tiff_files *files, ivr_err *err);
void tiff_files_free(tiff_files *files);

/* Whether name ends in .tif or .tiff (any case). */
int tiff_name_is_tiff(const char *name);

/* Voxel size from the first page's metadata: OME-XML PhysicalSizeX/Y/Z
 * (in micrometres, converting the units it names), else ImageJ's
 * description (unit, spacing) with XResolution/YResolution, else the
 * resolution tags in inch or centimetre (z: 1), else 1,1,1. `source`
 * receives a phrase for the note ("from the OME-XML PhysicalSize", ...).
 * description may be NULL. */
void tiff_spacing(const char *description, double xres, double yres, int res_unit,
                  double spacing[3], char *source, size_t source_len);

/* OME-XML describing more than one channel or time point: its SizeC x SizeT
 * (1 when description is no OME-XML or says nothing). */
long tiff_ome_planes_per_z(const char *description);

#endif
