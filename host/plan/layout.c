#include "plan/layout.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

/* A k-d region in cells, [lo, hi) per axis. */
typedef struct {
    int lo[3], hi[3];
} kd_region;

/* Bit b of the local ID moves the member along axis b % 3 (x, y, z, x, ...);
 * the first bit given to an axis is the least significant of its offset. */
static void lattice_bits(int interleave, int local, int stride[3], int offset[3]) {
    for (int a = 0; a < 3; a++) {
        stride[a] = 1;
        offset[a] = 0;
    }
    for (int b = 0; b < interleave; b++) {
        int a = b % 3;
        offset[a] += ((local >> b) & 1) * stride[a];
        stride[a] *= 2;
    }
}

/* The same for screen axes, alternating from first_axis. */
static void pixel_bits(int interleave, int local, int first_axis, int stride[2], int offset[2]) {
    stride[0] = stride[1] = 1;
    offset[0] = offset[1] = 0;
    for (int b = 0; b < interleave; b++) {
        int a = (first_axis + b) % 2;
        offset[a] += ((local >> b) & 1) * stride[a];
        stride[a] *= 2;
    }
}

static kd_region kd_root(const ivr_layout *lay) {
    kd_region r;
    for (int a = 0; a < 3; a++) {
        r.lo[a] = 0;
        r.hi[a] = lay->dims[a] - 1;
    }
    return r;
}

/* Longest axis in cells; ties go to the lowest axis index. */
static int kd_axis(const kd_region *r) {
    int best = 0;
    for (int a = 1; a < 3; a++)
        if (r->hi[a] - r->lo[a] > r->hi[best] - r->lo[best])
            best = a;
    return best;
}

/* Plane k (0 <= k <= f) of the cut of r into f slabs along axis: slab k is
 * [plane k, plane k + 1). */
static int kd_plane(const kd_region *r, int axis, int f, int k) {
    return r->lo[axis] + (int)((long long)k * (r->hi[axis] - r->lo[axis]) / f);
}

/* Slab k of the cut of r into f slabs along its longest axis. */
static kd_region kd_slab(kd_region r, int f, int k) {
    int a = kd_axis(&r);
    int lo = kd_plane(&r, a, f, k), hi = kd_plane(&r, a, f, k + 1);
    r.lo[a] = lo;
    r.hi[a] = hi;
    return r;
}

/* The digit of level l in a group ID (mixed radix, the root most significant). */
static int level_digit(const ivr_layout *lay, int group, int l) {
    return group / lay->place[l] % lay->factor[l];
}

/* The node `levels` cuts below the root on group's path. */
static kd_region kd_descend(const ivr_layout *lay, int group, int levels) {
    kd_region r = kd_root(lay);
    for (int l = 0; l < levels; l++)
        r = kd_slab(r, lay->factor[l], level_digit(lay, group, l));
    return r;
}

/* "3x2x2": the factors as a product, for messages. */
static void factors_text(const ivr_layout *lay, char *text, size_t size) {
    size_t n = (size_t)snprintf(text, size, "%d", lay->levels ? lay->factor[0] : 1);
    for (int l = 1; l < lay->levels && n < size; l++)
        n += (size_t)snprintf(text + n, size - n, "x%d", lay->factor[l]);
}

static int check_thickness(const ivr_layout *lay, const kd_region *r, int group, ivr_err *err) {
    const int *s = lay->lattice_stride;
    for (int a = 0; a < 3; a++)
        if (r->hi[a] - r->lo[a] < s[a])
            return ivr_fail(err,
                            "bricks too thin for their ghosts: %d groups cut the %dx%dx%d "
                            "volume into bricks as thin as %dx%dx%d cells (group %d), fewer than "
                            "the member lattice stride %dx%dx%d of %d members per group; use "
                            "fewer ranks, another interleaving factor or --volume-interleave off",
                            lay->groups, lay->dims[0], lay->dims[1], lay->dims[2],
                            r->hi[0] - r->lo[0], r->hi[1] - r->lo[1], r->hi[2] - r->lo[2], group,
                            s[0], s[1], s[2], lay->members);
    return 0;
}

