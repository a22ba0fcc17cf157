/* The load stage: MPI-IO reads in z-slabs, tent filter and subsampling plane
 * by plane; with member lattices, one read of the group's box shared through
 * an exchange inside the group (see load.h for the contract and the design). */
#include "load.h"

#include <limits.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "inject.h"

typedef enum {
    LOAD_DIRECT, /* stride 1, same voxel size in file and memory: read into the result */
    LOAD_PICK,   /* no filter: keep every s-th source voxel */
    LOAD_TENT    /* tent filter, then keep the lattice points */
} load_mode;

/* The source voxels of one held point along one axis, as indices relative to
 * the read box: first .. first + count - 1, the point itself at centre. */
typedef struct {
    int first, count, centre;
    float wsum; /* sum of the weights stride - |d|: exact, small integers */
} load_taps;

/* One member lattice along x or y (members with the same offset share it):
 * its held points, the first one relative to the read box, and their taps. */
typedef struct {
    int held, first;
    load_taps *taps; /* LOAD_TENT only */
} load_line;

/* The group exchange (load.h): this rank's group, what the group reads, the
 * distinct x and y lattices of its members and the per-round buffers. */
typedef struct {
    MPI_Comm comm; /* the group, ranked by local ID; MPI_COMM_NULL until split */
    int group, members, me;
    ivr_member *mem;     /* every member of the group, from the layout */
    int lattices[2];     /* distinct lattices along x, y: the strides */
    load_line *line[2];  /* per axis, per offset */
    size_t *xplane_at;   /* per x offset: its floats' start in xplanes */
    float *xplanes;      /* LOAD_TENT: the X pass of one plane on every x lattice */
    size_t *plane_bytes; /* per member: one plane of its (x, y) lattice as sent */
    size_t send_cap, recv_cap;
    int per_round; /* P: source planes each member reads a round */
    int rounds;    /* the group's rounds: ceil(planes / (M P)) */
    int *counts;   /* 5 M ints: send counts, displacements, receive ones, pack cursors */
    unsigned char *send, *recv;
    const unsigned char **made; /* per (x, y) lattice: this plane's values, once made */
} load_group;

/* One rank's load: what it reads, what it keeps, its buffers and handles. */
typedef struct {
    const ivr_volume_info *info;
    const ivr_member *member;
    load_mode mode;
    int exchange; /* 1: the group reads its box once and exchanges (load.h) */
    ivr_voxel_type mtype;
    size_t fsize, msize; /* bytes per voxel in the file, in memory */
    int swap;
    int stride[3];
    ivr_box3i rbox;            /* voxels read: the member's source box, or its group's (exchange) */
    int rdims[3], hdims[3];    /* read box and held lattice sizes */
    size_t row_raw, plane_raw; /* raw bytes of one read row, one read plane */
    size_t held_plane;         /* held voxels per held z-plane */
    int slab_planes, rounds;   /* source planes per slab, slabs of this rank */
    int planes_done;           /* held planes finished */
    load_taps *taps[3];        /* LOAD_TENT: per held point per axis */
    unsigned char *out, *raw, *row; /* result, raw slab, one read row in memory type */
    float *frow, *xplane, *yrow, *acc;
    size_t held_bytes, slab_bytes;
    load_group g;
    MPI_Datatype elem_type, file_type, row_type;
    MPI_File file;
    MPI_Offset file_size;
    int opened;
    int failed; /* this rank's err holds a message */
    load_stats st;
} load_ctx;

/* a * b, or 0 and *ovf set when it does not fit a size_t. */
static size_t load_mul(size_t a, size_t b, int *ovf) {
    size_t r;
    if (__builtin_mul_overflow(a, b, &r)) {
        *ovf = 1;
        return 0;
    }
    return r;
}

static size_t load_add(size_t a, size_t b, int *ovf) {
    size_t r;
    if (__builtin_add_overflow(a, b, &r)) {
        *ovf = 1;
        return 0;
    }
    return r;
}

static int load_floor_div(int a, int b) { /* b > 0 */
    return a >= 0 ? a / b : -((-a + b - 1) / b);
}

static int load_fail_here(load_ctx *c, ivr_err *err, const char *what) {
    c->failed = 1;
    return ivr_fail(err, "%s: %s", c->info->data_path, what);
}

/* ---- preparation: purely local, so a failure here cannot desynchronise
 * the collectives that follow ---- */

static int load_check_inputs(load_ctx *c, const ivr_layout *lay, ivr_err *err) {
    const ivr_member *m = c->member;
    for (int a = 0; a < 3; a++) {
        if (lay->dims[a] != c->info->dims[a] || m->stride[a] < 1 || m->held_dims[a] < 1 ||
            m->first_voxel[a] < 0 ||
            m->first_voxel[a] + (long long)m->stride[a] * (m->held_dims[a] - 1) >=
                c->info->dims[a]) {
            c->failed = 1;
            return ivr_fail(err,
                            "%s: the member (lattice %dx%dx%d from voxel %d,%d,%d, stride "
                            "%d,%d,%d) does not fit the %dx%dx%d volume of the layout",
                            c->info->data_path, m->held_dims[0], m->held_dims[1], m->held_dims[2],
                            m->first_voxel[0], m->first_voxel[1], m->first_voxel[2], m->stride[0],
                            m->stride[1], m->stride[2], lay->dims[0], lay->dims[1], lay->dims[2]);
        }
    }
    return 0;
}

/* The voxels a member needs: each lattice point's tent footprint (the
 * layout's source box) when filtering, otherwise the lattice points alone,
 * first .. last. */
static ivr_box3i load_member_box(const ivr_member *m, load_mode mode) {
    ivr_box3i b = m->source;
    if (mode != LOAD_TENT) {
        for (int a = 0; a < 3; a++) {
            b.lo[a] = m->first_voxel[a];
            b.hi[a] = m->first_voxel[a] + m->stride[a] * (m->held_dims[a] - 1) + 1;
        }
    }
    return b;
}

static void load_choose_mode(load_ctx *c, int tent_filter) {
    const ivr_member *m = c->member;
    int strided = 0, same_size = c->fsize == c->msize;
    for (int a = 0; a < 3; a++) {
        c->stride[a] = m->stride[a];
        c->hdims[a] = m->held_dims[a];
        strided |= m->stride[a] > 1;
    }
    c->mode = strided && tent_filter ? LOAD_TENT : !strided && same_size ? LOAD_DIRECT : LOAD_PICK;
    c->rbox = load_member_box(m, c->mode);
}

