/* Orientation: every reader states the file's index->world affine with
 * cv_set_affine; cv_orient then puts the voxels on an axis-aligned grid
 * with positive steps (dir = identity) whose world mapping is the file's:
 * every voxel centre stays at the same world point, and the origin becomes
 * the world position of the new voxel (0,0,0). Flips and permutations are
 * exact. An oblique affine whose axes are still perpendicular (a rotated
 * grid) is refused unless the caller chose how to resolve it; one whose axes
 * are not (a sheared grid, a skewed crystal cell) is resampled unless the
 * caller said otherwise, since snapping it would change the shapes in it. */
#ifndef CV_ORIENT_H
#define CV_ORIENT_H

#include "cv_volume.h"

/* An index axis within this angle (radians) of a world axis counts as
 * aligned with it and is snapped: over 1000 voxels the snap moves a voxel
 * centre by at most 0.1 voxel. Headers written with 6 significant digits
 * stay well inside it. */
#define CV_OBLIQUE_TOL 1e-4

typedef enum {
    CV_OBLIQUE_AUTO,    /* no --oblique: resample a sheared grid, refuse a rotated one */
    CV_OBLIQUE_REFUSE,  /* fail, naming --oblique */
    CV_OBLIQUE_NEAREST, /* snap each axis to its nearest world axis (about the centre) */
    CV_OBLIQUE_RESAMPLE /* trilinear onto an axis-aligned grid over the world bounding box */
} cv_oblique;

/* Sets the affine from step[k], the world vector between neighbouring voxel
 * centres along index axis k (spacing = its length, dir = its direction),
 * and origin, the world position of voxel (0,0,0) (NaN components: 0).
 * Fails on steps that are not finite or zero, an infinite origin, or
 * directions that do not span 3-D space. */
int cv_set_affine(cv_volume *vol, const double step[3][3], const double origin[3], ivr_err *err);

/* The assignment of index axes to world axes: index axis k runs along world
 * axis world[k], towards + (sign 1) or - (sign -1); angle[k] is how far it
 * is off that axis, in radians. Chosen to maximise the total alignment. */
typedef struct {
    int world[3];
    int sign[3];
    double angle[3];
} cv_axis_map;

void cv_axis_map_find(const cv_volume *vol, cv_axis_map *map);

/* Whether two of vol's index axes are more than CV_OBLIQUE_TOL off
 * perpendicular (a sheared grid). */
int cv_volume_sheared(const cv_volume *vol);

/* Makes vol axis-aligned (see the top of this file). Directions within
 * CV_OBLIQUE_TOL of a world axis are snapped, keeping the volume's centre;
 * beyond it `mode` decides (CV_OBLIQUE_AUTO resamples with a note, cv_note.h,
 * when the grid is sheared, else refuses). */
int cv_orient(cv_volume *vol, cv_oblique mode, ivr_err *err);

#endif
