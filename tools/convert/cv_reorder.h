/* Puts voxels stored in another axis order (MRC's MAPC/MAPR/MAPS, OpenDX's
 * z-fastest grids) into ivr-convert's x-fastest x,y,z order, so such readers
 * leave an identity frame behind. */
#ifndef CV_REORDER_H
#define CV_REORDER_H

#include "cv_volume.h"

/* src holds file_dims[0]*file_dims[1]*file_dims[2] values, file axis 0
 * fastest; file axis j runs along volume axis axis_of[j] (a permutation of
 * 0,1,2). Allocates vol->data with dims[axis_of[j]] = file_dims[j] and
 * copies the values there. */
int cv_reorder_into(const float *src, const int file_dims[3], const int axis_of[3], cv_volume *vol,
                    ivr_err *err);

/* Whether axis_of is 0,1,2 (then src can be used as it is). */
int cv_reorder_is_identity(const int axis_of[3]);

#endif