/* Slabs of whole source planes: at most `budget` raw bytes and, when the
 * slab is a buffer of its own, at most a quarter of the held bytes, so that
 * it never dominates a rank's memory (nor is the whole source box); never
 * less than one plane. A direct read lands in the result, so only the
 * budget (the size of one read) applies. A read's row count fits an int. */
static size_t load_slab_cap(const load_ctx *c, size_t budget) {
    return c->mode != LOAD_DIRECT && c->held_bytes / 4 < budget ? c->held_bytes / 4 : budget;
}

static void load_choose_slab(load_ctx *c, size_t budget) {
    size_t planes = load_slab_cap(c, budget) / c->plane_raw;
    size_t max_planes = (size_t)INT_MAX / (size_t)c->rdims[1];
    if (planes > max_planes) {
        planes = max_planes;
    }
    if (planes > (size_t)c->rdims[2]) {
        planes = (size_t)c->rdims[2];
    }
    c->slab_planes = planes < 1 ? 1 : (int)planes;
    c->rounds = (c->rdims[2] + c->slab_planes - 1) / c->slab_planes;
}

static int load_sizes(load_ctx *c, size_t budget, ivr_err *err) {
    int ovf = 0;
    for (int a = 0; a < 3; a++) {
        c->rdims[a] = c->rbox.hi[a] - c->rbox.lo[a];
    }
    c->row_raw = load_mul((size_t)c->rdims[0], c->fsize, &ovf);
    c->plane_raw = load_mul(c->row_raw, (size_t)c->rdims[1], &ovf);
    c->held_plane = load_mul((size_t)c->hdims[0], (size_t)c->hdims[1], &ovf);
    c->held_bytes = load_mul(load_mul(c->held_plane, (size_t)c->hdims[2], &ovf), c->msize, &ovf);
    if (ovf || c->row_raw > (size_t)INT_MAX) {
        return load_fail_here(c, err, "the member's voxels do not fit in memory sizes");
    }
    if (!c->exchange) {
        load_choose_slab(c, budget);
    }
    return 0;
}

/* The taps of member m's held points along axis a, relative to rel_lo. */
static void load_axis_taps(const ivr_member *m, int a, int n, int rel_lo, load_taps *t) {
    int s = m->stride[a];
    for (int j = 0; j < m->held_dims[a]; j++) {
        int p = m->first_voxel[a] + s * j;
        int lo = p - (s - 1) < 0 ? 0 : p - (s - 1);
        int hi = p + (s - 1) > n - 1 ? n - 1 : p + (s - 1);
        t[j].first = lo - rel_lo;
        t[j].count = hi - lo + 1;
        t[j].centre = p - rel_lo;
        t[j].wsum = 0.0f;
        for (int q = lo; q <= hi; q++) {
            t[j].wsum += (float)(s - abs(q - p));
        }
    }
}

#define LOAD_ALIGN 4096

/* malloc that counts what it takes towards the slab (streaming) bytes. */
static void *load_alloc_slab(load_ctx *c, size_t bytes, int *ovf) {
    if (*ovf) {
        return NULL;
    }
    c->slab_bytes += bytes;
    return malloc(bytes ? bytes : 1);
}

static int load_fail_slab_memory(load_ctx *c, ivr_err *err) {
    c->failed = 1;
    return ivr_fail(err, "%s: out of memory for %zu bytes of slab buffers (%d planes of %zu bytes)",
                    c->info->data_path, c->slab_bytes, c->slab_planes, c->plane_raw);
}

/* Page-aligned: a CPU device renders from these bytes in place (render.h:
 * render_create). */
static int load_alloc_out(load_ctx *c, ivr_err *err) {
    void *out = NULL;
    c->out = posix_memalign(&out, LOAD_ALIGN, c->held_bytes ? c->held_bytes : 1) == 0 ? out : NULL;
    if (!c->out) {
        c->failed = 1;
        return ivr_fail(err, "%s: out of memory for %zu bytes of held voxels", c->info->data_path,
                        c->held_bytes);
    }
    return 0;
}

/* The z pass's accumulators (two held planes) and the own taps; the x and y
 * taps only where this rank filters its own planes. */
static int load_alloc_tent(load_ctx *c, int *ovf) {
    size_t fl = sizeof(float), hx = (size_t)c->hdims[0];
    size_t acc_planes = c->stride[2] > 1 ? 2 : 1;
    int bad = 0;
    if (!c->exchange) {
        c->frow = load_alloc_slab(c, load_mul((size_t)c->rdims[0], fl, ovf), ovf);
        c->xplane =
            load_alloc_slab(c, load_mul(load_mul((size_t)c->rdims[1], hx, ovf), fl, ovf), ovf);
        c->yrow = load_alloc_slab(c, hx * fl, ovf);
        bad |= !c->frow || !c->xplane || !c->yrow;
    }
    c->acc = load_alloc_slab(c, load_mul(load_mul(c->held_plane, acc_planes, ovf), fl, ovf), ovf);
    bad |= !c->acc || *ovf;
    for (int a = 0; a < 3 && !bad; a++) {
        c->taps[a] = load_alloc_slab(c, (size_t)c->hdims[a] * sizeof(load_taps), ovf);
        bad |= !c->taps[a];
        if (c->taps[a]) {
            load_axis_taps(c->member, a, c->info->dims[a], c->rbox.lo[a], c->taps[a]);
        }
    }
    if (!bad) {
        memset(c->acc, 0, c->held_plane * acc_planes * fl);
    }
    return bad;
}

static int load_alloc(load_ctx *c, ivr_err *err) {
    int ovf = 0;
    if (load_alloc_out(c, err) != 0) {
        return -1;
    }
    int need_raw = c->mode != LOAD_DIRECT && !c->exchange;
    size_t raw = need_raw ? load_mul((size_t)c->slab_planes, c->plane_raw, &ovf) : 0;
    c->raw = need_raw ? load_alloc_slab(c, raw, &ovf) : NULL;
    c->row =
        need_raw ? load_alloc_slab(c, load_mul((size_t)c->rdims[0], c->msize, &ovf), &ovf) : NULL;
    int bad = (need_raw && (!c->raw || !c->row)) || ovf;
    if (!bad && c->mode == LOAD_TENT) {
        bad = load_alloc_tent(c, &ovf);
    }
    return bad ? load_fail_slab_memory(c, err) : 0;
}

/* ---- preparation of the group exchange (load.h): every member derives the
 * same plan from the layout alone ---- */

static int load_group_needs(const load_ctx *c, const ivr_member *m, int z);

/* Source plane z (absolute) is read by the member whose share holds it:
 * round r covers M P planes of the group's box, member p the p-th P. */
