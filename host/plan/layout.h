/* The layout stage (docs/design.md: Ranks and groups, Object-space
 * partition, Volume interleaving, Pixel interleaving, Compositing): who holds
 * which part of the volume and of the image, and in which order the groups
 * composite. Pure: no MPI, no OpenCL, no I/O; every rank computes the same
 * answers from the same inputs, so ranks agree without talking.
 *
 * layout_init is the only function that can fail; it checks everything the
 * queries rely on, so the queries below cannot fail.
 *
 * Any rank count. N ranks form G = N / M groups of M = 2^i members; M must
 * divide N, G is any positive integer. G is factorised once into primes,
 * largest first (12 = 3 * 2 * 2, 8 = 2 * 2 * 2, 7 = 7): factor[0] .. factor[L-1].
 * That one factorisation drives both halves of the algorithm:
 *
 *   - the k-d tree: level l cuts each of its nodes into factor[l] slabs along
 *     the node's longest axis (in cells; ties to the lowest axis). Every slab
 *     of a level has the same number of groups under it, so slab k of f gets
 *     the cells [lo + floor(k * n / f), lo + floor((k + 1) * n / f)) of the
 *     node's n: voxels in proportion to its groups, up to one plane of
 *     rounding. For f = 2 that is the old middle cell, (lo + hi) / 2. The
 *     largest factors cut first, where the nodes are largest, so no brick
 *     becomes a thin sliver while it could still be cut across.
 *   - group IDs are mixed-radix numbers over the levels, the root's digit most
 *     significant; digit 0 is the lowest slab. For powers of two this is the
 *     old rule (the root split reads the highest bit of the group ID).
 *   - compositing round s blends the factor[L-1-s] groups that differ only in
 *     the digit of level L-1-s (deepest level first), radix-k style (Peterka
 *     et al. 2009): each cuts its current image region into f pieces, keeps
 *     the piece of its own digit and receives that piece from the f-1 others.
 *     With all factors 2 this is Ma's binary swap, byte for byte.
 *   - visibility: within a node the f slabs are met by every ray in the order
 *     front, front - 1, ..., 0, front + 1, ..., f - 1, where `front` is the
 *     slab the view meets first: slab 0 (orthographic view along +axis), slab
 *     f - 1 (along -axis), or the slab holding the perspective eye's
 *     coordinate (clamped to the node). Rays from the eye go one way along
 *     the axis, so the slabs below the eye come in descending order and those
 *     above in ascending order; the two sides share no ray. Applied at every
 *     node this gives a front-to-back order of all bricks for every view,
 *     however unequal the subtrees' shapes.
 *
 * The member lattice is GLOBAL (docs/design.md: Volume interleaving; a
 * deliberate change from the paper). A member keeps the voxels whose index is offset + stride * j
 * of the whole volume, not offset + stride * j counted from its brick's lower corner. Members with
 * the same local ID in neighbouring groups then hold pieces of one consistent subsampled volume and
 * brick seams stay invisible (with brick-relative lattices two neighbouring bricks could sample the
 * volume on different lattices). */
#ifndef IVR_LAYOUT_H
#define IVR_LAYOUT_H

#include <stddef.h>

#include "plan/camera.h"
#include "base/error.h"
#include "base/geometry.h"
#include "input/volume.h"

/* Most k-d levels (prime factors of G) and interleaving bits: G < 2^31 has at
 * most 30 prime factors. */
#define IVR_LAYOUT_MAX_BITS 30
/* Local IDs listed one by one in a summary (the rest follow the same rule). */
#define IVR_LAYOUT_SUMMARY_MEMBERS 64

/* What the options ask for. */
typedef struct {
    int ranks;             /* N >= 1 */
    int interleave;        /* i >= 0 with 2^i dividing N */
    int volume_interleave; /* 1: member lattices (paper); 0: each member holds the whole brick */
    int width, height;     /* image size in pixels */
} layout_request;

