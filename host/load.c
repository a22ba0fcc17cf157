/* The load stage: MPI-IO reads in z-slabs, member-lattice filter (tent or
 * opacity, as channels over the tent's taps) and subsampling plane
 * by plane; with member lattices, the group reads its box once, each member
 * filters a band of rows for every member and sends the held rows (see load.h
 * for the contract and the design). */
#include "load.h"

#include <limits.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "clock.h"
#include "filter.h"
#include "geometry.h"
#include "hugepage.h"
#include "inject.h"

/* The row loops of the filter passes, also built for AVX2 where GCC can
 * pick at run time (8 floats a vector instead of SSE2's 4; no FMA, so the
 * same float operations). */
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) &&                             \
    !defined(__SANITIZE_ADDRESS__)
#define LOAD_WIDE __attribute__((target_clones("avx2", "default")))
#else
#define LOAD_WIDE
#endif

typedef enum {
    LOAD_DIRECT, /* stride 1, same voxel size in file and memory: read into the result */
    LOAD_PICK,   /* no filter: keep every s-th source voxel */
    LOAD_TENT    /* a window filter (tent, opacity), then keep the lattice points */
} load_mode;

/* What a filter channel combines over a lattice point's window along each
 * axis: the tent's weighted sum, the extremes, or the centre voxel. */
typedef enum { LOAD_SUM, LOAD_MIN, LOAD_MAX, LOAD_CENTRE } load_op;

/* One channel: its operation, over the voxel values or (sigma) their
 * extinction (filter.h), and for a sum its kernel: the filter's value
 * kernel (LOAD_VALUE: the tent, or lsq's) or the tent (LOAD_TENT_KERNEL).
 * The extremes run over the tent's footprint. The tent and lsq are one sum
 * channel; the opacity filter needs the tent of the extinction, the extremes
 * and the own value. */
enum { LOAD_VALUE = 0, LOAD_TENT_KERNEL = 1 };
typedef struct {
    load_op op;
    int sigma, kernel;
} load_channel;

#define LOAD_MAX_CHANNELS 4
static const load_channel load_sum_channels[1] = {{LOAD_SUM, 0, LOAD_VALUE}};
static const load_channel load_opacity_channels[LOAD_MAX_CHANNELS] = {
    {LOAD_SUM, 1, LOAD_TENT_KERNEL}, {LOAD_MIN, 0, 0}, {LOAD_MAX, 0, 0}, {LOAD_SUM, 0, LOAD_VALUE}};
static const load_channel load_lsq_channels[3] = {
    {LOAD_SUM, 0, LOAD_VALUE}, {LOAD_MIN, 0, 0}, {LOAD_MAX, 0, 0}};

/* A sum kernel along one axis: the weight at distance d = 0 .. reach from
 * the lattice point (none beyond); which: its weight sum in load_taps. */
typedef struct {
    const float *w;
    int reach, which;
} load_kernel;

/* The source voxels of one held point along one axis, as indices relative to
 * the read box: first .. first + count - 1, the point itself at centre. */
typedef struct {
    int first, count, centre;
    float wsum[2]; /* per kernel, the sum of its weights over the taps (the tent's: */
                   /* stride - |d|, exact small integers) */
} load_taps;

/* One member lattice along x or y (members with the same offset share it):
 * its held points, the first one relative to the read box, and their taps. */
typedef struct {
    int held, first;
    load_taps *taps; /* LOAD_TENT only */
} load_line;

/* The z pass of one member lattice: its held planes' z taps (relative to the
 * read box) and accumulators for two held planes, each one plane per channel. */
typedef struct {
    load_taps *taps;
    int held, stride, hx;
    size_t plane; /* held points per held plane */
    float *acc;
    const load_channel *chan;
    int channels;
    int reach, slots;        /* the farthest tap; accumulator slots (1, 2 or 4) */
    const load_kernel *kern; /* the z kernels, [LOAD_VALUE] and [LOAD_TENT_KERNEL] */
} load_zpass;

/* The group exchange (load.h): this rank's group, what each member reads
 * and finishes, the distinct x and y lattices and the per-round buffers. */
typedef struct {
    MPI_Comm comm; /* the group, ranked by local ID; MPI_COMM_NULL until split */
    int group, members, me;
    ivr_member *mem;    /* every member of the group, from the layout */
    int lattices[2];    /* distinct lattices along x, y: the strides */
    load_line *line[2]; /* per axis, per offset; y lines relative to this rank's band */
    int *by_xy;         /* members ordered by (x, y) lattice: by_xy_at[xy] .. [xy + 1] - 1 */
    int *by_xy_at;
    load_zpass *zp;      /* per member: the z pass of its lattice over this rank's band */
    int *bound;          /* M + 1: member p finishes the held rows centred in rows */
                         /* bound[p] .. bound[p + 1] - 1 of the group's box */
    int *rows;           /* 2 M L: member p finishes held rows rows[2 (p L + oy)] .. */
                         /* [+ 1] - 1 of y line oy (L = lattices[1]) */
    int *range;          /* 2 M: member p reads the rows range[2p] .. range[2p + 1] - 1 */
    int depth;           /* the group box's planes: every member reads them all */
    size_t *xplane_at;   /* per x offset: its floats' start in xplanes (channel-major) */
    float *xplanes;      /* filter: the X pass of one plane of the band on every x lattice */
    float *yplane;       /* filter: the Y pass of one plane of the band on one (x, y) lattice */
    size_t yfloats;      /* floats of one channel of yplane */
    size_t *plane_bytes; /* per member: its held rows of one held plane that this rank */
                         /* finishes, in the memory type */
    size_t send_cap;
    int per_round;              /* P: planes every member reads per round */
    int rounds;                 /* the group's rounds: ceil(depth / P) */
    int *counts;                /* 5 M ints: send counts and displacements, receive counts and */
                                /* displacements (bytes), pack cursors */
    unsigned char *send, *recv; /* recv: the round's held rows from every member, */
    size_t recv_cap;            /* contiguous per sender, before they go to their place */
} load_group;