static int load_group_share(const load_ctx *c, int round, int member, int *z0) {
    const load_group *g = &c->g;
    int first = (round * g->members + member) * g->per_round;
    int left = c->rdims[2] - first;
    *z0 = first;
    return left <= 0 ? 0 : left < g->per_round ? left : g->per_round;
}

/* Planes of member p's share in round r that member m needs. */
static int load_group_count(const load_ctx *c, int round, int p, const ivr_member *m) {
    int z0, n = load_group_share(c, round, p, &z0), k = 0;
    for (int z = z0; z < z0 + n; z++) {
        k += load_group_needs(c, m, c->rbox.lo[2] + z);
    }
    return k;
}

/* Tent: every plane of the member's source box feeds a held plane; no
 * filter: the lattice planes only. */
static int load_group_needs(const load_ctx *c, const ivr_member *m, int z) {
    if (c->mode == LOAD_TENT) {
        return z >= m->source.lo[2] && z < m->source.hi[2];
    }
    int d = z - m->first_voxel[2];
    return d >= 0 && d % m->stride[2] == 0 && d / m->stride[2] < m->held_dims[2];
}

/* The group's members from the layout, the rank's own among them as the
 * caller passed it, and the group's read box: the union of their boxes. */
static int load_group_members(load_ctx *c, const ivr_layout *lay, int rank, ivr_err *err) {
    load_group *g = &c->g;
    g->members = lay->members;
    g->group = layout_group_of(lay, rank);
    g->me = layout_local_of(lay, rank);
    int ovf = 0;
    g->mem = load_alloc_slab(c, load_mul((size_t)g->members, sizeof *g->mem, &ovf), &ovf);
    if (!g->mem) {
        return load_fail_slab_memory(c, err);
    }
    for (int l = 0; l < g->members; l++) {
        layout_member(lay, g->group, l, &g->mem[l]);
        ivr_box3i b = load_member_box(&g->mem[l], c->mode);
        for (int a = 0; a < 3; a++) {
            c->rbox.lo[a] = l == 0 || b.lo[a] < c->rbox.lo[a] ? b.lo[a] : c->rbox.lo[a];
            c->rbox.hi[a] = l == 0 || b.hi[a] > c->rbox.hi[a] ? b.hi[a] : c->rbox.hi[a];
        }
    }
    const ivr_member *mine = &g->mem[g->me], *m = c->member;
    if (memcmp(mine->first_voxel, m->first_voxel, sizeof m->first_voxel) ||
        memcmp(mine->held_dims, m->held_dims, sizeof m->held_dims) ||
        memcmp(mine->stride, m->stride, sizeof m->stride)) {
        return load_fail_here(c, err, "internal error: the member is not rank's of the layout");
    }
    return 0;
}

/* Members with the same offset along x (or y) hold the same points along it:
 * one line per offset, with its taps relative to the group's read box. */
static int load_group_lines(load_ctx *c, int *ovf) {
    load_group *g = &c->g;
    for (int a = 0; a < 2; a++) {
        g->lattices[a] = c->stride[a];
        g->line[a] =
            load_alloc_slab(c, load_mul((size_t)c->stride[a], sizeof(load_line), ovf), ovf);
        if (!g->line[a]) {
            return -1;
        }
        memset(g->line[a], 0, (size_t)c->stride[a] * sizeof(load_line));
        for (int l = 0; l < g->members; l++) {
            const ivr_member *m = &g->mem[l];
            load_line *ln = &g->line[a][m->offset[a]];
            if (ln->held > 0) {
                continue;
            }
            ln->held = m->held_dims[a];
            ln->first = m->first_voxel[a] - c->rbox.lo[a];
            if (c->mode == LOAD_TENT) {
                ln->taps = load_alloc_slab(c, (size_t)ln->held * sizeof(load_taps), ovf);
                if (!ln->taps) {
                    return -1;
                }
                load_axis_taps(m, a, c->info->dims[a], c->rbox.lo[a], ln->taps);
            }
        }
    }
    return 0;
}

/* Bytes of one plane of member m's (x, y) lattice: float after the Y pass,
 * the memory type when subsampling. */
static size_t load_group_plane_bytes(const load_ctx *c, const ivr_member *m, int *ovf) {
    size_t v = c->mode == LOAD_TENT ? sizeof(float) : c->msize;
    return load_mul(load_mul((size_t)m->held_dims[0], (size_t)m->held_dims[1], ovf), v, ovf);
}

/* Per plane a member reads each round: the bytes it sends (every member's
 * lattice at most) and receives (M planes of its own lattice). */
static void load_group_plane_sizes(load_ctx *c, size_t *send, size_t *recv, int *ovf) {
    load_group *g = &c->g;
    *send = 0;
    for (int l = 0; l < g->members; l++) {
        g->plane_bytes[l] = load_group_plane_bytes(c, &g->mem[l], ovf);
        *send = load_add(*send, g->plane_bytes[l], ovf);
    }
    *recv = load_mul((size_t)g->members, g->plane_bytes[g->me], ovf);
}

/* P planes per member and round within the slab cap (load_slab_cap), at
 * least one, no more than the share of the group's box; every count of the
 * exchange must fit an int. */
static int load_group_choose(load_ctx *c, size_t budget, int *ovf) {
    load_group *g = &c->g;
    size_t send, recv;
    load_group_plane_sizes(c, &send, &recv, ovf);
    size_t per_plane = load_add(load_add(c->plane_raw, send, ovf), recv, ovf);
    size_t share = ((size_t)c->rdims[2] + (size_t)g->members - 1) / (size_t)g->members;
    size_t planes = *ovf ? 1 : load_slab_cap(c, budget) / per_plane;
    planes = planes < 1 ? 1 : planes > share ? share : planes;
    g->send_cap = load_mul(planes, send, ovf);
    g->recv_cap = load_mul(planes, recv, ovf);
    size_t rows = load_mul(planes, (size_t)c->rdims[1], ovf);
    if (*ovf || g->send_cap > INT_MAX || g->recv_cap > INT_MAX || rows > INT_MAX) {
        return -1;
    }
    c->slab_planes = g->per_round = (int)planes;
    return 0;
}

