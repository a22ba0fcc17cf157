/* The load stage: MPI-IO reads of a member's source box in z-slabs, tent
 * filter and subsampling plane by plane (see load.h for the contract). */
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
 * the source box: first .. first + count - 1, the point itself at centre. */
typedef struct {
    int first, count, centre;
    float wsum; /* sum of the weights stride - |d|: exact, small integers */
} load_taps;

/* One rank's load: what it reads, what it keeps, its buffers and handles. */
typedef struct {
    const ivr_volume_info *info;
    const ivr_member *member;
    load_mode mode;
    ivr_voxel_type mtype;
    size_t fsize, msize; /* bytes per voxel in the file, in memory */
    int swap;
    int stride[3];
    ivr_box3i src;                  /* source voxels read from the file */
    int sdims[3], hdims[3];         /* source box and held lattice sizes */
    size_t row_raw, plane_raw;      /* raw bytes of one source row, one source plane */
    size_t held_plane;              /* held voxels per held z-plane */
    int slab_planes, rounds;        /* source planes per slab, slabs of this rank */
    int planes_done;                /* held planes finished */
    load_taps *taps[3];             /* LOAD_TENT: per held point per axis */
    unsigned char *out, *raw, *row; /* result, raw slab, one source row in memory type */
    float *frow, *xplane, *yrow, *acc;
    size_t held_bytes, slab_bytes;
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

/* Filtering needs each lattice point's tent footprint (the layout's source
 * box); otherwise the lattice points alone, first .. last. */
static void load_choose_mode(load_ctx *c, int tent_filter) {
    const ivr_member *m = c->member;
    int strided = 0, same_size = c->fsize == c->msize;
    for (int a = 0; a < 3; a++) {
        c->stride[a] = m->stride[a];
        c->hdims[a] = m->held_dims[a];
        strided |= m->stride[a] > 1;
    }
    c->mode = strided && tent_filter ? LOAD_TENT : !strided && same_size ? LOAD_DIRECT : LOAD_PICK;
    for (int a = 0; a < 3; a++) {
        if (c->mode == LOAD_TENT) {
            c->src.lo[a] = m->source.lo[a];
            c->src.hi[a] = m->source.hi[a];
        } else {
            c->src.lo[a] = m->first_voxel[a];
            c->src.hi[a] = m->first_voxel[a] + m->stride[a] * (m->held_dims[a] - 1) + 1;
        }
        c->sdims[a] = c->src.hi[a] - c->src.lo[a];
    }
}

/* Slabs of whole source planes: at most `budget` raw bytes and, when the
 * slab is a buffer of its own, at most a quarter of the held bytes, so that
 * it never dominates a rank's memory (nor is the whole source box); never
 * less than one plane. A direct read lands in the result, so only the
 * budget (the size of one read) applies. A read's row count fits an int. */
static void load_choose_slab(load_ctx *c, size_t budget) {
    size_t cap = budget;
    if (c->mode != LOAD_DIRECT && c->held_bytes / 4 < cap) {
        cap = c->held_bytes / 4;
    }
    size_t planes = cap / c->plane_raw;
    size_t max_planes = (size_t)INT_MAX / (size_t)c->sdims[1];
    if (planes > max_planes) {
        planes = max_planes;
    }
    if (planes > (size_t)c->sdims[2]) {
        planes = (size_t)c->sdims[2];
    }
    c->slab_planes = planes < 1 ? 1 : (int)planes;
    c->rounds = (c->sdims[2] + c->slab_planes - 1) / c->slab_planes;
}

static int load_sizes(load_ctx *c, size_t budget, ivr_err *err) {
    int ovf = 0;
    c->row_raw = load_mul((size_t)c->sdims[0], c->fsize, &ovf);
    c->plane_raw = load_mul(c->row_raw, (size_t)c->sdims[1], &ovf);
    c->held_plane = load_mul((size_t)c->hdims[0], (size_t)c->hdims[1], &ovf);
    c->held_bytes = load_mul(load_mul(c->held_plane, (size_t)c->hdims[2], &ovf), c->msize, &ovf);
    if (ovf || c->row_raw > (size_t)INT_MAX) {
        return load_fail_here(c, err, "the member's voxels do not fit in memory sizes");
    }
    load_choose_slab(c, budget);
    return 0;
}

static void load_axis_taps(load_ctx *c, int a, load_taps *t) {
    int s = c->stride[a], n = c->info->dims[a];
    for (int j = 0; j < c->hdims[a]; j++) {
        int p = c->member->first_voxel[a] + s * j;
        int lo = p - (s - 1) < 0 ? 0 : p - (s - 1);
        int hi = p + (s - 1) > n - 1 ? n - 1 : p + (s - 1);
        t[j].first = lo - c->src.lo[a];
        t[j].count = hi - lo + 1;
        t[j].centre = p - c->src.lo[a];
        t[j].wsum = 0.0f;
        for (int q = lo; q <= hi; q++) {
            t[j].wsum += (float)(s - abs(q - p));
        }
    }
}

#define LOAD_ALIGN 4096
#define LOAD_AGGREGATOR_BYTES "4194304"

/* malloc that counts what it takes towards the slab (streaming) bytes. */
static void *load_alloc_slab(load_ctx *c, size_t bytes, int *ovf) {
    if (*ovf) {
        return NULL;
    }
    c->slab_bytes += bytes;
    return malloc(bytes ? bytes : 1);
}

static int load_alloc(load_ctx *c, ivr_err *err) {
    int ovf = 0, tent = c->mode == LOAD_TENT;
    size_t fl = sizeof(float), hx = (size_t)c->hdims[0];
    /* Page-aligned: a CPU device renders from these bytes in place
     * (render.h: render_create). */
    void *out = NULL;
    c->out = posix_memalign(&out, LOAD_ALIGN, c->held_bytes ? c->held_bytes : 1) == 0 ? out : NULL;
    if (!c->out) {
        c->failed = 1;
        return ivr_fail(err, "%s: out of memory for %zu bytes of held voxels", c->info->data_path,
                        c->held_bytes);
    }
    int need_raw = c->mode != LOAD_DIRECT;
    size_t raw = need_raw ? load_mul((size_t)c->slab_planes, c->plane_raw, &ovf) : 0;
    size_t acc_planes = c->stride[2] > 1 ? 2 : 1;
    c->raw = need_raw ? load_alloc_slab(c, raw, &ovf) : NULL;
    c->row =
        need_raw ? load_alloc_slab(c, load_mul((size_t)c->sdims[0], c->msize, &ovf), &ovf) : NULL;
    int bad = (need_raw && (!c->raw || !c->row)) || ovf;
    if (tent) {
        c->frow = load_alloc_slab(c, load_mul((size_t)c->sdims[0], fl, &ovf), &ovf);
        c->xplane =
            load_alloc_slab(c, load_mul(load_mul((size_t)c->sdims[1], hx, &ovf), fl, &ovf), &ovf);
        c->yrow = load_alloc_slab(c, hx * fl, &ovf);
        c->acc =
            load_alloc_slab(c, load_mul(load_mul(c->held_plane, acc_planes, &ovf), fl, &ovf), &ovf);
        bad |= !c->frow || !c->xplane || !c->yrow || !c->acc || ovf;
        for (int a = 0; a < 3 && !bad; a++) {
            c->taps[a] = load_alloc_slab(c, (size_t)c->hdims[a] * sizeof(load_taps), &ovf);
            bad |= !c->taps[a];
            if (c->taps[a]) {
                load_axis_taps(c, a, c->taps[a]);
            }
        }
    }
    if (bad) {
        c->failed = 1;
        return ivr_fail(err,
                        "%s: out of memory for %zu bytes of slab buffers (%d planes of %zu bytes)",
                        c->info->data_path, c->slab_bytes, c->slab_planes, c->plane_raw);
    }
    if (tent) {
        memset(c->acc, 0, c->held_plane * acc_planes * fl);
    }
    return 0;
}

/* The file view: the source box inside the whole volume (C order, z
 * slowest), after the data offset; reads go by source rows. */
static int load_make_types(load_ctx *c, ivr_err *err) {
    const int *d = c->info->dims;
    int sizes[3] = {d[2], d[1], d[0]};
    int sub[3] = {c->sdims[2], c->sdims[1], c->sdims[0]};
    int starts[3] = {c->src.lo[2], c->src.lo[1], c->src.lo[0]};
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

/* One Allreduce: did any rank fail (and which), did every rank open the
 * file, and the most slabs any rank reads (the rounds everyone takes). */
static int load_agree(load_ctx *c, MPI_Comm comm, int *rounds, ivr_err *err) {
    int rank = 0;
    MPI_Comm_rank(comm, &rank);
    int mine[3] = {c->failed ? rank : -1, !c->opened, c->rounds}, all[3];
    MPI_Allreduce(mine, all, 3, MPI_INT, MPI_MAX, comm);
    *rounds = all[2];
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
    return all[0] >= 0 ? -1 : 0;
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

/* One raw source row as float in c->frow. */
static void load_row_float(load_ctx *c, const unsigned char *raw) {
    size_t n = (size_t)c->sdims[0];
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

/* x pass over every source row of the plane into c->xplane (rows x held x). */
static void load_tent_x(load_ctx *c, const unsigned char *plane) {
    int hx = c->hdims[0];
    for (int y = 0; y < c->sdims[1]; y++) {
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

/* Source plane q (relative) feeds held planes k with |q - centre_k| <
 * stride: at most two, floor((q - centre_0) / s) and the next. Ascending q
 * keeps each held point's z sum in ascending order. Two accumulator slots
 * (k & 1) suffice: k and k + 2 never share a source plane. */
static void load_tent_plane(load_ctx *c, int q, const unsigned char *plane) {
    int s = c->stride[2], hx = c->hdims[0], hy = c->hdims[1], hz = c->hdims[2];
    int ks[2], ws[2], nk = 0;
    int k0 = load_floor_div(q - c->taps[2][0].centre, s);
    for (int k = k0; k <= k0 + 1; k++) {
        if (k >= 0 && k < hz && abs(q - c->taps[2][k].centre) < s) {
            ks[nk] = k;
            ws[nk++] = s - abs(q - c->taps[2][k].centre);
        }
    }
    load_tent_x(c, plane);
    for (int j = 0; j < hy; j++) {
        for (int i = 0; i < hx; i++) {
            c->yrow[i] = load_tent(c->xplane + i, (size_t)hx, &c->taps[1][j], c->stride[1]);
        }
        for (int n = 0; n < nk; n++) {
            float w = (float)ws[n];
            float *acc = load_slot(c, ks[n]) + (size_t)j * hx;
            for (int i = 0; i < hx; i++) {
                float prod = w * c->yrow[i];
                acc[i] += prod;
            }
        }
    }
    for (int n = 0; n < nk; n++) {
        const load_taps *t = &c->taps[2][ks[n]];
        if (q == t->first + t->count - 1) {
            load_finish_plane(c, ks[n], load_slot(c, ks[n]));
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
            voxels_to_memory(c->info->type, raw, dst, (size_t)hx, c->swap);
            continue;
        }
        voxels_to_memory(c->info->type, raw, c->row, (size_t)c->sdims[0], c->swap);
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

/* Bytes from the start of the file to the end of source planes up to z
 * (relative): the last voxel they need is the box's corner in plane z. */
static long long load_end_byte(const load_ctx *c, int z) {
    const int *d = c->info->dims;
    long long idx =
        ((long long)(c->src.lo[2] + z) * d[1] + (c->src.hi[1] - 1)) * d[0] + (c->src.hi[0] - 1);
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
             c->info->data_path, c->src.lo[2] + z0, c->src.lo[2] + z0 + nz - 1, need, c->file_size);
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

/* Round r of the collective reads: this rank's slab r, or nothing once it
 * has read all its planes or failed. */
static void load_round(load_ctx *c, int r, ivr_err *err) {
    int z0 = r * c->slab_planes;
    int nz = c->failed || z0 >= c->sdims[2] ? 0 : c->sdims[2] - z0;
    nz = nz > c->slab_planes ? c->slab_planes : nz;
    nz = nz > 0 ? load_check_end(c, z0, nz, err) : 0;
    unsigned char *buf = c->mode != LOAD_DIRECT ? c->raw
                         : nz > 0               ? c->out + (size_t)z0 * c->plane_raw
                                                : c->out;
    int rows = nz * c->sdims[1];
    MPI_Status status;
    double t0 = MPI_Wtime();
    int rc = MPI_File_read_all(c->file, buf, rows, c->row_type, &status);
    c->st.read_seconds += MPI_Wtime() - t0;
    if (nz == 0 || load_check_read(c, rc, &status, (size_t)rows * c->row_raw, err) != 0) {
        return;
    }
    c->st.slabs++;
    double t1 = MPI_Wtime();
    load_process_slab(c, z0, nz, buf);
    c->st.filter_seconds += MPI_Wtime() - t1;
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
}

static void load_prepare(load_ctx *c, const ivr_layout *lay, int tent_filter, size_t budget,
                         ivr_err *err) {
    int rank;
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    if (load_check_inputs(c, lay, err) != 0 || inject_failure("load", rank, err) != 0) {
        c->failed = 1;
        return;
    }
    load_choose_mode(c, tent_filter);
    if (load_sizes(c, budget, err) == 0 && load_alloc(c, err) == 0) {
        load_make_types(c, err);
    }
}

static void load_fill_stats(load_ctx *c, const ivr_member *member, load_stats *stats) {
    c->st.held_bytes = c->held_bytes;
    c->st.slab_bytes = c->slab_bytes;
    c->st.peak_bytes = c->held_bytes + c->slab_bytes;
    c->st.voxels_held = c->failed ? 0 : member->held_voxels;
    c->st.slab_planes = c->slab_planes;
    if (stats) {
        *stats = c->st;
    }
}

void load_before_mpi_init(void) {
#ifdef OPEN_MPI
    setenv("OMPI_MCA_fbtl_posix_read_datasieving", "0", 0);
    /* OMPIO's two-phase aggregators buffer 32 MiB each by default, twice
     * S/N for 512^3 on 8 ranks; 4 MiB keeps a rank's peak near S/N. */
    setenv("OMPI_MCA_io_ompio_bytes_per_agg", LOAD_AGGREGATOR_BYTES, 0);
#endif
}

int load_member_slab(MPI_Comm comm, const ivr_volume_info *info, const ivr_layout *lay,
                     const ivr_member *member, int tent_filter, size_t slab_budget,
                     void **voxels_out, load_stats *stats, ivr_err *err) {
    load_ctx c;
    load_init_ctx(&c, info, member);
    *voxels_out = NULL;
    load_prepare(&c, lay, tent_filter, slab_budget, err);
    double t0 = MPI_Wtime();
    load_open(&c, comm, err);
    c.st.read_seconds += MPI_Wtime() - t0;
    int rounds = 0;
    if (load_agree(&c, comm, &rounds, err) == 0) {
        t0 = MPI_Wtime();
        load_set_view(&c, err);
        c.st.read_seconds += MPI_Wtime() - t0;
        for (int r = 0; r < rounds; r++) {
            load_round(&c, r, err);
        }
        t0 = MPI_Wtime();
        MPI_File_close(&c.file);
        c.st.read_seconds += MPI_Wtime() - t0;
        if (!c.failed && c.planes_done != c.hdims[2]) {
            load_fail_here(&c, err, "internal error: not every held plane was filled");
        }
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

int load_member(MPI_Comm comm, const ivr_volume_info *info, const ivr_layout *lay,
                const ivr_member *member, int tent_filter, void **voxels_out, load_stats *stats,
                ivr_err *err) {
    return load_member_slab(comm, info, lay, member, tent_filter, LOAD_SLAB_BYTES, voxels_out,
                            stats, err);
}