/* One rank's load: what it reads, what it keeps, its buffers and handles. */
typedef struct {
    const ivr_volume_info *info;
    const ivr_member *member;
    load_mode mode;
    const filter_spec *filter;
    const load_channel *chan; /* LOAD_TENT: the filter's channels */
    int channels;
    int reach[3];           /* per axis the farthest tap of any kernel */
    load_kernel kern[3][2]; /* per axis [LOAD_VALUE], [LOAD_TENT_KERNEL] */
    float *kw;              /* the kernels' weights */
    int exchange;           /* 1: the group reads its box once and exchanges (load.h) */
    ivr_voxel_type mtype;
    size_t fsize, msize; /* bytes per voxel in the file, in memory */
    int swap;
    int stride[3];
    ivr_box3i rbox;                 /* voxels read: the member's source box, or its group's */
    int rdims[3], hdims[3];         /* read box and held lattice sizes */
    size_t row_raw, plane_raw;      /* raw bytes of one read row, one read plane */
    size_t held_plane;              /* held voxels per held z-plane */
    int slab_planes, rounds;        /* source planes per slab, slabs of this rank */
    size_t rows_done;               /* held rows finished (hdims[1] per held plane) */
    load_taps *taps[3];             /* LOAD_TENT: per held point per axis */
    load_zpass zp;                  /* LOAD_TENT without the exchange: the own z pass */
    unsigned char *out, *raw, *row; /* result, raw slab, one read row in memory type */
    float *frow, *srow, *xplane, *yrow, *acc; /* srow: extinction of frow (opacity) */
    size_t held_bytes, slab_bytes;
    int sizing; /* 1: load_model: size every buffer, allocate only the plan's arrays */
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
static ivr_box3i load_member_box(const ivr_member *m, load_mode mode, const int reach[3],
                                 const int dims[3]) {
    ivr_box3i b = m->source;
    for (int a = 0; a < 3; a++) {
        int r = mode == LOAD_TENT ? reach[a] : 0;
        int last = m->first_voxel[a] + m->stride[a] * (m->held_dims[a] - 1);
        b.lo[a] = m->first_voxel[a] - r < 0 ? 0 : m->first_voxel[a] - r;
        b.hi[a] = (last + r > dims[a] - 1 ? dims[a] - 1 : last + r) + 1;
    }
    return b;
}

/* lsq's kernel along an axis of stride s (filter.h): c0 tent(d) + c1
 * (tent(d - s) + tent(d + s)), tent(d) = max(s - |d|, 0), for d = 0 ..
 * 2 s - 1, c0 and c1 the centre and next taps of the inverse Gram matrix
 * of linear interpolation at spacing s, normalised to sum 1. */
static void load_lsq_weights(int s, float *w) {
    double g0 = 0, g1 = 0;
    for (int d = -(s - 1); d <= s - 1; d++) {
        g0 += (1.0 - abs(d) / (double)s) * (1.0 - abs(d) / (double)s);
    }
    for (int d = 1; d < s; d++) {
        g1 += (1.0 - d / (double)s) * (d / (double)s);
    }
    double r = (-g0 + sqrt(g0 * g0 - 4 * g1 * g1)) / (2 * g1);
    double c0 = 1 / (1 + 2 * r), c1 = r / (1 + 2 * r);
    for (int d = 0; d <= 2 * s - 1; d++) {
        double t0 = s - d > 0 ? s - d : 0, t1 = s - abs(d - s) > 0 ? s - abs(d - s) : 0;
        w[d] = (float)(c0 * t0 + c1 * t1);
    }
}

/* The kernels of every axis: the tent (weights s - d, d < s) and the value
 * kernel (the tent, or lsq's reaching 2 s - 1); stride 1 is the identity. */
static int load_make_kernels(load_ctx *c) {
    size_t floats = 0;
    for (int a = 0; a < 3; a++) {
        floats += 3 * (size_t)c->stride[a];
    }
    c->kw = malloc(floats * sizeof *c->kw);
    c->slab_bytes += floats * sizeof *c->kw;
    if (!c->kw) {
        return -1;
    }
    float *w = c->kw;
    int lsq = c->filter->kind == FILTER_LSQ || c->filter->kind == FILTER_OPACITY;
    for (int a = 0; a < 3; a++) {
        int s = c->stride[a];
        for (int d = 0; d < s; d++) {
            w[d] = (float)(s - d);
        }
        c->kern[a][LOAD_TENT_KERNEL] = (load_kernel){w, s - 1, LOAD_TENT_KERNEL};
        c->kern[a][LOAD_VALUE] = (load_kernel){w, s - 1, LOAD_VALUE};
        if (lsq && s > 1) {
            load_lsq_weights(s, w + s);
            c->kern[a][LOAD_VALUE] = (load_kernel){w + s, 2 * s - 1, LOAD_VALUE};
        }
        c->reach[a] = c->kern[a][LOAD_VALUE].reach;
        w += 3 * (size_t)s;
    }
    return 0;
}

static int load_choose_mode(load_ctx *c, const filter_spec *filter) {
    const ivr_member *m = c->member;
    int strided = 0, same_size = c->fsize == c->msize;
    for (int a = 0; a < 3; a++) {
        c->stride[a] = m->stride[a];
        c->hdims[a] = m->held_dims[a];
        strided |= m->stride[a] > 1;
    }
    int filtered = filter->kind != FILTER_NONE;
    c->mode = strided && filtered ? LOAD_TENT : !strided && same_size ? LOAD_DIRECT : LOAD_PICK;
    c->filter = filter;
    int kind = filter->kind;
    c->channels = kind == FILTER_OPACITY ? LOAD_MAX_CHANNELS : kind == FILTER_LSQ ? 3 : 1;
    c->chan = kind == FILTER_OPACITY ? load_opacity_channels
              : kind == FILTER_LSQ   ? load_lsq_channels
                                     : load_sum_channels;
    if (load_make_kernels(c) != 0) {
        return -1;
    }
    c->rbox = load_member_box(m, c->mode, c->reach, c->info->dims);
    return 0;
}

/* Slabs of whole source planes: at most `budget` raw bytes and at most a
 * quarter of the held bytes, so that a slab never dominates a rank's
 * memory (nor is the whole source box); never less than one plane. A
 * direct read lands in the result, but the MPI-IO library's own work space
 * for one collective read grows with the rows it reads (load_model: the
 * MPI-IO allowance), so the quarter bounds a direct read as well. A read's
 * row count fits an int. */
static size_t load_slab_cap(const load_ctx *c, size_t budget) {
    return c->held_bytes / 4 < budget ? c->held_bytes / 4 : budget;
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

/* Kernel k's weight at distance d, 0 beyond its reach. */
static float load_weight(const load_kernel *k, int d) {
    return d <= k->reach ? k->w[d] : 0.0f;
}

/* The taps of member m's held points along axis a (every voxel within the
 * axis's reach), relative to rel_lo, with each kernel's weight sum. */
static void load_axis_taps(const load_ctx *c, const ivr_member *m, int a, int rel_lo,
                           load_taps *t) {
    int s = m->stride[a], r = c->reach[a], n = c->info->dims[a];
    for (int j = 0; j < m->held_dims[a]; j++) {
        int p = m->first_voxel[a] + s * j;
        int lo = p - r < 0 ? 0 : p - r;
        int hi = p + r > n - 1 ? n - 1 : p + r;
        t[j].first = lo - rel_lo;
        t[j].count = hi - lo + 1;
        t[j].centre = p - rel_lo;
        for (int k = 0; k < 2; k++) {
            t[j].wsum[k] = 0.0f;
            for (int q = lo; q <= hi; q++) {
                t[j].wsum[k] += load_weight(&c->kern[a][k], abs(q - p));
            }
        }
    }
}

#define LOAD_AGGREGATOR_BYTES "1048576"

/* malloc that counts what it takes towards the slab (streaming) bytes. */
static void *load_alloc_slab(load_ctx *c, size_t bytes, int *ovf) {
    if (*ovf) {
        return NULL;
    }
    c->slab_bytes += bytes;
    return malloc(bytes ? bytes : 1);
}

/* A streaming buffer (slab, filter work space, accumulators, send buffer):
 * counted like the others; when only sizing (load_model), not allocated. */
static void *load_alloc_buffer(load_ctx *c, size_t bytes, int *ovf) {
    if (*ovf) {
        return NULL;
    }
    c->slab_bytes += bytes;
    return c->sizing ? NULL : malloc(bytes ? bytes : 1);
}

/* Whether a buffer that should exist is missing (never when sizing). */
static int load_missing(const load_ctx *c, const void *p) {
    return !c->sizing && !p;
}

/* The same, zeroed. */
static void *load_alloc_zero(load_ctx *c, size_t count, size_t size, int *ovf) {
    void *p = load_alloc_slab(c, load_mul(count, size, ovf), ovf);
    if (p) {
        memset(p, 0, count * size);
    }
    return p;
}

static int load_fail_slab_memory(load_ctx *c, ivr_err *err) {
    c->failed = 1;
    return ivr_fail(err, "%s: out of memory for %zu bytes of slab buffers (%d planes of %zu bytes)",
                    c->info->data_path, c->slab_bytes, c->slab_planes, c->plane_raw);
}

/* Page-aligned: a CPU device renders from these bytes in place (render.h:
 * render_create), on huge pages when large (host/hugepage.h). */
static int load_alloc_out(load_ctx *c, ivr_err *err) {
    if (c->sizing) {
        return 0;
    }
    c->out = hugepage_alloc(c->held_bytes);
    if (!c->out) {
        c->failed = 1;
        return ivr_fail(err, "%s: out of memory for %zu bytes of held voxels", c->info->data_path,
                        c->held_bytes);
    }
    return 0;
}

static void load_clear_slot(const load_zpass *z, float *slot);

/* The extinction row of the opacity filter (nothing for the tent). */
static int load_alloc_srow(load_ctx *c, int *ovf) {
    if (c->filter->kind != FILTER_OPACITY) {
        return 0;
    }
    c->srow = load_alloc_buffer(c, load_mul((size_t)c->rdims[0], sizeof(float), ovf), ovf);
    return load_missing(c, c->srow);
}

/* Accumulator slots (one or two held planes, each a plane per channel),
 * cleared to each channel's start. Returns 1 when they are missing. */
static int load_alloc_acc(load_ctx *c, load_zpass *z, int *ovf) {
    z->reach = c->reach[2];
    z->kern = c->kern[2];
    z->slots = z->stride == 1 ? 1 : z->reach < z->stride ? 2 : 4;
    size_t slots = (size_t)z->slots;
    size_t n = load_mul(load_mul(z->plane, slots, ovf), (size_t)z->channels, ovf);
    z->acc = load_alloc_buffer(c, load_mul(n, sizeof(float), ovf), ovf);
    for (size_t k = 0; z->acc && k < slots; k++) {
        load_clear_slot(z, z->acc + k * z->plane * (size_t)z->channels);
    }
    return load_missing(c, z->acc);
}

/* The per-plane work space, the taps and the z pass of a member filtering
 * its own source box. */
static int load_alloc_tent(load_ctx *c, int *ovf) {
    size_t fl = sizeof(float), hx = (size_t)c->hdims[0], ch = (size_t)c->channels;
    c->frow = load_alloc_buffer(c, load_mul((size_t)c->rdims[0], fl, ovf), ovf);
    c->xplane = load_alloc_buffer(
        c, load_mul(load_mul(load_mul((size_t)c->rdims[1], hx, ovf), ch, ovf), fl, ovf), ovf);
    c->yrow = load_alloc_buffer(c, load_mul(hx * fl, ch, ovf), ovf);
    c->zp = (load_zpass){c->taps[2], c->hdims[2], c->stride[2], c->hdims[0], c->held_plane,
                         NULL,       c->chan,     c->channels,  0,           0,
                         NULL};
    int bad = load_alloc_acc(c, &c->zp, ovf);
    c->acc = c->zp.acc;
    bad = bad || load_missing(c, c->frow) || load_missing(c, c->xplane) ||
          load_missing(c, c->yrow) || load_alloc_srow(c, ovf) || *ovf;
    for (int a = 0; a < 3 && !bad; a++) {
        c->taps[a] = load_alloc_slab(c, (size_t)c->hdims[a] * sizeof(load_taps), ovf);
        bad |= !c->taps[a];
        if (c->taps[a]) {
            load_axis_taps(c, c->member, a, c->rbox.lo[a], c->taps[a]);
        }
    }
    c->zp.taps = c->taps[2];
    return bad;
}

static int load_alloc(load_ctx *c, ivr_err *err) {
    int ovf = 0;
    if (load_alloc_out(c, err) != 0) {
        return -1;
    }
    int need_raw = c->mode != LOAD_DIRECT;
    size_t raw = need_raw ? load_mul((size_t)c->slab_planes, c->plane_raw, &ovf) : 0;
    c->raw = need_raw ? load_alloc_buffer(c, raw, &ovf) : NULL;
    c->row =
        need_raw ? load_alloc_buffer(c, load_mul((size_t)c->rdims[0], c->msize, &ovf), &ovf) : NULL;
    int bad = (need_raw && (load_missing(c, c->raw) || load_missing(c, c->row))) || ovf;
    if (!bad && c->mode == LOAD_TENT) {
        bad = load_alloc_tent(c, &ovf);
    }
    return bad ? load_fail_slab_memory(c, err) : 0;
}

/* ---- the group exchange's plan (load.h): every member derives the same
 * plan from the layout alone ---- */

/* Held plane k of member m: its centre, and the last read plane it needs
 * (relative to the read box). */
static int load_group_centre(const load_ctx *c, int m, int k) {
    const ivr_member *mm = &c->g.mem[m];
    return mm->first_voxel[2] + mm->stride[2] * k - c->rbox.lo[2];
}

static int load_group_last(const load_ctx *c, int m, int k) {
    const load_taps *t = c->mode == LOAD_TENT ? &c->g.zp[m].taps[k] : NULL;
    return t ? t->first + t->count - 1 : load_group_centre(c, m, k);
}

/* Held row j of y line ln: the first and last rows it needs (relative to
 * the box the line is relative to). */
static int load_row_first(const load_ctx *c, const load_line *ln, int j) {
    return c->mode == LOAD_TENT ? ln->taps[j].first : ln->first + j * c->stride[1];
}

static int load_row_last(const load_ctx *c, const load_line *ln, int j) {
    const load_taps *t = c->mode == LOAD_TENT ? &ln->taps[j] : NULL;
    return t ? t->first + t->count - 1 : ln->first + j * c->stride[1];
}

/* The first held row of line ln centred at row y or beyond (0 .. held). */
static int load_row_from(const load_line *ln, int y, int s) {
    int j = ivr_ceil_div(y - ln->first, s);
    return j < 0 ? 0 : j > ln->held ? ln->held : j;
}

/* Member p's held rows of y line oy: *j0 .. *j0 + return - 1. */
static int load_group_rows(const load_group *g, int p, int oy, int *j0) {
    const int *r = &g->rows[2 * (p * g->lattices[1] + oy)];
    *j0 = r[0];
    return r[1] - r[0];
}

/* The rows of the group's box from the first held row centre of any y line
 * to the last, cut into M contiguous bands, one per member: member p
 * finishes, on every y line, the held rows centred in band p, and reads
 * their footprints (with a filter, up to its reach beyond the band on each
 * side). */
static void load_group_bands(load_ctx *c) {
    load_group *g = &c->g;
    int s = c->stride[1], lo = INT_MAX, hi = INT_MIN, lines = g->lattices[1];
    for (int o = 0; o < lines; o++) {
        const load_line *ln = &g->line[1][o];
        if (ln->held > 0) {
            lo = ln->first < lo ? ln->first : lo;
            hi = ln->first + (ln->held - 1) * s + 1 > hi ? ln->first + (ln->held - 1) * s + 1 : hi;
        }
    }
    for (int p = 0; p <= g->members; p++) {
        g->bound[p] = lo + (int)((long long)p * (hi - lo) / g->members);
    }
    for (int p = 0; p < g->members; p++) {
        int *r = &g->range[2 * p];
        r[0] = INT_MAX;
        r[1] = INT_MIN;
        for (int o = 0; o < lines; o++) {
            const load_line *ln = &g->line[1][o];
            int *rw = &g->rows[2 * (p * lines + o)];
            rw[0] = load_row_from(ln, g->bound[p], s);
            rw[1] = load_row_from(ln, g->bound[p + 1], s);
            if (rw[0] < rw[1]) {
                int first = load_row_first(c, ln, rw[0]), last = load_row_last(c, ln, rw[1] - 1);
                r[0] = first < r[0] ? first : r[0];
                r[1] = last + 1 > r[1] ? last + 1 : r[1];
            }
        }
        if (r[0] >= r[1]) {
            r[0] = r[1] = 0;
        }
    }
    g->depth = c->rdims[2];
}

/* This rank reads its band alone: the read box narrows to its rows (one
 * row it never reads when it finishes none), and its y lines' indices
 * become relative to them. */
static void load_group_narrow(load_ctx *c) {
    load_group *g = &c->g;
    const int *r = &g->range[2 * g->me];
    int r0 = r[0], rows = r[1] > r[0] ? r[1] - r[0] : 1;
    for (int o = 0; o < g->lattices[1]; o++) {
        load_line *ln = &g->line[1][o];
        ln->first -= r0;
        for (int j = 0; ln->taps && j < ln->held; j++) {
            ln->taps[j].first -= r0;
            ln->taps[j].centre -= r0;
        }
    }
    c->rbox.lo[1] += r0;
    c->rbox.hi[1] = c->rbox.lo[1] + rows;
    c->rdims[1] = rows;
    c->plane_raw = c->row_raw * (size_t)rows;
}

/* Whether member p reads anything (it finishes some held row). */
static int load_group_reads(const load_group *g, int p) {
    return g->range[2 * p] < g->range[2 * p + 1];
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
        ivr_box3i b = load_member_box(&g->mem[l], c->mode, c->reach, c->info->dims);
        for (int a = 0; a < 3; a++) {
            c->rbox.lo[a] = l == 0 || b.lo[a] < c->rbox.lo[a] ? b.lo[a] : c->rbox.lo[a];
            c->rbox.hi[a] = l == 0 || b.hi[a] > c->rbox.hi[a] ? b.hi[a] : c->rbox.hi[a];
        }
    }
    const ivr_member *mine = &g->mem[g->me], *m = c->member;
    if (memcmp(mine->first_voxel, m->first_voxel, sizeof m->first_voxel) ||
        memcmp(mine->held_dims, m->held_dims, sizeof m->held_dims) ||
        memcmp(mine->stride, m->stride, sizeof m->stride)) {
        return load_fail_here(c, err, "internal error: the member is not the rank's of the layout");
    }
    return 0;
}

/* Members with the same offset along x (or y) hold the same points along it:
 * one line per offset, with its taps relative to the group's read box. */
static int load_group_lines(load_ctx *c, int *ovf) {
    load_group *g = &c->g;
    for (int a = 0; a < 2; a++) {
        g->lattices[a] = c->stride[a];
        g->line[a] = load_alloc_zero(c, (size_t)c->stride[a], sizeof(load_line), ovf);
        if (!g->line[a]) {
            return -1;
        }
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
                load_axis_taps(c, m, a, c->rbox.lo[a], ln->taps);
            }
        }
    }
    return 0;
}