static int load_group_alloc(load_ctx *c, int *ovf) {
    load_group *g = &c->g;
    size_t m = (size_t)g->members, xy = (size_t)g->lattices[0] * (size_t)g->lattices[1];
    c->raw = load_alloc_slab(c, load_mul((size_t)g->per_round, c->plane_raw, ovf), ovf);
    c->row = load_alloc_slab(c, load_mul((size_t)c->rdims[0], c->msize, ovf), ovf);
    c->frow = load_alloc_slab(c, load_mul((size_t)c->rdims[0], sizeof(float), ovf), ovf);
    g->send = load_alloc_slab(c, g->send_cap, ovf);
    g->recv = load_alloc_slab(c, g->recv_cap, ovf);
    g->counts = load_alloc_slab(c, load_mul(5 * m, sizeof(int), ovf), ovf);
    g->made = load_alloc_slab(c, load_mul(xy, sizeof *g->made, ovf), ovf);
    g->xplane_at = load_alloc_slab(c, (size_t)g->lattices[0] * sizeof(size_t), ovf);
    int bad = !c->raw || !c->row || !c->frow || !g->send || !g->recv || !g->counts || !g->made ||
              !g->xplane_at;
    if (bad || c->mode != LOAD_TENT) {
        return bad;
    }
    size_t floats = 0;
    for (int o = 0; o < g->lattices[0]; o++) {
        g->xplane_at[o] = floats;
        floats =
            load_add(floats, load_mul((size_t)c->rdims[1], (size_t)g->line[0][o].held, ovf), ovf);
    }
    g->xplanes = load_alloc_slab(c, load_mul(floats, sizeof(float), ovf), ovf);
    return !g->xplanes;
}

/* The whole plan: members, read box, lines, sizes, buffers. */
static int load_group_prepare(load_ctx *c, const ivr_layout *lay, MPI_Comm comm, size_t budget,
                              ivr_err *err) {
    int rank, ranks, ovf = 0;
    MPI_Comm_rank(comm, &rank);
    MPI_Comm_size(comm, &ranks);
    if (ranks != lay->ranks) {
        return load_fail_here(c, err, "internal error: the communicator is not the layout's");
    }
    if (load_group_members(c, lay, rank, err) != 0 || load_sizes(c, budget, err) != 0) {
        return -1;
    }
    c->g.plane_bytes = load_alloc_slab(c, (size_t)c->g.members * sizeof(size_t), &ovf);
    if (!c->g.plane_bytes || load_group_lines(c, &ovf) != 0) {
        return load_fail_slab_memory(c, err);
    }
    if (load_group_choose(c, budget, &ovf) != 0) {
        return load_fail_here(c, err, "the group's exchange does not fit MPI's int counts");
    }
    if (load_alloc_out(c, err) != 0) {
        return -1;
    }
    if (load_group_alloc(c, &ovf) != 0 || ovf ||
        (c->mode == LOAD_TENT && load_alloc_tent(c, &ovf) != 0)) {
        return load_fail_slab_memory(c, err);
    }
    return 0;
}

/* The file view: the read box inside the whole volume (C order, z
 * slowest), after the data offset; reads go by read rows. */
static int load_make_types(load_ctx *c, ivr_err *err) {
    const int *d = c->info->dims;
    int sizes[3] = {d[2], d[1], d[0]};
    int sub[3] = {c->rdims[2], c->rdims[1], c->rdims[0]};
    int starts[3] = {c->rbox.lo[2], c->rbox.lo[1], c->rbox.lo[0]};
    int ok = MPI_Type_contiguous((int)c->fsize, MPI_BYTE, &c->elem_type) == MPI_SUCCESS &&
             MPI_Type_create_subarray(3, sizes, sub, starts, MPI_ORDER_C, c->elem_type,
                                      &c->file_type) == MPI_SUCCESS &&
             MPI_Type_commit(&c->file_type) == MPI_SUCCESS &&
             MPI_Type_contiguous((int)c->row_raw, MPI_BYTE, &c->row_type) == MPI_SUCCESS &&
             MPI_Type_commit(&c->row_type) == MPI_SUCCESS;
    return ok ? 0 : load_fail_here(c, err, "cannot build the MPI-IO file view types");
}

static void load_free_type(MPI_Datatype *t) {
    if (*t != MPI_DATATYPE_NULL) {
        MPI_Type_free(t);
    }
}

static void load_release_group(load_group *g) {
    for (int a = 0; a < 2; a++) {
        for (int o = 0; g->line[a] && o < g->lattices[a]; o++) {
            free(g->line[a][o].taps);
        }
        free(g->line[a]);
    }
    free(g->mem);
    free(g->plane_bytes);
    free(g->xplane_at);
    free(g->xplanes);
    free(g->counts);
    free(g->send);
    free(g->recv);
    free((void *)g->made);
}

static void load_release(load_ctx *c) {
    load_free_type(&c->elem_type);
    load_free_type(&c->file_type);
    load_free_type(&c->row_type);
    free(c->raw);
    free(c->row);
    free(c->frow);
    free(c->xplane);
    free(c->yrow);
    free(c->acc);
    for (int a = 0; a < 3; a++) {
        free(c->taps[a]);
    }
    load_release_group(&c->g);
}

/* ---- collective steps: every rank calls each the same number of times ---- */

static void load_open(load_ctx *c, MPI_Comm comm, ivr_err *err) {
    int rc = MPI_File_open(comm, c->info->data_path, MPI_MODE_RDONLY, MPI_INFO_NULL, &c->file);
    c->opened = rc == MPI_SUCCESS;
    if (!c->opened && !c->failed) {
        char why[MPI_MAX_ERROR_STRING];
        int len = 0;
        MPI_Error_string(rc, why, &len);
        c->failed = 1;
        ivr_fail(err, "%s: cannot open with MPI-IO: %s", c->info->data_path, why);
    }
}

/* The collective reads every rank takes: its own slabs, or with the
 * exchange enough rounds for the deepest group's box at the agreed P. */
static int load_agreed_rounds(load_ctx *c, const int all[7]) {
    if (!c->exchange) {
        return all[2];
    }
    c->g.per_round = c->slab_planes = -all[4];
    int block = c->g.members * c->g.per_round;
    c->g.rounds = (c->rdims[2] + block - 1) / block;
    return (all[3] + block - 1) / block;
}

/* One Allreduce: did any rank fail (and which), did every rank open the
 * file, the most slabs any rank reads (the rounds everyone takes), and for
 * the exchange the deepest group box and the smallest P (ranks may pass
 * different budgets); every rank must take the same path. */
