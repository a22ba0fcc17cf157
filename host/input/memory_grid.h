/* The library's in-memory grid (docs/library.md): the header a file would
 * have, made from the caller's description, and the check that the blocks
 * the ranks hold tile it. Pure: no MPI, no I/O. */
#ifndef IVR_MEMORY_GRID_H
#define IVR_MEMORY_GRID_H

#include "base/error.h"
#include "input/volume.h"

/* The volume header of a dims grid of type voxels (IVR_SOURCE_MEMORY, the
 * host's byte order); refuses an axis under 2 voxels, a spacing that is
 * not positive and a type the renderer does not take. The block is left
 * empty for the caller to set. */
int memory_grid_info(const int dims[3], ivr_voxel_type type, const double spacing[3],
                     const double origin[3], ivr_volume_info *info, ivr_err *err);

/* boxes: every rank's block. Refuses, naming the ranks and their boxes, a
 * block outside the grid, two blocks that overlap and blocks that leave
 * voxels uncovered. */
int memory_blocks_check(const int dims[3], const ivr_box3i *boxes, int ranks, ivr_err *err);

#endif