/* The checked layout, identical on every rank. Read-only for callers. */
typedef struct {
    int ranks, interleave;
    int members;                     /* M = 2^i ranks per group */
    int groups;                      /* G = N / M bricks */
    int levels;                      /* L: prime factors of G = k-d levels = compositing rounds */
    int factor[IVR_LAYOUT_MAX_BITS]; /* root level first, descending */
    int place[IVR_LAYOUT_MAX_BITS];  /* group-ID weight of level l's digit */
    int volume_interleave;
    int width, height;
    int dims[3];
    double spacing[3], origin[3];
    int lattice_stride[3]; /* s_a of every member; 1 1 1 with volume interleaving off */
} ivr_layout;

/* A group's k-d brick. It owns the cells [cell_lo, cell_hi) per axis, i.e.
 * voxels cell_lo .. cell_hi inclusive, and takes the samples inside
 * world_lo .. world_hi = origin + [cell_lo, cell_hi] * spacing. */
typedef struct {
    int group;
    int cell_lo[3], cell_hi[3];
    ivr_box3i voxels; /* [cell_lo, cell_hi + 1): the voxels its cells touch */
    double world_lo[3], world_hi[3];
} ivr_brick;

/* What one member of a group holds: lattice points offset + stride * j of
 * the volume (global lattice, see above), j = lattice_lo .. lattice_lo +
 * held_dims - 1 per axis. Those cover the brick (one beyond a face that is
 * off the lattice) plus one lattice point per side for central-difference
 * gradients, clamped to lattice points inside the volume; near the volume's
 * faces the renderer therefore clamps lattice coordinates. Each held point
 * is the tent-filtered value (half-width stride[a] along each axis; stride 1
 * is no filtering) of the source voxels around it. */
typedef struct {
    int local;
    int stride[3], offset[3];
    int lattice_lo[3];       /* lattice index j of held point (0,0,0) */
    int held_dims[3];        /* lattice points held per axis */
    int first_voxel[3];      /* volume index of held point (0,0,0): offset + stride * lattice_lo */
    double world_origin[3];  /* world position of held point (0,0,0) */
    double world_spacing[3]; /* stride * spacing */
    ivr_box3i source;        /* voxels to read: each held point +-(stride - 1), clamped */
    size_t held_voxels;      /* product of held_dims */
    int step_scale;          /* max_a stride[a]: the member steps Delta * step_scale */
} ivr_member;

/* A member's pixel lattice for one view (docs/design.md: Pixel
 * interleaving): which screen axis took bit 0 of the local ID (0 columns,
 * 1 rows), and the lattice that follows. */
typedef struct {
    int local;
    int first_axis;
    ivr_pixel_lattice lattice;
} ivr_pixels;

/* The compositing order of one rank, round by round, deepest level first.
 * Round s blends the factor[s] groups group + (j - digit[s]) * place[s],
 * j = 0 .. factor[s] - 1, which are the slabs of one k-d node cut along
 * axis[s]; this group is slab digit[s]. front[s] is the slab the view meets
 * first: the front-to-back order is front, front - 1, ..., 0, front + 1, ...,
 * factor[s] - 1 (layout_view_slab). With factor 2, front 0 means the lower
 * group is in front. */
typedef struct {
    int group, local;
    int stages; /* L */
    int factor[IVR_LAYOUT_MAX_BITS];
    int digit[IVR_LAYOUT_MAX_BITS];
    int place[IVR_LAYOUT_MAX_BITS];
    int axis[IVR_LAYOUT_MAX_BITS];
    int front[IVR_LAYOUT_MAX_BITS];
} ivr_schedule;

/* For the statistics: the whole pattern in one place. */
typedef struct {
    int ranks, interleave, groups, members, volume_interleave;
    int lattice_stride[3]; /* the same for every member */
    int pixel_first_axis;  /* 0: columns first, 1: rows first */
    int pixel_stride[2];   /* the same for every member */
    int listed;            /* min(members, IVR_LAYOUT_SUMMARY_MEMBERS) */
    struct {
        int lattice_offset[3];
        int pixel_offset[2];
        int compact[2];
    } member[IVR_LAYOUT_SUMMARY_MEMBERS];
} ivr_layout_summary;