static int load_agree(load_ctx *c, MPI_Comm comm, int *rounds, ivr_err *err) {
    int rank = 0;
    MPI_Comm_rank(comm, &rank);
    int ex = c->exchange;
    int mine[7] = {c->failed ? rank : -1,           !c->opened, c->rounds, ex ? c->rdims[2] : 0,
                   ex ? -c->g.per_round : -INT_MAX, ex,         !ex},
        all[7];
    MPI_Allreduce(mine, all, 7, MPI_INT, MPI_MAX, comm);
    if (all[0] < 0 && all[5] && all[6]) {
        load_fail_here(c, err, "internal error: ranks disagree on the group exchange");
        all[0] = rank; /* the same verdict on every rank: all fail here */
        err->echo = rank != 0;
    }
    if (all[1] == 0) {
        /* Opened everywhere: the collective close is safe. Were the open
         * to fail on some ranks only (an MPI library normally fails it on
         * all), the others' handles are left open rather than risking a
         * close that would wait for ranks that never call it. */
        if (all[0] >= 0) {
            MPI_File_close(&c->file);
            c->opened = 0;
        }
    }
    if (all[0] >= 0 && !c->failed) {
        c->failed = 1;
        ivr_fail(err, "%s: not loaded: rank %d failed", c->info->data_path, all[0]);
        err->echo = 1;
        return -1;
    }
    if (all[0] >= 0) {
        return -1;
    }
    *rounds = load_agreed_rounds(c, all);
    return 0;
}

/* Both calls on every rank, whatever happens: set_view is collective and
 * get_size may be inside some implementations. */
static void load_set_view(load_ctx *c, ivr_err *err) {
    int rc = MPI_File_set_view(c->file, (MPI_Offset)c->info->data_offset, MPI_BYTE, c->file_type,
                               "native", MPI_INFO_NULL);
    int rs = MPI_File_get_size(c->file, &c->file_size);
    if (rc != MPI_SUCCESS && !c->failed) {
        load_fail_here(c, err, "cannot set the MPI-IO file view");
    } else if (rs != MPI_SUCCESS && !c->failed) {
        load_fail_here(c, err, "cannot get the file's size");
    }
}

/* ---- per-plane work ---- */

/* One raw read row as float in c->frow. */
static void load_row_float(load_ctx *c, const unsigned char *raw) {
    size_t n = (size_t)c->rdims[0];
    if (c->mtype == IVR_F32) {
        voxels_to_memory(c->info->type, raw, c->frow, n, c->swap);
        return;
    }
    voxels_to_memory(c->info->type, raw, c->row, n, c->swap);
    if (c->mtype == IVR_U8) {
        for (size_t i = 0; i < n; i++) {
            c->frow[i] = (float)c->row[i];
        }
    } else {
        for (size_t i = 0; i < n; i++) {
            uint16_t v;
            memcpy(&v, c->row + 2 * i, sizeof v);
            c->frow[i] = (float)v;
        }
    }
}

/* One tent pass at one held point: v[q * step] over the taps, ascending.
 * The product is its own statement so no compiler fuses it into an FMA. */
static float load_tent(const float *v, size_t step, const load_taps *t, int s) {
    float acc = 0.0f;
    for (int k = 0; k < t->count; k++) {
        int q = t->first + k;
        float w = (float)(s - abs(q - t->centre));
        float prod = w * v[(size_t)q * step];
        acc += prod;
    }
    return acc / t->wsum;
}

/* x pass over every read row of the plane into c->xplane (rows x held x). */
static void load_tent_x(load_ctx *c, const unsigned char *plane) {
    int hx = c->hdims[0];
    for (int y = 0; y < c->rdims[1]; y++) {
        load_row_float(c, plane + (size_t)y * c->row_raw);
        float *dst = c->xplane + (size_t)y * hx;
        for (int i = 0; i < hx; i++) {
            dst[i] = load_tent(c->frow, 1, &c->taps[0][i], c->stride[0]);
        }
    }
}

static void load_store(load_ctx *c, const float *v, size_t n, unsigned char *dst) {
    if (c->mtype == IVR_U8) {
        for (size_t i = 0; i < n; i++) {
            dst[i] = (uint8_t)fminf(fmaxf(roundf(v[i]), 0.0f), 255.0f);
        }
    } else if (c->mtype == IVR_U16) {
        for (size_t i = 0; i < n; i++) {
            uint16_t u = (uint16_t)fminf(fmaxf(roundf(v[i]), 0.0f), 65535.0f);
            memcpy(dst + 2 * i, &u, sizeof u);
        }
    } else {
        memcpy(dst, v, n * sizeof *v);
    }
}

/* Accumulator of held plane k: slot k & 1, or the only slot with stride 1
 * along z (one held plane per source plane). */
static float *load_slot(load_ctx *c, int k) {
    return c->acc + (size_t)(c->stride[2] > 1 ? k & 1 : 0) * c->held_plane;
}

/* Held plane k has seen all its source planes: divide, store, clear. */
static void load_finish_plane(load_ctx *c, int k, float *slot) {
    float wsum = c->taps[2][k].wsum;
    for (size_t i = 0; i < c->held_plane; i++) {
        slot[i] /= wsum;
    }
    load_store(c, slot, c->held_plane, c->out + (size_t)k * c->held_plane * c->msize);
    memset(slot, 0, c->held_plane * sizeof *slot);
    c->planes_done++;
}

/* The z pass of one source plane q (relative to the own source box), whose
 * Y-filtered rows come in order j = 0 .. held y - 1. */
typedef struct {
    int q, nk;
    int ks[2], ws[2];
} load_zstep;

/* Source plane q feeds held planes k with |q - centre_k| < stride: at most
 * two, floor((q - centre_0) / s) and the next. Ascending q keeps each held
 * point's z sum in ascending order. Two accumulator slots (k & 1) suffice:
 * k and k + 2 never share a source plane. */
static load_zstep load_z_begin(load_ctx *c, int q) {
    int s = c->stride[2], hz = c->hdims[2];
    load_zstep st = {q, 0, {0, 0}, {0, 0}};
    int k0 = load_floor_div(q - c->taps[2][0].centre, s);
    for (int k = k0; k <= k0 + 1; k++) {
        if (k >= 0 && k < hz && abs(q - c->taps[2][k].centre) < s) {
            st.ks[st.nk] = k;
            st.ws[st.nk++] = s - abs(q - c->taps[2][k].centre);
        }
    }
    return st;
}

static void load_z_row(load_ctx *c, const load_zstep *st, int j, const float *yrow) {
    int hx = c->hdims[0];
    for (int n = 0; n < st->nk; n++) {
        float w = (float)st->ws[n];
        float *acc = load_slot(c, st->ks[n]) + (size_t)j * hx;
        for (int i = 0; i < hx; i++) {
            float prod = w * yrow[i];
            acc[i] += prod;
        }
    }
}