/* Members ordered by (x, y) lattice (a counting sort), so that one Y pass
 * serves every member that shares it. */
static int load_group_order(load_ctx *c, int *ovf) {
    load_group *g = &c->g;
    size_t xy = (size_t)g->lattices[0] * (size_t)g->lattices[1];
    g->by_xy = load_alloc_slab(c, (size_t)g->members * sizeof(int), ovf);
    g->by_xy_at = load_alloc_zero(c, xy + 1, sizeof(int), ovf);
    if (!g->by_xy || !g->by_xy_at) {
        return -1;
    }
    for (int m = 0; m < g->members; m++) {
        g->by_xy_at[g->mem[m].offset[0] + g->lattices[0] * g->mem[m].offset[1] + 1]++;
    }
    for (size_t i = 0; i < xy; i++) {
        g->by_xy_at[i + 1] += g->by_xy_at[i];
    }
    int *fill = g->counts; /* scratch: the counts are not in use yet */
    memcpy(fill, g->by_xy_at, xy * sizeof *fill);
    for (int m = 0; m < g->members; m++) {
        g->by_xy[fill[g->mem[m].offset[0] + g->lattices[0] * g->mem[m].offset[1]]++] = m;
    }
    return 0;
}

/* Every member's z pass over this rank's band: its held rows there and,
 * filtering, its z taps and accumulator slots. */
static int load_group_zpasses(load_ctx *c, int *ovf) {
    load_group *g = &c->g;
    g->zp = load_alloc_zero(c, (size_t)g->members, sizeof *g->zp, ovf);
    for (int m = 0; g->zp && m < g->members; m++) {
        const ivr_member *mm = &g->mem[m];
        load_zpass *z = &g->zp[m];
        int j0, rows = load_group_rows(g, g->me, mm->offset[1], &j0);
        z->held = mm->held_dims[2];
        z->stride = mm->stride[2];
        z->hx = mm->held_dims[0];
        z->plane = (size_t)mm->held_dims[0] * (size_t)rows;
        z->chan = c->chan;
        z->channels = c->channels;
        if (c->mode != LOAD_TENT) {
            continue;
        }
        z->taps = load_alloc_slab(c, (size_t)z->held * sizeof(load_taps), ovf);
        if (!z->taps || load_alloc_acc(c, z, ovf)) {
            return -1;
        }
        load_axis_taps(c, mm, 2, c->rbox.lo[2], z->taps);
    }
    return g->zp ? 0 : -1;
}