static int fail_cut(const ivr_layout *lay, const kd_region *r, int f, ivr_err *err) {
    static const char axis_name[3] = {'x', 'y', 'z'};
    char factors[256];
    factors_text(lay, factors, sizeof factors);
    return ivr_fail(err,
                    "more ranks than the volume can be split into: %d groups (k-d cuts %s) "
                    "bring the %dx%dx%d volume down to a brick of %dx%dx%d cells that cannot "
                    "be cut into %d slabs along %c; use fewer ranks or a higher interleaving "
                    "factor",
                    lay->groups, factors, lay->dims[0], lay->dims[1], lay->dims[2],
                    r->hi[0] - r->lo[0], r->hi[1] - r->lo[1], r->hi[2] - r->lo[2], f,
                    axis_name[kd_axis(r)]);
}

/* Walks the whole tree once so that every rank refuses the same layouts;
 * prefix is the group-ID digits read so far. */
static int kd_check(const ivr_layout *lay, kd_region r, int depth, int prefix, ivr_err *err) {
    if (depth == lay->levels)
        return check_thickness(lay, &r, prefix, err);
    int a = kd_axis(&r), f = lay->factor[depth];
    if (r.hi[a] - r.lo[a] < f)
        return fail_cut(lay, &r, f, err);
    for (int k = 0; k < f; k++)
        if (kd_check(lay, kd_slab(r, f, k), depth + 1, prefix * f + k, err) < 0)
            return -1;
    return 0;
}

/* "0, 1" for 6 ranks: the interleaving factors whose 2^i divides ranks. */
static void allowed_text(int ranks, char *text, size_t size) {
    size_t n = 0;
    text[0] = 0;
    for (int i = 0; i <= IVR_LAYOUT_MAX_BITS && ranks % (1 << i) == 0 && n < size; i++)
        n += (size_t)snprintf(text + n, size - n, "%s%d", i ? ", " : "", i);
}

static int check_groups(const layout_request *req, ivr_err *err) {
    if (req->ranks < 1)
        return ivr_fail(err, "%d ranks: ivr needs at least one", req->ranks);
    char allowed[256];
    allowed_text(req->ranks, allowed, sizeof allowed);
    int i = req->interleave;
    if (i < 0 || i > IVR_LAYOUT_MAX_BITS)
        return ivr_fail(err, "interleaving factor %d is not in [0, %d]; %d ranks allow i = %s", i,
                        IVR_LAYOUT_MAX_BITS, req->ranks, allowed);
    if (req->ranks % (1 << i))
        return ivr_fail(err,
                        "interleaving factor %d does not fit %d ranks: groups of 2^%d = %d "
                        "ranks must divide %d; %d ranks allow i = %s",
                        i, req->ranks, i, 1 << i, req->ranks, req->ranks, allowed);
    return 0;
}

static int check_volume(const ivr_volume_info *vol, ivr_err *err) {
    static const char axis_name[3] = {'x', 'y', 'z'};
    for (int a = 0; a < 3; a++) {
        if (vol->dims[a] < 2)
            return ivr_fail(err, "the %dx%dx%d volume has fewer than 2 voxels along %c",
                            vol->dims[0], vol->dims[1], vol->dims[2], axis_name[a]);
        if (!(vol->spacing[a] > 0))
            return ivr_fail(err, "voxel spacing %g along %c is not positive", vol->spacing[a],
                            axis_name[a]);
    }
    return 0;
}

/* Whatever the view, one screen axis takes ceil(i/2) bits: both sides must
 * hold that many strides so that every member owns at least one pixel. */
static int check_image(const layout_request *req, ivr_err *err) {
    int need = 1 << ((req->interleave + 1) / 2);
    if (req->width < need || req->height < need)
        return ivr_fail(err,
                        "a %dx%d image is too small to interleave over %d ranks per group: "
                        "each side needs at least %d pixels",
                        req->width, req->height, 1 << req->interleave, need);
    return 0;
}