static void load_z_end(load_ctx *c, const load_zstep *st) {
    for (int n = 0; n < st->nk; n++) {
        const load_taps *t = &c->taps[2][st->ks[n]];
        if (st->q == t->first + t->count - 1) {
            load_finish_plane(c, st->ks[n], load_slot(c, st->ks[n]));
        }
    }
}

/* All three passes on one source plane q of the own source box. */
static void load_tent_plane(load_ctx *c, int q, const unsigned char *plane) {
    int hx = c->hdims[0], hy = c->hdims[1];
    load_zstep st = load_z_begin(c, q);
    load_tent_x(c, plane);
    for (int j = 0; j < hy; j++) {
        for (int i = 0; i < hx; i++) {
            c->yrow[i] = load_tent(c->xplane + i, (size_t)hx, &c->taps[1][j], c->stride[1]);
        }
        load_z_row(c, &st, j, c->yrow);
    }
    load_z_end(c, &st);
}

/* No filter: source plane q is held plane q / s when on the lattice. */
static void load_pick_plane(load_ctx *c, int q, const unsigned char *plane) {
    int sx = c->stride[0], hx = c->hdims[0];
    if (q % c->stride[2] != 0) {
        return;
    }
    unsigned char *dst = c->out + (size_t)(q / c->stride[2]) * c->held_plane * c->msize;
    for (int j = 0; j < c->hdims[1]; j++, dst += (size_t)hx * c->msize) {
        const unsigned char *raw = plane + (size_t)j * c->stride[1] * c->row_raw;
        if (sx == 1) {
            voxels_to_memory(c->info->type, raw, dst, (size_t)hx, c->swap);
            continue;
        }
        voxels_to_memory(c->info->type, raw, c->row, (size_t)c->rdims[0], c->swap);
        for (int i = 0; i < hx; i++) {
            memcpy(dst + (size_t)i * c->msize, c->row + (size_t)i * sx * c->msize, c->msize);
        }
    }
    c->planes_done++;
}

/* Source planes z0 .. z0 + nz - 1 have arrived in buf. */
static void load_process_slab(load_ctx *c, int z0, int nz, unsigned char *buf) {
    if (c->mode == LOAD_DIRECT) {
        voxels_to_memory(c->info->type, buf, buf, (size_t)nz * c->held_plane, c->swap);
        c->planes_done += nz;
        return;
    }
    for (int z = 0; z < nz; z++) {
        const unsigned char *plane = buf + (size_t)z * c->plane_raw;
        if (c->mode == LOAD_TENT) {
            load_tent_plane(c, z0 + z, plane);
        } else {
            load_pick_plane(c, z0 + z, plane);
        }
    }
}

/* ---- the group exchange's per-plane work ---- */

/* The X pass of one read plane on every x lattice of the group, each read
 * row converted once. */
static void load_group_x(load_ctx *c, const unsigned char *plane) {
    load_group *g = &c->g;
    for (int y = 0; y < c->rdims[1]; y++) {
        load_row_float(c, plane + (size_t)y * c->row_raw);
        for (int o = 0; o < g->lattices[0]; o++) {
            const load_line *lx = &g->line[0][o];
            float *dst = g->xplanes + g->xplane_at[o] + (size_t)y * lx->held;
            for (int i = 0; i < lx->held; i++) {
                dst[i] = load_tent(c->frow, 1, &lx->taps[i], c->stride[0]);
            }
        }
    }
}

/* The Y pass on lattice (ox, oy), exactly as load_tent_plane does it. */
static void load_group_y(load_ctx *c, int ox, int oy, float *dst) {
    const load_line *lx = &c->g.line[0][ox], *ly = &c->g.line[1][oy];
    const float *xp = c->g.xplanes + c->g.xplane_at[ox];
    size_t hx = (size_t)lx->held;
    for (int j = 0; j < ly->held; j++, dst += hx) {
        for (size_t i = 0; i < hx; i++) {
            dst[i] = load_tent(xp + i, hx, &ly->taps[j], c->stride[1]);
        }
    }
}

/* No filter: lattice (ox, oy)'s points of the plane in the memory type. */
static void load_group_pick(load_ctx *c, const unsigned char *plane, int ox, int oy,
                            unsigned char *dst) {
    const load_line *lx = &c->g.line[0][ox], *ly = &c->g.line[1][oy];
    size_t ms = c->msize;
    for (int j = 0; j < ly->held; j++) {
        const unsigned char *raw = plane + (size_t)(ly->first + j * c->stride[1]) * c->row_raw;
        voxels_to_memory(c->info->type, raw, c->row, (size_t)c->rdims[0], c->swap);
        for (int i = 0; i < lx->held; i++, dst += ms) {
            memcpy(dst, c->row + (size_t)(lx->first + i * c->stride[0]) * ms, ms);
        }
    }
}

/* Member m's values of the plane at dst: made once per (x, y) lattice,
 * copied for the members that share it; zeros from a rank that failed, so
 * the exchange keeps its shape (the group then fails together). */
static void load_group_make(load_ctx *c, const unsigned char *plane, int m, unsigned char *dst) {
    load_group *g = &c->g;
    int ox = g->mem[m].offset[0], oy = g->mem[m].offset[1];
    const unsigned char **made = &g->made[ox + g->lattices[0] * oy];
    size_t bytes = g->plane_bytes[m];
    if (c->failed) {
        memset(dst, 0, bytes);
    } else if (*made) {
        memcpy(dst, *made, bytes);
    } else if (c->mode == LOAD_TENT) {
        load_group_y(c, ox, oy, (float *)(void *)dst);
    } else {
        load_group_pick(c, plane, ox, oy, dst);
    }
    *made = dst;
}

/* The counts and displacements of round r (bytes): what this rank's share
 * gives each member, what each member's share gives this rank. */
static void load_group_counts(load_ctx *c, int r) {
    load_group *g = &c->g;
    int m = g->members, *sc = g->counts, *sd = sc + m, *rc = sd + m, *rd = rc + m;
    int so = 0, ro = 0;
    for (int p = 0; p < m; p++) {
        sc[p] = load_group_count(c, r, g->me, &g->mem[p]) * (int)g->plane_bytes[p];
        rc[p] = load_group_count(c, r, p, &g->mem[g->me]) * (int)g->plane_bytes[g->me];
        sd[p] = so, rd[p] = ro;
        so += sc[p], ro += rc[p];
    }
}

