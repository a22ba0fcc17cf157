/* The library's in-memory grid (input/memory_grid.h; docs/library.md): its
 * header as the pipeline reads a file's, and the check that the ranks'
 * blocks tile it. */
#include "input/memory_grid.h"

#include <stdio.h>
#include <string.h>

int memory_grid_info(const int dims[3], ivr_voxel_type type, const double spacing[3],
                     const double origin[3], ivr_volume_info *info, ivr_err *err) {
    memset(info, 0, sizeof *info);
    for (int a = 0; a < 3; a++) {
        if (dims[a] < 2)
            return ivr_fail(err,
                            "the grid is %d x %d x %d voxels: every axis needs 2 or more to "
                            "render between voxel centres",
                            dims[0], dims[1], dims[2]);
        if (!(spacing[a] > 0))
            return ivr_fail(err, "the grid's spacing %g,%g,%g: every spacing must be positive",
                            spacing[0], spacing[1], spacing[2]);
        info->dims[a] = dims[a];
        info->spacing[a] = spacing[a];
        info->origin[a] = origin[a];
    }
    if (type != IVR_U8 && type != IVR_U16 && type != IVR_I16 && type != IVR_F32)
        return ivr_fail(err, "voxel type %d: the renderer takes uint8, uint16, int16 and float32",
                        (int)type);
    info->type = type;
    const unsigned one = 1;
    info->big_endian = *(const unsigned char *)&one == 0; /* the host's: no swap */
    info->source = IVR_SOURCE_MEMORY;
    info->volume_index = -1;
    snprintf(info->data_path, sizeof info->data_path, "the blocks given to ivr_set_block");
    snprintf(info->source_note, sizeof info->source_note,
             "memory: the library caller's blocks, redistributed");
    return 0;
}

static void memory_box_text(const ivr_box3i *b, char *out, size_t len) {
    snprintf(out, len, "x %d..%d, y %d..%d, z %d..%d", b->lo[0], b->hi[0] - 1, b->lo[1],
             b->hi[1] - 1, b->lo[2], b->hi[2] - 1);
}

/* A non-empty block outside the grid, or -1. */
static int memory_outside(const int dims[3], const ivr_box3i *boxes, int ranks) {
    for (int r = 0; r < ranks; r++) {
        const ivr_box3i *b = &boxes[r];
        for (int a = 0; a < 3 && box_voxels(b) > 0; a++)
            if (b->lo[a] < 0 || b->hi[a] > dims[a])
                return r;
    }
    return -1;
}

/* Two ranks whose blocks share a voxel: 1 with *p < *q, else 0. */
static int memory_overlap(const ivr_box3i *boxes, int ranks, int *p, int *q) {
    for (int i = 0; i < ranks; i++)
        for (int j = i + 1; j < ranks; j++) {
            ivr_box3i both = box_meet(&boxes[i], &boxes[j]);
            if (box_voxels(&both) > 0) {
                *p = i, *q = j;
                return 1;
            }
        }
    return 0;
}

int memory_blocks_check(const int dims[3], const ivr_box3i *boxes, int ranks, ivr_err *err) {
    char a[96], b[96];
    int r = memory_outside(dims, boxes, ranks), p, q;
    if (r >= 0) {
        memory_box_text(&boxes[r], a, sizeof a);
        return ivr_fail(err, "rank %d's block (%s) reaches outside the %d x %d x %d grid", r, a,
                        dims[0], dims[1], dims[2]);
    }
    if (memory_overlap(boxes, ranks, &p, &q)) {
        memory_box_text(&boxes[p], a, sizeof a);
        memory_box_text(&boxes[q], b, sizeof b);
        return ivr_fail(err,
                        "the blocks of ranks %d (%s) and %d (%s) overlap: each voxel must "
                        "be given by one rank",
                        p, a, q, b);
    }
    long long held = 0, all = (long long)dims[0] * dims[1] * dims[2];
    for (r = 0; r < ranks; r++)
        held += (long long)box_voxels(&boxes[r]);
    if (held != all)
        return ivr_fail(err,
                        "the blocks of the %d ranks hold %lld of the grid's %lld voxels: %lld "
                        "are in no rank's block (a hole)",
                        ranks, held, all, all - held);
    return 0;
}