int layout_init(const layout_request *req, const ivr_volume_info *vol, ivr_layout *lay,
                ivr_err *err) {
    if (check_groups(req, err) < 0 || check_volume(vol, err) < 0 || check_image(req, err) < 0)
        return -1;
    memset(lay, 0, sizeof *lay);
    lay->ranks = req->ranks;
    lay->interleave = req->interleave;
    lay->members = 1 << req->interleave;
    lay->groups = req->ranks / lay->members;
    lay->levels = layout_factorise(lay->groups, lay->factor);
    int place = 1;
    for (int l = lay->levels - 1; l >= 0; l--) {
        lay->place[l] = place;
        place *= lay->factor[l];
    }
    lay->volume_interleave = req->volume_interleave != 0;
    lay->width = req->width;
    lay->height = req->height;
    memcpy(lay->dims, vol->dims, sizeof lay->dims);
    memcpy(lay->spacing, vol->spacing, sizeof lay->spacing);
    memcpy(lay->origin, vol->origin, sizeof lay->origin);
    int offset[3];
    lattice_bits(lay->volume_interleave ? lay->interleave : 0, 0, lay->lattice_stride, offset);
    return kd_check(lay, kd_root(lay), 0, 0, err);
}

int layout_group_of(const ivr_layout *lay, int rank) {
    return rank / lay->members;
}

int layout_local_of(const ivr_layout *lay, int rank) {
    return rank % lay->members;
}

void layout_brick(const ivr_layout *lay, int group, ivr_brick *brick) {
    kd_region r = kd_descend(lay, group, lay->levels);
    memset(brick, 0, sizeof *brick);
    brick->group = group;
    for (int a = 0; a < 3; a++) {
        brick->cell_lo[a] = brick->voxels.lo[a] = r.lo[a];
        brick->cell_hi[a] = r.hi[a];
        brick->voxels.hi[a] = r.hi[a] + 1;
        brick->world_lo[a] = lay->origin[a] + r.lo[a] * lay->spacing[a];
        brick->world_hi[a] = lay->origin[a] + r.hi[a] * lay->spacing[a];
    }
}

/* One axis of a member: the lattice points covering voxels c0..c1 (the
 * nearest at or beyond each face) plus one per side for gradients, clamped
 * to the lattice points that exist; the source reaches each held point's
 * tent footprint. layout_init guarantees offset <= dims - 1. */
static void member_axis(const ivr_layout *lay, const ivr_brick *brick, int a, ivr_member *m) {
    int s = m->stride[a], o = m->offset[a], n = lay->dims[a];
    int last = (n - 1 - o) / s;
    int lo = ivr_int_max(ivr_floor_div(brick->cell_lo[a] - o, s) - 1, 0);
    int hi = ivr_int_min(ivr_ceil_div(brick->cell_hi[a] - o, s) + 1, last);
    m->lattice_lo[a] = lo;
    m->held_dims[a] = hi - lo + 1;
    m->first_voxel[a] = o + s * lo;
    m->world_origin[a] = lay->origin[a] + m->first_voxel[a] * lay->spacing[a];
    m->world_spacing[a] = s * lay->spacing[a];
    m->source.lo[a] = ivr_int_max(m->first_voxel[a] - (s - 1), 0);
    m->source.hi[a] = ivr_int_min(o + s * hi + (s - 1), n - 1) + 1;
}

void layout_member(const ivr_layout *lay, int group, int local, ivr_member *member) {
    ivr_brick brick;
    layout_brick(lay, group, &brick);
    memset(member, 0, sizeof *member);
    member->local = local;
    lattice_bits(lay->volume_interleave ? lay->interleave : 0, local, member->stride,
                 member->offset);
    member->held_voxels = 1;
    member->step_scale = 1;
    for (int a = 0; a < 3; a++) {
        member_axis(lay, &brick, a, member);
        member->held_voxels *= (size_t)member->held_dims[a];
        member->step_scale = ivr_int_max(member->step_scale, member->stride[a]);
    }
}

/* Screen rectangle of a world box's corners; 0 if one is behind the eye. */
static int project_box(const ivr_camera *cam, const double lo[3], const double hi[3],
                       ivr_screen_box *r) {
    r->x0 = r->y0 = INFINITY;
    r->x1 = r->y1 = -INFINITY;
    for (int c = 0; c < 8; c++) {
        double p[3], x, y;
        for (int a = 0; a < 3; a++)
            p[a] = (c >> a) & 1 ? hi[a] : lo[a];
        if (!camera_project(cam, p, &x, &y))
            return 0;
        r->x0 = fmin(r->x0, x);
        r->x1 = fmax(r->x1, x);
        r->y0 = fmin(r->y0, y);
        r->y1 = fmax(r->y1, y);
    }
    return 1;
}