/* Fills the send buffer from this rank's share of round r (in c->raw). */
static void load_group_pack(load_ctx *c, int r) {
    load_group *g = &c->g;
    int z0, nz = load_group_share(c, r, g->me, &z0);
    size_t xy = (size_t)g->lattices[0] * (size_t)g->lattices[1];
    int *cursor = g->counts + 4 * g->members;
    memcpy(cursor, g->counts + g->members, (size_t)g->members * sizeof *cursor);
    for (int z = 0; z < nz; z++) {
        const unsigned char *plane = c->raw + (size_t)z * c->plane_raw;
        memset((void *)g->made, 0, xy * sizeof *g->made);
        if (c->mode == LOAD_TENT && !c->failed) {
            load_group_x(c, plane);
        }
        for (int m = 0; m < g->members; m++) {
            if (load_group_needs(c, &g->mem[m], c->rbox.lo[2] + z0 + z)) {
                load_group_make(c, plane, m, g->send + cursor[m]);
                cursor[m] += (int)g->plane_bytes[m];
            }
        }
    }
}

/* Plane z (absolute) of the own lattice has arrived: the z pass (tent) or
 * its place in the result (no filter). */
static void load_group_take(load_ctx *c, int z, const unsigned char *vals) {
    if (c->mode == LOAD_TENT) {
        const float *y = (const float *)(const void *)vals;
        load_zstep st = load_z_begin(c, z - c->rbox.lo[2]);
        for (int j = 0; j < c->hdims[1]; j++) {
            load_z_row(c, &st, j, y + (size_t)j * c->hdims[0]);
        }
        load_z_end(c, &st);
        return;
    }
    int k = (z - c->member->first_voxel[2]) / c->stride[2];
    memcpy(c->out + (size_t)k * c->held_plane * c->msize, vals, c->held_plane * c->msize);
    c->planes_done++;
}

/* The received planes come by sender, the senders' shares in ascending z:
 * the z pass sees its planes in ascending order, as load_tent_plane does. */
static void load_group_unpack(load_ctx *c, int r) {
    load_group *g = &c->g;
    const unsigned char *in = g->recv;
    for (int p = 0; p < g->members; p++) {
        int z0, nz = load_group_share(c, r, p, &z0);
        for (int z = c->rbox.lo[2] + z0; z < c->rbox.lo[2] + z0 + nz; z++) {
            if (load_group_needs(c, c->member, z)) {
                load_group_take(c, z, in);
                in += g->plane_bytes[g->me];
            }
        }
    }
}

/* One round's exchange inside the group (collective over the group). */
static void load_group_exchange(load_ctx *c, int r) {
    load_group *g = &c->g;
    int m = g->members;
    double t0 = MPI_Wtime();
    load_group_counts(c, r);
    load_group_pack(c, r);
    double t1 = MPI_Wtime();
    c->st.filter_seconds += t1 - t0;
    int *sc = g->counts, *sd = sc + m, *rc = sd + m, *rd = rc + m;
    MPI_Alltoallv(g->send, sc, sd, MPI_BYTE, g->recv, rc, rd, MPI_BYTE, g->comm);
    double t2 = MPI_Wtime();
    c->st.exchange_seconds += t2 - t1;
    for (int p = 0; p < m; p++) {
        c->st.bytes_sent += p == g->me ? 0 : (size_t)sc[p];
    }
    if (!c->failed) {
        load_group_unpack(c, r);
    }
    c->st.filter_seconds += MPI_Wtime() - t2;
}

/* ---- reads ---- */

/* Bytes from the start of the file to the end of read planes up to z
 * (relative): the last voxel they need is the box's corner in plane z. */
static long long load_end_byte(const load_ctx *c, int z) {
    const int *d = c->info->dims;
    long long idx =
        ((long long)(c->rbox.lo[2] + z) * d[1] + (c->rbox.hi[1] - 1)) * d[0] + (c->rbox.hi[0] - 1);
    return c->info->data_offset + (idx + 1) * (long long)c->fsize;
}

/* OMPIO reports a collective read past the end of the file as complete, so
 * the file's size decides before reading; the status check catches the
 * rest (ROMIO reports short reads). */
static int load_check_end(load_ctx *c, int z0, int nz, ivr_err *err) {
    long long need = load_end_byte(c, z0 + nz - 1);
    if (c->file_size >= need) {
        return nz;
    }
    c->failed = 1;
    ivr_fail(err,
             "%s: truncated: source planes z %d..%d need %lld bytes but the file has %lld "
             "(shorter than its header says)",
             c->info->data_path, c->rbox.lo[2] + z0, c->rbox.lo[2] + z0 + nz - 1, need,
             c->file_size);
    return 0;
}

static int load_check_read(load_ctx *c, int rc, MPI_Status *status, size_t want, ivr_err *err) {
    MPI_Count got = 0;
    if (rc != MPI_SUCCESS) {
        char why[MPI_MAX_ERROR_STRING];
        int len = 0;
        MPI_Error_string(rc, why, &len);
        c->failed = 1;
        return ivr_fail(err, "%s: read failed: %s", c->info->data_path, why);
    }
    MPI_Get_elements_x(status, c->row_type, &got);
    c->st.bytes_read += got > 0 ? (size_t)got : 0;
    if ((size_t)got != want) {
        c->failed = 1;
        return ivr_fail(err, "%s: truncated: read %lld of %zu bytes (shorter than its header says)",
                        c->info->data_path, (long long)got, want);
    }
    return 0;
}

/* Read planes z0 .. z0 + nz - 1 (relative) into buf, collectively; nz may
 * be 0. Returns 1 if they arrived. */
static int load_read_planes(load_ctx *c, int z0, int nz, unsigned char *buf, ivr_err *err) {
    nz = nz > 0 && !c->failed ? load_check_end(c, z0, nz, err) : 0;
    int rows = nz * c->rdims[1];
    MPI_Offset at = (MPI_Offset)z0 * (MPI_Offset)c->plane_raw;
    MPI_Status status;
    double t0 = MPI_Wtime();
    int rc = MPI_File_read_at_all(c->file, nz > 0 ? at : 0, buf, rows, c->row_type, &status);
    c->st.read_seconds += MPI_Wtime() - t0;
    if (nz == 0 || load_check_read(c, rc, &status, (size_t)rows * c->row_raw, err) != 0) {
        return 0;
    }
    c->st.slabs++;
    c->st.planes_read += nz;
    return 1;
}

/* Round r of the collective reads: this rank's slab r, or nothing once it
 * has read all its planes or failed. */
