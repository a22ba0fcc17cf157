/* The load stage's preparation (load_internal.h): purely local, so a
 * failure here cannot desynchronise the ranks: the inputs checked, the
 * member's box, the filter's kernels and channels, the mode, the slab and
 * every buffer sized and allocated.
 * Of load_ctx it writes the plan: mode, filter channels and kernels, strides,
 * read box and held sizes, taps, the z pass and every buffer. */
#include "load/load_internal.h"

const load_channel load_sum_channels[1] = {{LOAD_SUM, 0, LOAD_VALUE}};
const load_channel load_opacity_channels[LOAD_MAX_CHANNELS] = {
    {LOAD_SUM, 1, LOAD_TENT_KERNEL}, {LOAD_MIN, 0, 0}, {LOAD_MAX, 0, 0}, {LOAD_SUM, 0, LOAD_VALUE}};
const load_channel load_lsq_channels[3] = {
    {LOAD_SUM, 0, LOAD_VALUE}, {LOAD_MIN, 0, 0}, {LOAD_MAX, 0, 0}};

int load_check_inputs(load_ctx *c, const ivr_layout *lay, ivr_err *err) {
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
ivr_box3i load_member_box(const ivr_member *m, load_mode mode, const int reach[3],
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
            filter_lsq_weights(s, w + s);
            c->kern[a][LOAD_VALUE] = (load_kernel){w + s, 2 * s - 1, LOAD_VALUE};
        }
        c->reach[a] = c->kern[a][LOAD_VALUE].reach;
        w += 3 * (size_t)s;
    }
    return 0;
}

int load_choose_mode(load_ctx *c, const filter_spec *filter) {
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
size_t load_slab_cap(const load_ctx *c, size_t budget) {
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

int load_sizes(load_ctx *c, size_t budget, ivr_err *err) {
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

/* The taps of member m's held points along axis a (every voxel within the
 * axis's reach), relative to rel_lo, with each kernel's weight sum. */
void load_axis_taps(const load_ctx *c, const ivr_member *m, int a, int rel_lo, load_taps *t) {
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

/* malloc that counts what it takes towards the slab (streaming) bytes. */
void *load_alloc_slab(load_ctx *c, size_t bytes, int *ovf) {
    if (*ovf) {
        return NULL;
    }
    c->slab_bytes += bytes;
    return malloc(bytes ? bytes : 1);
}

/* A streaming buffer (slab, filter work space, accumulators, send buffer):
 * counted like the others; when only sizing (load_model), not allocated. */
void *load_alloc_buffer(load_ctx *c, size_t bytes, int *ovf) {
    if (*ovf) {
        return NULL;
    }
    c->slab_bytes += bytes;
    return c->sizing ? NULL : malloc(bytes ? bytes : 1);
}

/* Whether a buffer that should exist is missing (never when sizing). */
int load_missing(const load_ctx *c, const void *p) {
    return !c->sizing && !p;
}

/* The same, zeroed. */
void *load_alloc_zero(load_ctx *c, size_t count, size_t size, int *ovf) {
    void *p = load_alloc_slab(c, load_mul(count, size, ovf), ovf);
    if (p) {
        memset(p, 0, count * size);
    }
    return p;
}

int load_fail_slab_memory(load_ctx *c, ivr_err *err) {
    c->failed = 1;
    return ivr_fail(err, "%s: out of memory for %zu bytes of slab buffers (%d planes of %zu bytes)",
                    c->info->data_path, c->slab_bytes, c->slab_planes, c->plane_raw);
}

/* Page-aligned: a CPU device renders from these bytes in place (render.h:
 * render_create), on huge pages when large (host/base/hugepage.h). */
int load_alloc_out(load_ctx *c, ivr_err *err) {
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

/* The extinction row of the opacity filter (nothing for the tent). */
int load_alloc_srow(load_ctx *c, int *ovf) {
    if (c->filter->kind != FILTER_OPACITY) {
        return 0;
    }
    c->srow = load_alloc_buffer(c, load_mul((size_t)c->rdims[0], sizeof(float), ovf), ovf);
    return load_missing(c, c->srow);
}

/* Accumulator slots (one or two held planes, each a plane per channel),
 * cleared to each channel's start. Returns 1 when they are missing. */
int load_alloc_acc(load_ctx *c, load_zpass *z, int *ovf) {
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

int load_alloc(load_ctx *c, ivr_err *err) {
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