/* P planes per round: the raw planes of the band and the held rows they
 * finish (at most one held plane per member lattice and plane) within the
 * slab cap (load_slab_cap), at least one, no more than the box's depth.
 * Every count of the exchange must fit an int. */
static int load_group_choose(load_ctx *c, size_t budget, int *ovf) {
    load_group *g = &c->g;
    size_t finished = 0;
    for (int m = 0; m < g->members; m++) {
        g->plane_bytes[m] = load_mul(g->zp[m].plane, c->msize, ovf);
        finished = load_add(finished, g->plane_bytes[m], ovf);
    }
    /* Held planes near the far face clamp their last tap to the volume's last
     * plane: with a reach of s or more, two of a lattice may finish there.
     * This rank receives per plane at most as many of its own held planes,
     * whole. */
    size_t faces = c->reach[2] >= c->stride[2] && c->stride[2] > 1 ? 2 : 1;
    finished = load_mul(finished, faces, ovf);
    size_t received = load_mul(load_mul(c->held_plane, c->msize, ovf), faces, ovf);
    size_t per_plane = load_add(load_add(c->plane_raw, finished, ovf), received, ovf);
    size_t planes = *ovf ? 1 : load_slab_cap(c, budget) / per_plane;
    size_t depth = g->depth > 0 ? (size_t)g->depth : 1;
    planes = planes < 1 ? 1 : planes > depth ? depth : planes;
    g->send_cap = load_mul(planes, finished, ovf);
    g->recv_cap = load_mul(planes, received, ovf);
    size_t rows = load_mul(planes, (size_t)c->rdims[1], ovf);
    if (*ovf || g->send_cap > INT_MAX || g->recv_cap > INT_MAX || rows > INT_MAX) {
        return -1;
    }
    c->slab_planes = g->per_round = (int)planes;
    return 0;
}

/* The raw slab, one read row, the X and Y pass planes (tent), the send
 * and receive buffers. */
static int load_group_alloc(load_ctx *c, int *ovf) {
    load_group *g = &c->g;
    c->raw = load_alloc_buffer(c, load_mul((size_t)g->per_round, c->plane_raw, ovf), ovf);
    c->row = load_alloc_buffer(c, load_mul((size_t)c->rdims[0], c->msize, ovf), ovf);
    c->frow = load_alloc_buffer(c, load_mul((size_t)c->rdims[0], sizeof(float), ovf), ovf);
    g->send = load_alloc_buffer(c, g->send_cap, ovf);
    g->recv = load_alloc_buffer(c, g->recv_cap, ovf);
    g->xplane_at = load_alloc_slab(c, (size_t)g->lattices[0] * sizeof(size_t), ovf);
    int bad = load_missing(c, c->raw) || load_missing(c, c->row) || load_missing(c, c->frow) ||
              load_missing(c, g->send) || load_missing(c, g->recv) || !g->xplane_at;
    if (bad || c->mode != LOAD_TENT) {
        return bad;
    }
    size_t floats = 0, yfloats = 0, ch = (size_t)c->channels;
    for (int o = 0; o < g->lattices[0]; o++) {
        g->xplane_at[o] = floats;
        size_t one = load_mul((size_t)c->rdims[1], (size_t)g->line[0][o].held, ovf);
        floats = load_add(floats, load_mul(one, ch, ovf), ovf);
    }
    for (int m = 0; m < g->members; m++) {
        yfloats = g->zp[m].plane > yfloats ? g->zp[m].plane : yfloats;
    }
    g->yfloats = yfloats;
    g->xplanes = load_alloc_buffer(c, load_mul(floats, sizeof(float), ovf), ovf);
    g->yplane = load_alloc_buffer(c, load_mul(load_mul(yfloats, ch, ovf), sizeof(float), ovf), ovf);
    return load_missing(c, g->xplanes) || load_missing(c, g->yplane) || load_alloc_srow(c, ovf);
}

/* The whole plan: members, read box, lines, bands, sizes, buffers. */
static int load_group_prepare(load_ctx *c, const ivr_layout *lay, int rank, size_t budget,
                              ivr_err *err) {
    int ovf = 0;
    if (load_group_members(c, lay, rank, err) != 0 || load_sizes(c, budget, err) != 0) {
        return -1;
    }
    load_group *g = &c->g;
    size_t m = (size_t)g->members, lines = (size_t)c->stride[1];
    g->plane_bytes = load_alloc_slab(c, m * sizeof(size_t), &ovf);
    g->counts = load_alloc_slab(c, load_mul(5 * m, sizeof(int), &ovf), &ovf);
    g->bound = load_alloc_slab(c, (m + 1) * sizeof(int), &ovf);
    g->rows = load_alloc_slab(c, load_mul(2 * m, lines * sizeof(int), &ovf), &ovf);
    g->range = load_alloc_slab(c, load_mul(2 * m, sizeof(int), &ovf), &ovf);
    if (!g->plane_bytes || !g->counts || !g->bound || !g->rows || !g->range ||
        load_group_lines(c, &ovf) || load_group_order(c, &ovf)) {
        return load_fail_slab_memory(c, err);
    }
    load_group_bands(c);
    load_group_narrow(c);
    if (load_group_zpasses(c, &ovf)) {
        return load_fail_slab_memory(c, err);
    }
    if (load_group_choose(c, budget, &ovf) != 0) {
        return load_fail_here(c, err, "the group's exchange does not fit MPI's int counts");
    }
    if (load_alloc_out(c, err) != 0) {
        return -1;
    }
    return load_group_alloc(c, &ovf) != 0 || ovf ? load_fail_slab_memory(c, err) : 0;
}

/* The element and row types; the file view's type is made per slab
 * (load_view_slab). */
static int load_make_types(load_ctx *c, ivr_err *err) {
    int ok = MPI_Type_contiguous((int)c->fsize, MPI_BYTE, &c->elem_type) == MPI_SUCCESS &&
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
    for (int m = 0; g->zp && m < g->members; m++) {
        free(g->zp[m].taps);
        free(g->zp[m].acc);
    }
    free(g->zp);
    free(g->mem);
    free(g->by_xy);
    free(g->by_xy_at);
    free(g->bound);
    free(g->rows);
    free(g->range);
    free(g->plane_bytes);
    free(g->xplane_at);
    free(g->xplanes);
    free(g->yplane);
    free(g->counts);
    free(g->send);
    free(g->recv);
}