static void load_round(load_ctx *c, int r, ivr_err *err) {
    int z0 = r * c->slab_planes;
    int nz = z0 >= c->rdims[2] ? 0 : c->rdims[2] - z0;
    nz = nz > c->slab_planes ? c->slab_planes : nz;
    unsigned char *buf = c->mode != LOAD_DIRECT ? c->raw
                         : nz > 0               ? c->out + (size_t)z0 * c->plane_raw
                                                : c->out;
    if (!load_read_planes(c, z0, nz, buf, err)) {
        return;
    }
    double t1 = MPI_Wtime();
    load_process_slab(c, z0, nz, buf);
    c->st.filter_seconds += MPI_Wtime() - t1;
}

/* Round r with the exchange: this rank's share of the group's block, then
 * the group's exchange while the group has rounds left. */
static void load_group_round(load_ctx *c, int r, ivr_err *err) {
    int z0, nz = r < c->g.rounds ? load_group_share(c, r, c->g.me, &z0) : 0;
    load_read_planes(c, nz > 0 ? z0 : 0, nz, c->raw, err);
    if (r < c->g.rounds) {
        load_group_exchange(c, r);
    }
}

/* After the last round: a member that failed spoilt its planes for the
 * others, so the whole group fails (one Allreduce over the group). */
static void load_group_verdict(load_ctx *c, MPI_Comm comm, ivr_err *err) {
    int rank, mine, worst;
    MPI_Comm_rank(comm, &rank);
    mine = c->failed ? rank : -1;
    MPI_Allreduce(&mine, &worst, 1, MPI_INT, MPI_MAX, c->g.comm);
    if (worst >= 0 && !c->failed) {
        c->failed = 1;
        ivr_fail(err, "%s: not loaded: rank %d of the group failed", c->info->data_path, worst);
        err->echo = 1;
    }
}

static void load_init_ctx(load_ctx *c, const ivr_volume_info *info, const ivr_member *member) {
    memset(c, 0, sizeof *c);
    c->info = info;
    c->member = member;
    c->mtype = voxel_memory_type(info->type);
    c->fsize = voxel_type_size(info->type);
    c->msize = voxel_type_size(c->mtype);
    c->swap = volume_needs_swap(info);
    c->elem_type = c->file_type = c->row_type = MPI_DATATYPE_NULL;
    c->file = MPI_FILE_NULL;
    c->g.comm = MPI_COMM_NULL;
}

/* Member lattices in groups of more than one: the group reads its box once
 * (load.h); otherwise each member reads its own source box. */
static void load_prepare(load_ctx *c, MPI_Comm comm, const ivr_layout *lay, int tent_filter,
                         size_t budget, int allow_exchange, ivr_err *err) {
    int rank;
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    if (load_check_inputs(c, lay, err) != 0 || inject_failure("load", rank, err) != 0) {
        c->failed = 1;
        return;
    }
    load_choose_mode(c, tent_filter);
    c->exchange =
        allow_exchange && lay->volume_interleave && lay->members > 1 && c->mode != LOAD_DIRECT;
    int ok = c->exchange ? load_group_prepare(c, lay, comm, budget, err) == 0
                         : load_sizes(c, budget, err) == 0 && load_alloc(c, err) == 0;
    if (ok) {
        load_make_types(c, err);
    }
}

static void load_fill_stats(load_ctx *c, const ivr_member *member, load_stats *stats) {
    c->st.held_bytes = c->held_bytes;
    c->st.slab_bytes = c->slab_bytes;
    c->st.peak_bytes = c->held_bytes + c->slab_bytes;
    c->st.voxels_held = c->failed ? 0 : member->held_voxels;
    c->st.slab_planes = c->slab_planes;
    c->st.exchange = c->exchange;
    if (stats) {
        *stats = c->st;
    }
}

void load_before_mpi_init(void) {
#ifdef OPEN_MPI
    setenv("OMPI_MCA_fbtl_posix_read_datasieving", "0", 0);
#endif
}

/* The rounds of reads (and exchanges), then the collective close. */
static void load_stream(load_ctx *c, MPI_Comm comm, int rounds, ivr_err *err) {
    double t0 = MPI_Wtime();
    load_set_view(c, err);
    c->st.read_seconds += MPI_Wtime() - t0;
    if (c->exchange) {
        MPI_Comm_split(comm, c->g.group, c->g.me, &c->g.comm);
    }
    for (int r = 0; r < rounds; r++) {
        if (c->exchange) {
            load_group_round(c, r, err);
        } else {
            load_round(c, r, err);
        }
    }
    t0 = MPI_Wtime();
    MPI_File_close(&c->file);
    c->st.read_seconds += MPI_Wtime() - t0;
    if (c->exchange) {
        load_group_verdict(c, comm, err);
        MPI_Comm_free(&c->g.comm);
    }
    if (!c->failed && c->planes_done != c->hdims[2]) {
        load_fail_here(c, err, "internal error: not every held plane was filled");
    }
}

static int load_run(MPI_Comm comm, const ivr_volume_info *info, const ivr_layout *lay,
                    const ivr_member *member, int tent_filter, size_t slab_budget,
                    int allow_exchange, void **voxels_out, load_stats *stats, ivr_err *err) {
    load_ctx c;
    load_init_ctx(&c, info, member);
    *voxels_out = NULL;
    load_prepare(&c, comm, lay, tent_filter, slab_budget, allow_exchange, err);
    double t0 = MPI_Wtime();
    load_open(&c, comm, err);
    c.st.read_seconds += MPI_Wtime() - t0;
    int rounds = 0;
    if (load_agree(&c, comm, &rounds, err) == 0) {
        load_stream(&c, comm, rounds, err);
    }
    load_release(&c);
    load_fill_stats(&c, member, stats);
    if (c.failed) {
        free(c.out);
        return -1;
    }
    *voxels_out = c.out;
    return 0;
}

int load_member_slab(MPI_Comm comm, const ivr_volume_info *info, const ivr_layout *lay,
                     const ivr_member *member, int tent_filter, size_t slab_budget,
                     void **voxels_out, load_stats *stats, ivr_err *err) {
    return load_run(comm, info, lay, member, tent_filter, slab_budget, 1, voxels_out, stats, err);
}

int load_member_own(MPI_Comm comm, const ivr_volume_info *info, const ivr_layout *lay,
                    const ivr_member *member, int tent_filter, size_t slab_budget,
                    void **voxels_out, load_stats *stats, ivr_err *err) {
    return load_run(comm, info, lay, member, tent_filter, slab_budget, 0, voxels_out, stats, err);
}

int load_member(MPI_Comm comm, const ivr_volume_info *info, const ivr_layout *lay,
                const ivr_member *member, int tent_filter, void **voxels_out, load_stats *stats,
                ivr_err *err) {
    return load_member_slab(comm, info, lay, member, tent_filter, LOAD_SLAB_BYTES, voxels_out,
                            stats, err);
}