void layout_world_box(const ivr_layout *lay, double lo[3], double hi[3]) {
    for (int a = 0; a < 3; a++) {
        lo[a] = lay->origin[a];
        hi[a] = lay->origin[a] + (lay->dims[a] - 1) * lay->spacing[a];
    }
}

void layout_volume_rect(const ivr_layout *lay, const ivr_camera *cam, ivr_screen_box *rect) {
    double lo[3], hi[3], w = lay->width, h = lay->height;
    layout_world_box(lay, lo, hi);
    if (!project_box(cam, lo, hi, rect)) {
        *rect = (ivr_screen_box){0, 0, w, h};
        return;
    }
    rect->x0 = fmin(fmax(rect->x0, 0), w);
    rect->x1 = fmin(fmax(rect->x1, 0), w);
    rect->y0 = fmin(fmax(rect->y0, 0), h);
    rect->y1 = fmin(fmax(rect->y1, 0), h);
}

static int pixel_first_axis(const ivr_layout *lay, const ivr_camera *cam) {
    ivr_screen_box r;
    layout_volume_rect(lay, cam, &r);
    return r.x1 - r.x0 >= r.y1 - r.y0 ? 0 : 1;
}

static void fill_pixels(const ivr_layout *lay, int first_axis, int local, ivr_pixels *p) {
    memset(p, 0, sizeof *p);
    p->local = local;
    p->first_axis = first_axis;
    pixel_bits(lay->interleave, local, first_axis, p->lattice.stride, p->lattice.offset);
    ivr_lattice_fit(&p->lattice, lay->width, lay->height);
}

void layout_pixels(const ivr_layout *lay, const ivr_camera *cam, int local, ivr_pixels *pixels) {
    fill_pixels(lay, pixel_first_axis(lay, cam), local, pixels);
}

void layout_pixels_along(const ivr_layout *lay, int first_axis, int local, ivr_pixels *pixels) {
    fill_pixels(lay, first_axis ? 1 : 0, local, pixels);
}

/* Compact pixels u whose centre stride*u + offset + 0.5 lies in [lo, hi],
 * padded by one per side and clamped to [0, count); 0 if none. Computed in
 * double so that far-off projections cannot overflow an int. */
static int compact_span(double lo, double hi, int stride, int offset, int count, int *u0, int *u1) {
    double a = ceil((lo - offset - 0.5) / stride) - 1;
    double b = floor((hi - offset - 0.5) / stride) + 2;
    a = fmax(a, 0);
    b = fmin(b, count);
    if (!(a < b))
        return 0;
    *u0 = (int)a;
    *u1 = (int)b;
    return 1;
}

void layout_brick_rect(const ivr_camera *cam, const ivr_pixels *pixels, const ivr_brick *brick,
                       ivr_rect *rect) {
    const ivr_pixel_lattice *lat = &pixels->lattice;
    ivr_screen_box s;
    *rect = (ivr_rect){0, 0, lat->compact[0], lat->compact[1]};
    if (!project_box(cam, brick->world_lo, brick->world_hi, &s))
        return;
    if (!compact_span(s.x0, s.x1, lat->stride[0], lat->offset[0], lat->compact[0], &rect->x0,
                      &rect->x1) ||
        !compact_span(s.y0, s.y1, lat->stride[1], lat->offset[1], lat->compact[1], &rect->y0,
                      &rect->y1))
        *rect = (ivr_rect){0, 0, 0, 0};
}

int layout_factorise(int groups, int factor[IVR_LAYOUT_MAX_BITS]) {
    int found[IVR_LAYOUT_MAX_BITS], n = 0;
    for (int p = 2; groups > 1 && n < IVR_LAYOUT_MAX_BITS;) {
        if ((long long)p * p > groups)
            p = groups; /* what is left is prime */
        if (groups % p == 0) {
            found[n++] = p;
            groups /= p;
        } else
            p++;
    }
    for (int l = 0; l < n; l++)
        factor[l] = found[n - 1 - l];
    return n;
}

int layout_radices(int groups, int radix[IVR_LAYOUT_MAX_BITS]) {
    int factor[IVR_LAYOUT_MAX_BITS];
    int levels = layout_factorise(groups, factor);
    for (int s = 0; s < levels; s++)
        radix[s] = factor[levels - 1 - s];
    return levels;
}

