/* The load stage's private parts (load.h is its contract): the types of
 * the context every file of the stage shares, and the functions they call
 * across files. Private to the load folder. */
#ifndef IVR_LOAD_INTERNAL_H
#define IVR_LOAD_INTERNAL_H

#include "load/load.h"

#include <limits.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "base/clock.h"
#include "plan/filter.h"
#include "base/geometry.h"
#include "base/hugepage.h"
#include "base/inject.h"

#include "load/load.h"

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

extern const load_channel load_sum_channels[1];

extern const load_channel load_opacity_channels[LOAD_MAX_CHANNELS];

extern const load_channel load_lsq_channels[3];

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

typedef struct load_ctx load_ctx;

/* Where the load's voxels come from (load_source_mpiio.c: the raw data of a
 * NRRD volume; load_source_hdf5.c: an HDF5 dataset; load_source_memory.c:
 * the library caller's blocks, redistributed). All four are called by
 * every rank, in this order, whatever happened before; a failure is recorded
 * in the context (failed, and err), never returned early:
 *   open:  collective; sets opened when this rank's open succeeded;
 *   begin: after the ranks agreed that everyone opened;
 *   read:  read planes z0 .. z0 + nz - 1 (relative) of the read box rbox
 *          into buf, x fastest, in info->type as the file's bytes would be
 *          (load_to_memory converts); nz = 0 takes part and reads nothing.
 *          Counts st.bytes_read; returns 1 if the planes arrived;
 *   close: collective; clears opened.
 * The plan, filters, exchange and statistics do not depend on the source. */
typedef struct {
    const char *name;
    void (*open)(load_ctx *c, MPI_Comm comm, ivr_err *err);
    void (*begin)(load_ctx *c, ivr_err *err);
    int (*read)(load_ctx *c, int z0, int nz, unsigned char *buf, ivr_err *err);
    void (*close)(load_ctx *c);
} load_source;

extern const load_source load_source_mpiio, load_source_hdf5, load_source_memory;

/* One rank's load: what it reads, what it keeps, its buffers and handles. */
struct load_ctx {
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
    int collective; /* the reads: collective or independent (--read; set by open) */
    int failed;     /* this rank's err holds a message */
    load_stats st;
    const load_source *src;
    struct load_hdf5 *h5;    /* the HDF5 source's handles */
    struct load_memory *mem; /* the in-memory source's plan */
};

/* a * b, or 0 and *ovf set when it does not fit a size_t. */
static inline size_t load_mul(size_t a, size_t b, int *ovf) {
    size_t r;
    if (__builtin_mul_overflow(a, b, &r)) {
        *ovf = 1;
        return 0;
    }
    return r;
}

static inline size_t load_add(size_t a, size_t b, int *ovf) {
    size_t r;
    if (__builtin_add_overflow(a, b, &r)) {
        *ovf = 1;
        return 0;
    }
    return r;
}

/* Collective over comm: whether the reads of a file are collective, by
 * --read (volume.h: ivr_read_mode); auto: collective when comm spans more
 * than one node. */
int load_reads_collective(ivr_read_mode mode, MPI_Comm comm);

static inline int load_fail_here(load_ctx *c, ivr_err *err, const char *what) {
    c->failed = 1;
    return ivr_fail(err, "%s: %s", c->info->data_path, what);
}

/* Kernel k's weight at distance d, 0 beyond its reach. */
static inline float load_weight(const load_kernel *k, int d) {
    return d <= k->reach ? k->w[d] : 0.0f;
}

#define LOAD_AGGREGATOR_BYTES "1048576"

/* The smaller (LOAD_MIN) or larger of acc and x; acc is kept on ties and
 * when either is NaN, so every path that meets the taps in the same order
 * gives the same float. */
static inline float load_extreme(load_op op, float acc, float x) {
    return op == LOAD_MIN ? (x < acc ? x : acc) : (x > acc ? x : acc);
}

/* The taps of the tent's footprint (|d| < s) among t's: lo .. hi. */
static inline void load_footprint(const load_taps *t, int s, int *lo, int *hi) {
    int last = t->first + t->count - 1;
    *lo = t->centre - (s - 1) > t->first ? t->centre - (s - 1) : t->first;
    *hi = t->centre + (s - 1) < last ? t->centre + (s - 1) : last;
}

/* The z pass of one source plane q (relative to the read box), whose
 * Y-filtered rows come in order j = 0 .. held y - 1. */
typedef struct {
    int q, nk;
    int ks[4], ds[4]; /* held planes and their distances |q - centre| */
} load_zstep;

/* Across the stage's files. */
int load_check_inputs(load_ctx *c, const ivr_layout *lay, ivr_err *err);
ivr_box3i load_member_box(const ivr_member *m, load_mode mode, const int reach[3],
                          const int dims[3]);
int load_choose_mode(load_ctx *c, const filter_spec *filter);
size_t load_slab_cap(const load_ctx *c, size_t budget);
int load_sizes(load_ctx *c, size_t budget, ivr_err *err);
void load_axis_taps(const load_ctx *c, const ivr_member *m, int a, int rel_lo, load_taps *t);
void *load_alloc_slab(load_ctx *c, size_t bytes, int *ovf);
void *load_alloc_buffer(load_ctx *c, size_t bytes, int *ovf);
int load_missing(const load_ctx *c, const void *p);
void *load_alloc_zero(load_ctx *c, size_t count, size_t size, int *ovf);
int load_fail_slab_memory(load_ctx *c, ivr_err *err);
int load_alloc_out(load_ctx *c, ivr_err *err);
int load_alloc_srow(load_ctx *c, int *ovf);
int load_alloc_acc(load_ctx *c, load_zpass *z, int *ovf);
int load_alloc(load_ctx *c, ivr_err *err);
int load_group_centre(const load_ctx *c, int m, int k);
int load_group_last(const load_ctx *c, int m, int k);
int load_group_rows(const load_group *g, int p, int oy, int *j0);
int load_group_reads(const load_group *g, int p);
int load_group_prepare(load_ctx *c, const ivr_layout *lay, int rank, size_t budget, ivr_err *err);
int load_make_types(load_ctx *c, ivr_err *err);
void load_free_type(MPI_Datatype *t);
void load_release(load_ctx *c);
int load_agree(load_ctx *c, MPI_Comm comm, int *rounds, ivr_err *err);
void load_to_memory(const load_ctx *c, const void *raw, void *dst, size_t n);
float load_point(const float *v, size_t step, const load_taps *t, const load_kernel *kern, int s,
                 const load_channel *ch);
void load_row_input(load_ctx *c, const unsigned char *raw);
const float *load_input(const load_ctx *c, int k);
void load_clear_slot(const load_zpass *z, float *slot);
void load_z_store(load_ctx *c, const load_zpass *z, int k, unsigned char *dst);
load_zstep load_z_begin(const load_zpass *z, int q);
void load_z_row(const load_zpass *z, const load_zstep *st, int j, const float *yrow,
                size_t ystride);
int load_z_done(const load_zpass *z, const load_zstep *st, int n);
void load_process_slab(load_ctx *c, int z0, int nz, unsigned char *buf);
int load_group_share(const load_ctx *c, int p, int r, int *z0);
void load_group_exchange(load_ctx *c, int r, int z0, int nz);

#endif