/* Checks the request against the volume and fills lay: N >= 1, 2^i dividing
 * N, a volume of at least 2 voxels per axis whose k-d nodes each have at
 * least as many cells as slabs to cut, bricks at least one member lattice
 * stride thick, and an image at least as large as the pixel strides. */
int layout_init(const layout_request *req, const ivr_volume_info *vol, ivr_layout *lay,
                ivr_err *err);

int layout_group_of(const ivr_layout *lay, int rank); /* rank / M */
int layout_local_of(const ivr_layout *lay, int rank); /* rank % M */

/* The k-d brick of group 0 <= group < G. */
void layout_brick(const ivr_layout *lay, int group, ivr_brick *brick);

/* What member `local` of `group` holds; with volume interleaving off,
 * stride 1 and the brick plus one ghost layer (clamped) for every member. */
void layout_member(const ivr_layout *lay, int group, int local, ivr_member *member);

/* The world box of the whole volume: the first to the last voxel centre
 * (docs/design.md: World space). */
void layout_world_box(const ivr_layout *lay, double lo[3], double hi[3]);

/* The projected bounding rectangle of the whole volume's 8 corners, clamped
 * to the image; the whole image if a corner lies behind a perspective eye. */
void layout_volume_rect(const ivr_layout *lay, const ivr_camera *cam, ivr_screen_box *rect);

/* The pixel lattice of local ID `local` for this view: bits of the local ID
 * go to screen axes alternately, starting with the longer side of the
 * volume's rectangle (columns when wider or equal). cam must be built for
 * lay->width x lay->height. The pattern is view-dependent: recompute it when
 * the camera moves, and rearrange every frame with that frame's pattern. */
void layout_pixels(const ivr_layout *lay, const ivr_camera *cam, int local, ivr_pixels *pixels);

/* The same for a given first axis (0 columns, 1 rows) whatever the view:
 * the patterns an orbit may pass through (the memory model sizes both). */
void layout_pixels_along(const ivr_layout *lay, int first_axis, int local, ivr_pixels *pixels);

/* The compact pixels a brick's projection may cover: every compact pixel
 * whose screen centre lies inside the projected rectangle of the brick's 8
 * corners, padded by one compact pixel per side, clamped to the compact
 * image; the whole compact image if a corner lies behind a perspective eye. */
void layout_brick_rect(const ivr_camera *cam, const ivr_pixels *pixels, const ivr_brick *brick,
                       ivr_rect *rect);

/* G's prime factors, largest first, into factor[]; returns their count L
 * (0 for G = 1). groups >= 1. */
int layout_factorise(int groups, int factor[IVR_LAYOUT_MAX_BITS]);

/* The compositing rounds' radices for G = groups, round 0 (the deepest k-d
 * level) first: radix[s] = factor[L - 1 - s]; returns L. */
int layout_radices(int groups, int radix[IVR_LAYOUT_MAX_BITS]);

/* The compositing order of `rank` for this view. */
void layout_schedule(const ivr_layout *lay, const ivr_camera *cam, int rank, ivr_schedule *sched);

/* The slab at position pos (0 = frontmost) of the order that starts at slab
 * `front`: front - pos while pos <= front, then pos. */
static inline int layout_view_slab(int front, int pos) {
    return pos <= front ? front - pos : pos;
}

/* The rank that is slab j of round s of sched (in the same local ID). */
int layout_partner_rank(const ivr_layout *lay, const ivr_schedule *sched, int s, int j);

/* The front-to-back orders composite_run takes for `rank` in this view.
 * one_round = 0 (radix-k rounds, binary swap): for each round s, its
 * factor[s] slabs from layout_schedule's front. one_round = 1 (direct send,
 * one round of all groups): every group in the k-d tree's front-to-back
 * order (each node's slabs in their view order, depth first). order holds
 * at least G ints (the factors of G add up to at most G); returns the count
 * written. */
int layout_composite_order(const ivr_layout *lay, const ivr_camera *cam, int rank, int one_round,
                           int *order);

/* The summary for the statistics (pixel pattern for this view). */
void layout_summary(const ivr_layout *lay, const ivr_camera *cam, ivr_layout_summary *summary);

#endif
