/* Operations on an axis-aligned cv_volume (after cv_orient), applied by
 * ivr-convert in this order: crop, permute, flip, resample. Each keeps the
 * geometry consistent: voxel (x,y,z) stays centred at
 * origin + (x*sx, y*sy, z*sz). Permute and flip are the user's edits of the
 * world (they move the volume in it); the directions stay the identity. */
#ifndef CV_OPS_H
#define CV_OPS_H

#include "cv_volume.h"

/* Keeps the half-open box lo <= idx < hi (box = x0,y0,z0,x1,y1,z1); the
 * origin moves to the centre of the first kept voxel. */
int cv_crop(cv_volume *vol, const int box[6], ivr_err *err);

/* New axis a is old axis perm[a] (numpy's transpose): dims, spacing, origin
 * move with it. perm must be a permutation of 0,1,2. */
int cv_permute(cv_volume *vol, const int perm[3], ivr_err *err);

/* Mirrors the voxels along `axis` in place: the volume keeps its box, so
 * origin and spacing do not change. */
void cv_flip(cv_volume *vol, int axis);

/* Trilinear resampling to dims, voxel-centre aligned: the first and last
 * voxel centres stay where they were, so spacing becomes
 * s*(n-1)/(N-1) and a linear ramp is reproduced exactly. An axis resampled
 * to 1 voxel keeps only the first slice. */
int cv_resample(cv_volume *vol, const int dims[3], ivr_err *err);

#endif