/* The slab of node r (cut into f along axis a) that the view meets first.
 * Orthographic rays travel from low to high along a when the view
 * direction's component is positive; a perspective eye meets first the slab
 * that holds its coordinate (the nearest end slab when outside the node). */
static int front_slab(const ivr_layout *lay, const ivr_camera *cam, const kd_region *r, int a,
                      int f) {
    if (!cam->perspective)
        return cam->forward[a] > 0 ? 0 : f - 1;
    int k = 0;
    for (int j = 1; j < f; j++)
        if (cam->eye[a] >= lay->origin[a] + kd_plane(r, a, f, j) * lay->spacing[a])
            k = j;
    return k;
}

void layout_schedule(const ivr_layout *lay, const ivr_camera *cam, int rank, ivr_schedule *sched) {
    memset(sched, 0, sizeof *sched);
    int g = layout_group_of(lay, rank);
    sched->group = g;
    sched->local = layout_local_of(lay, rank);
    sched->stages = lay->levels;
    for (int s = 0; s < sched->stages; s++) {
        /* Round s blends the slabs of the node at level L - 1 - s. */
        int l = lay->levels - 1 - s;
        kd_region node = kd_descend(lay, g, l);
        int a = kd_axis(&node);
        sched->factor[s] = lay->factor[l];
        sched->digit[s] = level_digit(lay, g, l);
        sched->place[s] = lay->place[l];
        sched->axis[s] = a;
        sched->front[s] = front_slab(lay, cam, &node, a, lay->factor[l]);
    }
}

int layout_partner_rank(const ivr_layout *lay, const ivr_schedule *sched, int s, int j) {
    int group = sched->group + (j - sched->digit[s]) * sched->place[s];
    return group * lay->members + sched->local;
}

/* Appends the groups under node r (at `level`, group-ID digits `prefix` so
 * far) in front-to-back order. */
static void kd_order(const ivr_layout *lay, const ivr_camera *cam, kd_region r, int level,
                     int prefix, int *order, int *n) {
    if (level == lay->levels) {
        order[(*n)++] = prefix;
        return;
    }
    int f = lay->factor[level], a = kd_axis(&r), front = front_slab(lay, cam, &r, a, f);
    for (int pos = 0; pos < f; pos++) {
        int k = layout_view_slab(front, pos);
        kd_order(lay, cam, kd_slab(r, f, k), level + 1, prefix * f + k, order, n);
    }
}

int layout_composite_order(const ivr_layout *lay, const ivr_camera *cam, int rank, int one_round,
                           int *order) {
    int n = 0;
    if (one_round) {
        if (lay->groups > 1)
            kd_order(lay, cam, kd_root(lay), 0, 0, order, &n);
        return n;
    }
    ivr_schedule sched;
    layout_schedule(lay, cam, rank, &sched);
    for (int s = 0; s < sched.stages; s++)
        for (int pos = 0; pos < sched.factor[s]; pos++)
            order[n++] = layout_view_slab(sched.front[s], pos);
    return n;
}

void layout_summary(const ivr_layout *lay, const ivr_camera *cam, ivr_layout_summary *summary) {
    memset(summary, 0, sizeof *summary);
    summary->ranks = lay->ranks;
    summary->interleave = lay->interleave;
    summary->groups = lay->groups;
    summary->members = lay->members;
    summary->volume_interleave = lay->volume_interleave;
    memcpy(summary->lattice_stride, lay->lattice_stride, sizeof summary->lattice_stride);
    summary->pixel_first_axis = pixel_first_axis(lay, cam);
    summary->listed = ivr_int_min(lay->members, IVR_LAYOUT_SUMMARY_MEMBERS);
    for (int m = 0; m < summary->listed; m++) {
        int stride[3];
        ivr_pixels p;
        lattice_bits(lay->volume_interleave ? lay->interleave : 0, m, stride,
                     summary->member[m].lattice_offset);
        fill_pixels(lay, summary->pixel_first_axis, m, &p);
        memcpy(summary->member[m].pixel_offset, p.lattice.offset, sizeof p.lattice.offset);
        memcpy(summary->member[m].compact, p.lattice.compact, sizeof p.lattice.compact);
        memcpy(summary->pixel_stride, p.lattice.stride, sizeof p.lattice.stride);
    }
}