static void load_release(load_ctx *c) {
    load_free_type(&c->elem_type);
    load_free_type(&c->file_type);
    load_free_type(&c->row_type);
    free(c->raw);
    free(c->row);
    free(c->kw);
    free(c->frow);
    free(c->srow);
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
 * exchange enough rounds for the deepest box of any group at the agreed
 * P (the smallest: ranks may pass different budgets). */
static int load_agreed_rounds(load_ctx *c, const int all[7]) {
    if (!c->exchange) {
        return all[2];
    }
    int p = c->g.per_round = c->slab_planes = -all[4];
    c->g.rounds = (c->g.depth + p - 1) / p;
    return (all[3] + p - 1) / p;
}

/* One Allreduce: did any rank fail (and which), did every rank open the
 * file, the most slabs any rank reads (the rounds everyone takes), and for
 * the exchange the deepest group box and the smallest P; every rank must take
 * the same path. */
static int load_agree(load_ctx *c, MPI_Comm comm, int *rounds, ivr_err *err) {
    int rank = 0;
    MPI_Comm_rank(comm, &rank);
    int ex = c->exchange;
    int mine[7] = {c->failed ? rank : -1,           !c->opened, c->rounds, ex ? c->g.depth : 0,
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

static void load_free_type(MPI_Datatype *t);

/* Collective: the file view of one slab, read planes z0 .. z0 + nz - 1
 * (relative) of the read box inside the whole volume (C order, z slowest),
 * after the data offset; reads go by read rows. One view per slab, not one
 * for the whole box, because MPI-IO flattens a view into one entry per
 * contiguous run (a row here) and keeps the list until the next view: per
 * slab it stays proportional to the slab (docs/design.md: Memory). A rank
 * with nothing to read in the round (nz = 0) still takes part, with a
 * one-plane view it does not read. Every rank calls it, whatever happened
 * before; a failure is recorded, not returned early. */
static void load_view_slab(load_ctx *c, int z0, int nz, ivr_err *err) {
    const int *d = c->info->dims;
    if (nz < 1 || z0 < 0 || z0 + nz > c->rdims[2]) {
        z0 = 0, nz = 1;
    }
    int sizes[3] = {d[2], d[1], d[0]};
    int sub[3] = {nz, c->rdims[1], c->rdims[0]};
    int starts[3] = {c->rbox.lo[2] + z0, c->rbox.lo[1], c->rbox.lo[0]};
    MPI_Datatype view = MPI_DATATYPE_NULL;
    int made = c->elem_type != MPI_DATATYPE_NULL && c->rdims[0] > 0 && c->rdims[1] > 0 &&
               c->rdims[2] > 0 &&
               MPI_Type_create_subarray(3, sizes, sub, starts, MPI_ORDER_C, c->elem_type, &view) ==
                   MPI_SUCCESS &&
               MPI_Type_commit(&view) == MPI_SUCCESS;
    /* A rank that could not make its view still calls set_view (with a
     * contiguous byte view) so that the collective completes. */
    int rc = MPI_File_set_view(c->file, (MPI_Offset)c->info->data_offset, MPI_BYTE,
                               made ? view : MPI_BYTE, "native", MPI_INFO_NULL);
    load_free_type(&c->file_type);
    c->file_type = made ? view : MPI_DATATYPE_NULL;
    if ((!made || rc != MPI_SUCCESS) && !c->failed) {
        load_fail_here(c, err, "cannot set the MPI-IO file view");
    }
}

/* On every rank, once: get_size may be collective in some implementations. */
static void load_file_size(load_ctx *c, ivr_err *err) {
    int rs = MPI_File_get_size(c->file, &c->file_size);
    if (rs != MPI_SUCCESS && !c->failed) {
        load_fail_here(c, err, "cannot get the file's size");
    }
}

/* ---- per-plane work ---- */

/* Raw voxels into the memory type, with the missing ones (NaN, --fill)
 * replaced by the reserved value (docs/design.md: Missing values). */
static void load_to_memory(const load_ctx *c, const void *raw, void *dst, size_t n) {
    voxels_to_memory(c->info->type, raw, dst, n, c->swap);
    if (c->mtype == IVR_F32)
        volume_mark_missing(&c->info->missing, dst, n);
}

/* One raw read row as float in c->frow. */
static void load_row_float(load_ctx *c, const unsigned char *raw) {
    size_t n = (size_t)c->rdims[0];
    if (c->mtype == IVR_F32) {
        load_to_memory(c, raw, c->frow, n);
        return;
    }
    load_to_memory(c, raw, c->row, n);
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
static float load_tent(const float *v, size_t step, const load_taps *t, const load_kernel *k) {
    float acc = 0.0f;
    for (int n = 0; n < t->count; n++) {
        int q = t->first + n, d = abs(q - t->centre);
        if (d > k->reach) {
            continue;
        }
        float prod = k->w[d] * v[(size_t)q * step];
        acc += prod;
    }
    return acc / t->wsum[k->which];
}

/* The smaller (LOAD_MIN) or larger of acc and x; acc is kept on ties and
 * when either is NaN, so every path that meets the taps in the same order
 * gives the same float. */
static float load_extreme(load_op op, float acc, float x) {
    return op == LOAD_MIN ? (x < acc ? x : acc) : (x > acc ? x : acc);
}

/* The taps of the tent's footprint (|d| < s) among t's: lo .. hi. */
static void load_footprint(const load_taps *t, int s, int *lo, int *hi) {
    int last = t->first + t->count - 1;
    *lo = t->centre - (s - 1) > t->first ? t->centre - (s - 1) : t->first;
    *hi = t->centre + (s - 1) < last ? t->centre + (s - 1) : last;
}

/* One pass of channel ch at one held point, taps ascending (kern: the axis's
 * kernels, s its stride). */
static float load_point(const float *v, size_t step, const load_taps *t, const load_kernel *kern,
                        int s, const load_channel *ch) {
    if (ch->op == LOAD_SUM) {
        return load_tent(v, step, t, &kern[ch->kernel]);
    }
    if (ch->op == LOAD_CENTRE) {
        return v[(size_t)t->centre * step];
    }
    int lo, hi;
    load_footprint(t, s, &lo, &hi);
    float r = v[(size_t)lo * step];
    for (int q = lo + 1; q <= hi; q++) {
        r = load_extreme(ch->op, r, v[(size_t)q * step]);
    }
    return r;
}

/* One raw read row as float in c->frow and, for the opacity filter, its
 * extinction in c->srow. */
static void load_row_input(load_ctx *c, const unsigned char *raw) {
    load_row_float(c, raw);
    if (!c->srow) {
        return;
    }
    const float *direct = c->mtype == IVR_U8 ? filter_sigma_direct(c->filter) : NULL;
    if (direct) {
        for (int i = 0; i < c->rdims[0]; i++) {
            c->srow[i] = direct[c->row[i]];
        }
        return;
    }
    for (int i = 0; i < c->rdims[0]; i++) {
        c->srow[i] = filter_sigma(c->filter, c->frow[i]);
    }
}

/* A channel's input row: the values or their extinction. */
static const float *load_input(const load_ctx *c, int k) {
    return c->chan[k].sigma ? c->srow : c->frow;
}

/* x pass over every read row of the plane into c->xplane (per channel rows x
 * held x). */
static void load_tent_x(load_ctx *c, const unsigned char *plane) {
    int hx = c->hdims[0];
    size_t block = (size_t)c->rdims[1] * (size_t)hx;
    for (int y = 0; y < c->rdims[1]; y++) {
        load_row_input(c, plane + (size_t)y * c->row_raw);
        for (int k = 0; k < c->channels; k++) {
            const float *in = load_input(c, k);
            float *dst = c->xplane + (size_t)k * block + (size_t)y * hx;
            for (int i = 0; i < hx; i++) {
                dst[i] = load_point(in, 1, &c->taps[0][i], c->kern[0], c->stride[0], &c->chan[k]);
            }
        }
    }
}

static float load_round_clamp(float v, float hi) {
    return filter_round_clamp(v, hi);
}

static void load_store(load_ctx *c, const float *v, size_t n, unsigned char *dst) {
    if (c->mtype == IVR_U8) {
        for (size_t i = 0; i < n; i++) {
            dst[i] = (uint8_t)load_round_clamp(v[i], 255.0f);
        }
    } else if (c->mtype == IVR_U16) {
        for (size_t i = 0; i < n; i++) {
            uint16_t u = (uint16_t)load_round_clamp(v[i], 65535.0f);
            memcpy(dst + 2 * i, &u, sizeof u);
        }
    } else {
        memcpy(dst, v, n * sizeof *v);
    }
}

/* Accumulator of held plane k: slot k mod slots (held planes that many
 * apart never share a source plane), the only slot with stride 1 along z
 * (one held plane per source plane); channel j at j * plane. */
static float *load_slot(const load_zpass *z, int k) {
    return z->acc + (size_t)(k & (z->slots - 1)) * z->plane * (size_t)z->channels;
}

/* Every channel of a slot back to its start: 0 for sums and the centre,
 * +inf for minima, -inf for maxima. */
static void load_clear_slot(const load_zpass *z, float *slot) {
    for (int k = 0; k < z->channels; k++) {
        float *p = slot + (size_t)k * z->plane;
        load_op op = z->chan[k].op;
        float start = op == LOAD_MIN ? INFINITY : op == LOAD_MAX ? -INFINITY : 0.0f;
        for (size_t i = 0; i < z->plane; i++) {
            p[i] = start;
        }
    }
}

/* Weight sum of channel ch's kernel at held plane k. */
static float load_z_wsum(const load_zpass *z, int k, const load_channel *ch) {
    return z->taps[k].wsum[z->kern[ch->kernel].which];
}

/* The opacity filter's value of every point of a finished slot, into its
 * first channel: the tent of the extinction, the extremes, the own value. */
static void load_choose_values(const load_ctx *c, const load_zpass *z, int k, float *slot) {
    const float *lo = slot + z->plane, *hi = lo + z->plane;
    float *fit = slot + 3 * z->plane, wsum = load_z_wsum(z, k, &z->chan[0]);
    float fsum = load_z_wsum(z, k, &z->chan[3]);
    for (size_t i = 0; i < z->plane; i++) {
        float v = fit[i] / fsum;
        v = v < lo[i] ? lo[i] : v > hi[i] ? hi[i] : v;
        slot[i] = filter_choose(c->filter, slot[i] / wsum, lo[i], hi[i], v);
    }
}

/* lsq's value of every point of a finished slot, into its first channel:
 * the fit, clamped to the window's extremes (x < lo ? lo : x > hi ? hi : x,
 * so NaN stays). */
static void load_clamp_values(const load_zpass *z, float *slot) {
    const float *lo = slot + z->plane, *hi = lo + z->plane;
    for (size_t i = 0; i < z->plane; i++) {
        slot[i] = slot[i] < lo[i] ? lo[i] : slot[i] > hi[i] ? hi[i] : slot[i];
    }
}

/* Held plane k has seen all its source planes: divide (or choose), store at
 * dst, clear. */
static void load_z_store(load_ctx *c, const load_zpass *z, int k, unsigned char *dst) {
    float *slot = load_slot(z, k), wsum = load_z_wsum(z, k, &z->chan[0]);
    if (c->filter->kind == FILTER_OPACITY) {
        load_choose_values(c, z, k, slot);
    } else {
        for (size_t i = 0; i < z->plane; i++) {
            slot[i] /= wsum;
        }
    }
    if (c->filter->kind == FILTER_LSQ) {
        load_clamp_values(z, slot);
    }
    load_store(c, slot, z->plane, dst);
    load_clear_slot(z, slot);
}

/* The z pass of one source plane q (relative to the read box), whose
 * Y-filtered rows come in order j = 0 .. held y - 1. */
typedef struct {
    int q, nk;
    int ks[4], ds[4]; /* held planes and their distances |q - centre| */
} load_zstep;

/* Source plane q feeds held planes k with |q - centre_k| <= reach: with the
 * tent (reach s - 1) at most two, floor((q - centre_0) / s) and the next;
 * with lsq's kernel (2 s - 1) at most four, from the one before. Ascending q
 * keeps each held point's z sum in ascending order. */
static load_zstep load_z_begin(const load_zpass *z, int q) {
    int s = z->stride;
    load_zstep st = {q, 0, {0, 0, 0, 0}, {0, 0, 0, 0}};
    int k0 = ivr_floor_div(q - z->taps[0].centre, s);
    for (int k = k0 - 1; k <= k0 + 2; k++) {
        if (k >= 0 && k < z->held && abs(q - z->taps[k].centre) <= z->reach) {
            st.ks[st.nk] = k;
            st.ds[st.nk++] = abs(q - z->taps[k].centre);
        }
    }
    return st;
}

/* One channel's Y-filtered row at z distance d into one held plane's
 * accumulator. */
static void load_z_channel(const load_zpass *z, const load_channel *ch, int d, const float *yrow,
                           float *acc) {
    int hx = z->hx;
    if (ch->op == LOAD_SUM) {
        const load_kernel *k = &z->kern[ch->kernel];
        if (d > k->reach) {
            return;
        }
        float fw = k->w[d];
        for (int i = 0; i < hx; i++) {
            float prod = fw * yrow[i];
            acc[i] += prod;
        }
    } else if (ch->op == LOAD_CENTRE) {
        if (d == 0) {
            memcpy(acc, yrow, (size_t)hx * sizeof *acc);
        }
    } else if (d < z->stride) {
        for (int i = 0; i < hx; i++) {
            acc[i] = load_extreme(ch->op, acc[i], yrow[i]);
        }
    }
}

/* Row j of every channel (channel k at yrow + k * ystride). */
LOAD_WIDE static void load_z_row(const load_zpass *z, const load_zstep *st, int j,
                                 const float *yrow, size_t ystride) {
    for (int n = 0; n < st->nk; n++) {
        float *slot = load_slot(z, st->ks[n]) + (size_t)j * z->hx;
        for (int k = 0; k < z->channels; k++) {
            load_z_channel(z, &z->chan[k], st->ds[n], yrow + (size_t)k * ystride,
                           slot + (size_t)k * z->plane);
        }
    }
}

static int load_z_done(const load_zpass *z, const load_zstep *st, int n) {
    const load_taps *t = &z->taps[st->ks[n]];
    return st->q == t->first + t->count - 1;
}

/* All three passes on one source plane q of the own source box. */
static void load_tent_plane(load_ctx *c, int q, const unsigned char *plane) {
    int hx = c->hdims[0], hy = c->hdims[1];
    size_t block = (size_t)c->rdims[1] * (size_t)hx;
    load_zstep st = load_z_begin(&c->zp, q);
    load_tent_x(c, plane);
    for (int j = 0; j < hy; j++) {
        for (int k = 0; k < c->channels; k++) {
            const float *xp = c->xplane + (size_t)k * block;
            float *yrow = c->yrow + (size_t)k * hx;
            for (int i = 0; i < hx; i++) {
                yrow[i] = load_point(xp + i, (size_t)hx, &c->taps[1][j], c->kern[1], c->stride[1],
                                     &c->chan[k]);
            }
        }
        load_z_row(&c->zp, &st, j, c->yrow, (size_t)hx);
    }
    for (int n = 0; n < st.nk; n++) {
        if (load_z_done(&c->zp, &st, n)) {
            int k = st.ks[n];
            load_z_store(c, &c->zp, k, c->out + (size_t)k * c->held_plane * c->msize);
            c->rows_done += (size_t)hy;
        }
    }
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
            load_to_memory(c, raw, dst, (size_t)hx);
            continue;
        }
        load_to_memory(c, raw, c->row, (size_t)c->rdims[0]);
        for (int i = 0; i < hx; i++) {
            memcpy(dst + (size_t)i * c->msize, c->row + (size_t)i * sx * c->msize, c->msize);
        }
    }
    c->rows_done += (size_t)c->hdims[1];
}

/* Source planes z0 .. z0 + nz - 1 have arrived in buf. */
static void load_process_slab(load_ctx *c, int z0, int nz, unsigned char *buf) {
    if (c->mode == LOAD_DIRECT) {
        load_to_memory(c, buf, buf, (size_t)nz * c->held_plane);
        c->rows_done += (size_t)nz * (size_t)c->hdims[1];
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

/* ---- the group exchange's per-plane work: the same operations in the
 * same order as above, for every member's lattice ---- */

/* One sum pass (kernel k) along a row at the held points whose taps are
 * all inside the volume (count 2 reach + 1), tap by tap over the run of them
 * so that the compiler can vectorise: each point still sums its taps in
 * ascending order from 0, one product per statement, then divides, as
 * load_tent does. */
LOAD_WIDE static void load_tent_run(const float *v, const load_taps *t, int n, int s, int reach,
                                    const load_kernel *k, float *dst) {
    for (int i = 0; i < n; i++) {
        dst[i] = 0.0f;
    }
    const float *v0 = v + t[0].centre;
    for (int d = -reach; d <= reach; d++) {
        if (abs(d) > k->reach) {
            continue;
        }
        float w = k->w[abs(d)];
        for (int i = 0; i < n; i++) {
            float prod = w * v0[(ptrdiff_t)s * i + d];
            dst[i] += prod;
        }
    }
    /* Every point of the run has the same taps at the same distances, so the
     * same weight sum, summed in the same order. */
    float wsum = t[0].wsum[k->which];
    for (int i = 0; i < n; i++) {
        dst[i] /= wsum;
    }
}

/* An extreme or centre pass along a row at the held points whose taps are
 * all inside the volume, tap by tap over the run of them (vectorisable):
 * each point meets its footprint's taps in ascending order, as load_point
 * does. */
LOAD_WIDE static void load_pick_run(const float *v, const load_taps *t, int n, int s, load_op op,
                                    float *dst) {
    const float *v0 = v + t[0].centre;
    int from = op == LOAD_CENTRE ? 0 : -(s - 1), to = op == LOAD_CENTRE ? 0 : s - 1;
    for (int i = 0; i < n; i++) {
        dst[i] = v0[(ptrdiff_t)s * i + from];
    }
    for (int d = from + 1; d <= to; d++) {
        for (int i = 0; i < n; i++) {
            dst[i] = load_extreme(op, dst[i], v0[(ptrdiff_t)s * i + d]);
        }
    }
}

/* The held points of lx whose taps are all inside the read box: a..b - 1.
 * Taps are cut only at the box's faces, so these are one run between the
 * points cut at either end. */
static void load_line_inside(const load_line *lx, int reach, int *a, int *b) {
    int full = 2 * reach + 1;
    *a = 0;
    *b = lx->held;
    while (*a < *b && lx->taps[*a].count != full) {
        ++*a;
    }
    while (*b > *a && lx->taps[*b - 1].count != full) {
        --*b;
    }
}

/* The X pass of channel ch along a row on line lx: load_point at the cut
 * points, one run inside. */
static void load_pass_line(const load_ctx *c, const float *v, const load_line *lx,
                           const load_channel *ch, float *dst) {
    int s = c->stride[0], reach = c->reach[0], a, b;
    load_line_inside(lx, reach, &a, &b);
    for (int i = 0; i < a; i++) {
        dst[i] = load_point(v, 1, &lx->taps[i], c->kern[0], s, ch);
    }
    for (int i = b; i < lx->held; i++) {
        dst[i] = load_point(v, 1, &lx->taps[i], c->kern[0], s, ch);
    }
    if (b == a) {
        return;
    }
    if (ch->op == LOAD_SUM) {
        load_tent_run(v, &lx->taps[a], b - a, s, reach, &c->kern[0][ch->kernel], dst + a);
    } else {
        load_pick_run(v, &lx->taps[a], b - a, s, ch->op, dst + a);
    }
}

/* The X pass of one read plane on every x lattice, each row converted once;
 * lattice o's channel k at xplane_at[o] + k * rows * held. */
static void load_group_x(load_ctx *c, const unsigned char *plane) {
    load_group *g = &c->g;
    for (int y = 0; y < c->rdims[1]; y++) {
        load_row_input(c, plane + (size_t)y * c->row_raw);
        for (int o = 0; o < g->lattices[0]; o++) {
            const load_line *lx = &g->line[0][o];
            size_t block = (size_t)c->rdims[1] * (size_t)lx->held;
            for (int k = 0; k < c->channels; k++) {
                load_pass_line(c, load_input(c, k), lx, &c->chan[k],
                               g->xplanes + g->xplane_at[o] + k * block + (size_t)y * lx->held);
            }
        }
    }
}

LOAD_WIDE static void load_group_y_sum(const float *xp, const load_line *ly, size_t hx,
                                       const load_kernel *k, float *dst);

/* The Y pass of one extreme or centre channel: tap by tap across the row,
 * per point the order of load_point. */
LOAD_WIDE static void load_group_y_pick(const float *xp, const load_line *ly, size_t hx, int s,
                                        load_op op, float *dst) {
    for (int j = 0; j < ly->held; j++, dst += hx) {
        const load_taps *t = &ly->taps[j];
        if (op == LOAD_CENTRE) {
            memcpy(dst, xp + (size_t)t->centre * hx, hx * sizeof *dst);
            continue;
        }
        int lo, hi;
        load_footprint(t, s, &lo, &hi);
        memcpy(dst, xp + (size_t)lo * hx, hx * sizeof *dst);
        for (int q = lo + 1; q <= hi; q++) {
            const float *row = xp + (size_t)q * hx;
            for (size_t i = 0; i < hx; i++) {
                dst[i] = load_extreme(op, dst[i], row[i]);
            }
        }
    }
}

/* The Y pass on lattice (ox, oy) into g->yplane (channel k at k * yfloats),
 * at the held rows of this rank's band, one at a time, tap by tap across
 * the row: per point the order of load_tent (load_point). */
static void load_group_y(load_ctx *c, int ox, int oy) {
    const load_line *lx = &c->g.line[0][ox], *line = &c->g.line[1][oy];
    int j0, rows = load_group_rows(&c->g, c->g.me, oy, &j0);
    load_line band = {rows, line->first + j0 * c->stride[1], line->taps + j0};
    const load_line *ly = &band;
    size_t hx = (size_t)lx->held;
    for (int k = 0; k < c->channels; k++) {
        const float *xp = c->g.xplanes + c->g.xplane_at[ox] + (size_t)k * (size_t)c->rdims[1] * hx;
        float *dst = c->g.yplane + (size_t)k * c->g.yfloats;
        if (c->chan[k].op == LOAD_SUM) {
            load_group_y_sum(xp, ly, hx, &c->kern[1][c->chan[k].kernel], dst);
        } else {
            load_group_y_pick(xp, ly, hx, c->stride[1], c->chan[k].op, dst);
        }
    }
}

/* The Y pass of a sum channel (kernel k). */
LOAD_WIDE static void load_group_y_sum(const float *xp, const load_line *ly, size_t hx,
                                       const load_kernel *k, float *dst) {
    for (int j = 0; j < ly->held; j++, dst += hx) {
        const load_taps *t = &ly->taps[j];
        for (size_t i = 0; i < hx; i++) {
            dst[i] = 0.0f;
        }
        for (int n = 0; n < t->count; n++) {
            int q = t->first + n, d = abs(q - t->centre);
            if (d > k->reach) {
                continue;
            }
            float w = k->w[d];
            const float *row = xp + (size_t)q * hx;
            for (size_t i = 0; i < hx; i++) {
                float prod = w * row[i];
                dst[i] += prod;
            }
        }
        for (size_t i = 0; i < hx; i++) {
            dst[i] /= t->wsum[k->which];
        }
    }
}

/* Tent: read plane q of the band into the z pass of every member lattice,
 * one Y pass per (x, y) lattice; the held rows of the band of each held
 * plane finished go to their member's part of the send buffer. */
static void load_group_tent_plane(load_ctx *c, int q, const unsigned char *plane, int *cursor) {
    load_group *g = &c->g;
    load_group_x(c, plane);
    for (int xy = 0; xy < g->lattices[0] * g->lattices[1]; xy++) {
        int made = 0;
        for (int i = g->by_xy_at[xy]; i < g->by_xy_at[xy + 1]; i++) {
            int m = g->by_xy[i];
            load_zpass *z = &g->zp[m];
            load_zstep st = load_z_begin(z, q);
            int rows = (int)(z->plane / (size_t)z->hx);
            if (st.nk > 0 && rows > 0 && !made) {
                load_group_y(c, xy % g->lattices[0], xy / g->lattices[0]);
                made = 1;
            }
            for (int j = 0; st.nk > 0 && j < rows; j++) {
                load_z_row(z, &st, j, g->yplane + (size_t)j * z->hx, g->yfloats);
            }
            for (int n = 0; n < st.nk; n++) {
                if (load_z_done(z, &st, n)) {
                    load_z_store(c, z, st.ks[n], g->send + cursor[m]);
                    cursor[m] += (int)g->plane_bytes[m];
                }
            }
        }
    }
}

/* No filter: member m's lattice points of the plane in the band, in the
 * memory type. */
static void load_group_pick(load_ctx *c, const unsigned char *plane, int m, unsigned char *dst) {
    const ivr_member *mm = &c->g.mem[m];
    const load_line *lx = &c->g.line[0][mm->offset[0]], *ly = &c->g.line[1][mm->offset[1]];
    size_t ms = c->msize;
    int j0, rows = load_group_rows(&c->g, c->g.me, mm->offset[1], &j0);
    for (int j = j0; j < j0 + rows; j++) {
        const unsigned char *raw = plane + (size_t)(ly->first + j * c->stride[1]) * c->row_raw;
        load_to_memory(c, raw, c->row, (size_t)c->rdims[0]);
        for (int i = 0; i < lx->held; i++, dst += ms) {
            memcpy(dst, c->row + (size_t)(lx->first + i * c->stride[0]) * ms, ms);
        }
    }
}

/* No filter: read plane q is a held plane of the members whose lattice it
 * is on (one per z offset); this rank sends the rows of its band. */
static void load_group_pick_plane(load_ctx *c, int q, const unsigned char *plane, int *cursor) {
    load_group *g = &c->g;
    for (int m = 0; m < g->members; m++) {
        int d = q - load_group_centre(c, m, 0), s = g->mem[m].stride[2];
        if (d >= 0 && d % s == 0 && d / s < g->mem[m].held_dims[2]) {
            load_group_pick(c, plane, m, g->send + cursor[m]);
            cursor[m] += (int)g->plane_bytes[m];
        }
    }
}

/* The planes of round r, the same for every member: *z0 .. *z0 + return
 * - 1. */
static int load_group_round_planes(const load_ctx *c, int r, int *z0) {
    *z0 = r * c->g.per_round;
    int left = c->g.depth - *z0;
    return left <= 0 ? 0 : left < c->g.per_round ? left : c->g.per_round;
}

/* The planes member p reads in round r: the round's, or none for a member
 * that finishes nothing. */
static int load_group_share(const load_ctx *c, int p, int r, int *z0) {
    int nz = load_group_round_planes(c, r, z0);
    return load_group_reads(&c->g, p) ? nz : 0;
}

/* Member m's held planes finished in round r (by every member, each its
 * band's rows of them): a run of consecutive k, from *first. */
static int load_group_finished(const load_ctx *c, int r, int m, int *first) {
    int z0, nz = load_group_round_planes(c, r, &z0), n = 0;
    *first = 0;
    for (int k = 0; nz > 0 && k < c->g.mem[m].held_dims[2]; k++) {
        int last = load_group_last(c, m, k);
        if (last >= z0 && last < z0 + nz) {
            *first = n == 0 ? k : *first;
            n++;
        }
    }
    return n;
}

/* Round r's counts: bytes this rank sends each member and receives from
 * each (its band's rows of this rank's held planes finished in the round). */
static void load_group_counts(load_ctx *c, int r) {
    load_group *g = &c->g;
    int m = g->members, *sc = g->counts, *sd = sc + m, *rc = sd + m, *rd = rc + m, first;
    int so = 0, ro = 0, mine = load_group_finished(c, r, g->me, &first);
    size_t row_bytes = (size_t)c->hdims[0] * c->msize;
    for (int p = 0; p < m; p++) {
        int f, j0, rows = load_group_rows(g, p, g->mem[g->me].offset[1], &j0);
        sc[p] = load_group_finished(c, r, p, &f) * (int)g->plane_bytes[p];
        rc[p] = mine * rows * (int)row_bytes;
        sd[p] = so;
        rd[p] = ro;
        so += sc[p];
        ro += rc[p];
    }
}

/* The round's held rows from each member (contiguous, plane by plane) to
 * their place in the result. */
static void load_group_place(load_ctx *c, int r) {
    load_group *g = &c->g;
    int m = g->members, *rd = g->counts + 3 * m, first;
    int mine = load_group_finished(c, r, g->me, &first);
    size_t row_bytes = (size_t)c->hdims[0] * c->msize;
    for (int p = 0; p < m; p++) {
        int j0, rows = load_group_rows(g, p, g->mem[g->me].offset[1], &j0);
        const unsigned char *from = g->recv + rd[p];
        size_t piece = (size_t)rows * row_bytes;
        for (int i = 0; rows > 0 && i < mine; i++, from += piece) {
            size_t at = ((size_t)(first + i) * (size_t)c->hdims[1] + (size_t)j0) * row_bytes;
            memcpy(c->out + at, from, piece);
        }
        c->rows_done += (size_t)mine * (size_t)rows;
    }
}

/* Round r's planes (in c->raw, nz of them from z0) through the filter into
 * the send buffer; zeros from a rank that failed, so that the exchange
 * keeps its shape (the group then fails together). */
static void load_group_pack(load_ctx *c, int z0, int nz) {
    load_group *g = &c->g;
    int m = g->members, *cursor = g->counts + 4 * m;
    if (c->failed) {
        memset(g->send, 0, g->send_cap);
        return;
    }
    memcpy(cursor, g->counts + m, (size_t)m * sizeof *cursor);
    for (int z = 0; z < nz; z++) {
        const unsigned char *plane = c->raw + (size_t)z * c->plane_raw;
        if (c->mode == LOAD_TENT) {
            load_group_tent_plane(c, z0 + z, plane, cursor);
        } else {
            load_group_pick_plane(c, z0 + z, plane, cursor);
        }
    }
}

/* One round's exchange inside the group. Contiguous messages (not a
 * receive type placing the rows) let Open MPI's shared-memory transport
 * copy them once between the ranks' memories instead of in fragments
 * through its own segment, whose pages would stay resident (4 MiB a rank;
 * docs/design.md: Memory). */
static void load_group_exchange(load_ctx *c, int r, int z0, int nz) {
    load_group *g = &c->g;
    int m = g->members, *sc = g->counts, *sd = sc + m, *rc = sd + m, *rd = rc + m;
    double t0 = ivr_now();
    load_group_counts(c, r);
    load_group_pack(c, z0, nz);
    double t1 = ivr_now();
    c->st.filter_seconds += t1 - t0;
    MPI_Alltoallv(g->send, sc, sd, MPI_BYTE, g->recv, rc, rd, MPI_BYTE, g->comm);
    double t2 = ivr_now();
    c->st.exchange_seconds += t2 - t1;
    load_group_place(c, r);
    c->st.filter_seconds += ivr_now() - t2;
    for (int p = 0; p < m; p++) {
        c->st.bytes_sent += p == g->me ? 0 : (size_t)sc[p];
    }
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
    double t0 = ivr_now();
    load_view_slab(c, z0, nz, err);
    nz = c->failed ? 0 : nz;
    int rows = nz * c->rdims[1];
    MPI_Status status;
    int rc = MPI_File_read_at_all(c->file, 0, buf, rows, c->row_type, &status);
    c->st.read_seconds += ivr_now() - t0;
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
    double t1 = ivr_now();
    load_process_slab(c, z0, nz, buf);
    c->st.filter_seconds += ivr_now() - t1;
}

/* Round r with the exchange: this rank's next planes, then the group's
 * exchange while the group has rounds left. */
static void load_group_round(load_ctx *c, int r, ivr_err *err) {
    int z0 = 0, nz = r < c->g.rounds ? load_group_share(c, c->g.me, r, &z0) : 0;
    load_read_planes(c, z0, nz, c->raw, err);
    if (r < c->g.rounds) {
        load_group_exchange(c, r, z0, nz);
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
 * (load.h); otherwise each member reads its own source box. The plan, the
 * sizes and the buffers (none but the plan's arrays when c->sizing). */
static int load_plan(load_ctx *c, const ivr_layout *lay, int rank, const filter_spec *filter,
                     size_t budget, int allow_exchange, ivr_err *err) {
    if (load_check_inputs(c, lay, err) != 0) {
        c->failed = 1;
        return -1;
    }
    if (load_choose_mode(c, filter) != 0) {
        return load_fail_here(c, err, "out of memory for the filter's kernels");
    }
    c->exchange =
        allow_exchange && lay->volume_interleave && lay->members > 1 && c->mode != LOAD_DIRECT;
    int ok = c->exchange ? load_group_prepare(c, lay, rank, budget, err) == 0
                         : load_sizes(c, budget, err) == 0 && load_alloc(c, err) == 0;
    return ok ? 0 : -1;
}

static void load_prepare(load_ctx *c, MPI_Comm comm, const ivr_layout *lay,
                         const filter_spec *filter, size_t budget, int allow_exchange,
                         ivr_err *err) {
    int world_rank, rank, ranks;
    MPI_Comm_rank(MPI_COMM_WORLD, &world_rank);
    MPI_Comm_rank(comm, &rank);
    MPI_Comm_size(comm, &ranks);
    if (ranks != lay->ranks) {
        load_fail_here(c, err, "internal error: the communicator is not the layout's");
        return;
    }
    if (inject_failure("load", world_rank, err) != 0) {
        c->failed = 1;
        return;
    }
    if (load_plan(c, lay, rank, filter, budget, allow_exchange, err) == 0) {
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
    /* OMPIO's two-phase aggregators buffer 32 MiB each by default, twice
     * S/N for 512^3 on 8 ranks; 1 MiB keeps a rank's peak near S/N (4
     * MiB cost 4 MB more on an aggregator and loaded no faster). */
    setenv("OMPI_MCA_io_ompio_bytes_per_agg", LOAD_AGGREGATOR_BYTES, 0);
#endif
}

/* The rounds of reads (and exchanges), then the collective close. */
static void load_stream(load_ctx *c, MPI_Comm comm, int rounds, ivr_err *err) {
    double t0 = ivr_now();
    load_file_size(c, err);
    c->st.read_seconds += ivr_now() - t0;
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
    t0 = ivr_now();
    MPI_File_close(&c->file);
    c->st.read_seconds += ivr_now() - t0;
    if (c->exchange) {
        load_group_verdict(c, comm, err);
        MPI_Comm_free(&c->g.comm);
    }
    if (!c->failed && c->rows_done != (size_t)c->hdims[1] * (size_t)c->hdims[2]) {
        load_fail_here(c, err, "internal error: not every held plane was filled");
    }
}

static int load_run(MPI_Comm comm, const ivr_volume_info *info, const ivr_layout *lay,
                    const ivr_member *member, const filter_spec *filter, size_t slab_budget,
                    int allow_exchange, void **voxels_out, load_stats *stats, ivr_err *err) {
    load_ctx c;
    load_init_ctx(&c, info, member);
    *voxels_out = NULL;
    load_prepare(&c, comm, lay, filter, slab_budget, allow_exchange, err);
    double t0 = ivr_now();
    load_open(&c, comm, err);
    c.st.read_seconds += ivr_now() - t0;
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
                     const ivr_member *member, const filter_spec *filter, size_t slab_budget,
                     void **voxels_out, load_stats *stats, ivr_err *err) {
    return load_run(comm, info, lay, member, filter, slab_budget, 1, voxels_out, stats, err);
}

int load_member_own(MPI_Comm comm, const ivr_volume_info *info, const ivr_layout *lay,
                    const ivr_member *member, const filter_spec *filter, size_t slab_budget,
                    void **voxels_out, load_stats *stats, ivr_err *err) {
    return load_run(comm, info, lay, member, filter, slab_budget, 0, voxels_out, stats, err);
}

int load_member(MPI_Comm comm, const ivr_volume_info *info, const ivr_layout *lay,
                const ivr_member *member, const filter_spec *filter, void **voxels_out,
                load_stats *stats, ivr_err *err) {
    return load_member_slab(comm, info, lay, member, filter, LOAD_SLAB_BYTES, voxels_out, stats,
                            err);
}

/* The collective buffer of one MPI-IO aggregator: Open MPI's OMPIO
 * io_ompio_bytes_per_agg as ivr or the user set it, else ROMIO's default
 * cb_buffer_size (16 MiB). */
static size_t load_aggregator_bytes(void) {
#ifdef OPEN_MPI
    const char *text = getenv("OMPI_MCA_io_ompio_bytes_per_agg");
    char *end = NULL;
    long long v = text ? strtoll(text, &end, 10) : 0;
    if (text && end != text && *end == 0 && v > 0) {
        return (size_t)v;
    }
    return (size_t)32 << 20; /* OMPIO's own default */
#else
    return (size_t)16 << 20;
#endif
}

int load_model(const ivr_volume_info *info, const ivr_layout *lay, int rank, int filter_kind,
               load_memory *out, ivr_err *err) {
    ivr_member member;
    layout_member(lay, layout_group_of(lay, rank), layout_local_of(lay, rank), &member);
    filter_spec filter;
    filter_plain(filter_kind, &filter); /* the kind alone sizes the buffers */
    load_ctx c;
    load_init_ctx(&c, info, &member);
    c.sizing = 1;
    int rc = load_plan(&c, lay, rank, &filter, LOAD_SLAB_BYTES, 1, err);
    if (rc == 0) {
        out->held = c.held_bytes;
        out->staging = c.slab_bytes;
        /* An aggregator's buffer holds at most what all ranks read at once. */
        size_t agg = load_aggregator_bytes();
        size_t all = (size_t)c.slab_planes * c.plane_raw * (size_t)lay->ranks;
        out->read_rows = c.slab_planes * c.rdims[1];
        out->mpi_io = 2 * (all < agg ? all : agg) + (size_t)out->read_rows * LOAD_MPIIO_ROW_BYTES;
    }
    load_release(&c);
    return rc;
}

int load_check_share(const ivr_member *member, ivr_voxel_type type, double limit, const char *what,
                     int rank, int ranks, int volume_interleave, ivr_err *err) {
    double bytes = (double)member->held_voxels * (double)voxel_type_size(voxel_memory_type(type));
    if (bytes <= limit)
        return 0;
    /* Shares shrink about as 1/N: the first N whose share fits. */
    double need = ceil(bytes * ranks / limit);
    return ivr_fail(err,
                    "rank %d would hold %.0f bytes of volume, more than the %s (%.0f bytes): "
                    "about %.0f ranks would fit%s",
                    rank, bytes, what, limit, need,
                    volume_interleave ? "" : " (or turn --volume-interleave on)");
}
