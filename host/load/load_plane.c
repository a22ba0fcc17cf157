/* The load stage's per-plane work: voxels to the memory type, the
 * filter passes along x, y and z over one member's lattice, the store.
 * Of load_ctx it writes the row buffers (frow, srow), the result (out) and
 * the rows finished. */
#include "load/load_internal.h"

/* Raw voxels into the memory type, with the missing ones (NaN, --fill)
 * replaced by the reserved value (docs/design.md: Missing values). */
void load_to_memory(const load_ctx *c, const void *raw, void *dst, size_t n) {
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

/* One pass of channel ch at one held point, taps ascending (kern: the axis's
 * kernels, s its stride). */
float load_point(const float *v, size_t step, const load_taps *t, const load_kernel *kern, int s,
                 const load_channel *ch) {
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
void load_row_input(load_ctx *c, const unsigned char *raw) {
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
const float *load_input(const load_ctx *c, int k) {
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
void load_clear_slot(const load_zpass *z, float *slot) {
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

/* The opacity filter's candidate of every point of a finished slot: the
 * extinction's tent mean into the first channel, the fit clamped to the
 * extremes into the fourth. Divisions and clamps only, so it vectorises. */
LOAD_WIDE static void load_choose_inputs(const load_zpass *z, int k, float *slot) {
    const float *lo = slot + z->plane, *hi = lo + z->plane;
    float *fit = slot + 3 * z->plane, wsum = load_z_wsum(z, k, &z->chan[0]);
    float fsum = load_z_wsum(z, k, &z->chan[3]);
    for (size_t i = 0; i < z->plane; i++) {
        float v = fit[i] / fsum;
        fit[i] = v < lo[i] ? lo[i] : v > hi[i] ? hi[i] : v;
        slot[i] /= wsum;
    }
}

/* 8-bit voxels: most points keep their rounded fit (filter_keeps_direct),
 * decided for the whole plane with selects, so it vectorises: a kept point's
 * value goes to the first channel and its fit is marked -1; the others keep
 * their extinction mean and fit. The fit lies between the extremes of 8-bit
 * voxels, so filter_round_clamp is the rounding alone (half away from zero;
 * an added 0 or 1, since a select of t + 1 would not vectorise). */
LOAD_WIDE static void load_keep_direct(const filter_spec *f, float *restrict slot,
                                       float *restrict fit, size_t n) {
    const float *keep_lo = f->keep[0], *keep_hi = f->keep[1];
    float length = f->length;
    for (size_t i = 0; i < n; i++) {
        float value = fit[i], sigma_mean = slot[i];
        float t = (float)(int)value, stored = t + (float)(value - t >= 0.5f);
        float prod = length * sigma_mean;
        int v = (int)stored, keep = (prod >= keep_lo[v]) & (prod <= keep_hi[v]);
        slot[i] = keep ? stored : sigma_mean;
        fit[i] = keep ? -1.0f : value;
    }
}

/* The opacity filter's value of every point of a finished slot, into its
 * first channel: the tent of the extinction, the extremes, the own value. */
static void load_choose_values(const load_ctx *c, const load_zpass *z, int k, float *slot) {
    const float *lo = slot + z->plane, *hi = lo + z->plane;
    float *fit = slot + 3 * z->plane;
    const filter_spec *f = c->filter;
    load_choose_inputs(z, k, slot);
    if (f->keep_direct) {
        load_keep_direct(f, slot, fit, z->plane);
    }
    for (size_t i = 0; i < z->plane; i++) {
        if (!f->keep_direct || fit[i] >= 0.0f) {
            slot[i] = filter_choose(f, slot[i], lo[i], hi[i], fit[i]);
        }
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
void load_z_store(load_ctx *c, const load_zpass *z, int k, unsigned char *dst) {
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

/* Source plane q feeds held planes k with |q - centre_k| <= reach: with the
 * tent (reach s - 1) at most two, floor((q - centre_0) / s) and the next;
 * with lsq's kernel (2 s - 1) at most four, from the one before. Ascending q
 * keeps each held point's z sum in ascending order. */
load_zstep load_z_begin(const load_zpass *z, int q) {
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
static inline __attribute__((always_inline)) void
load_z_channel(const load_zpass *z, const load_channel *ch, int d, const float *yrow, float *acc) {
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
LOAD_WIDE void load_z_row(const load_zpass *z, const load_zstep *st, int j, const float *yrow,
                          size_t ystride) {
    for (int n = 0; n < st->nk; n++) {
        float *slot = load_slot(z, st->ks[n]) + (size_t)j * z->hx;
        for (int k = 0; k < z->channels; k++) {
            load_z_channel(z, &z->chan[k], st->ds[n], yrow + (size_t)k * ystride,
                           slot + (size_t)k * z->plane);
        }
    }
}

int load_z_done(const load_zpass *z, const load_zstep *st, int n) {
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
void load_process_slab(load_ctx *c, int z0, int nz, unsigned char *buf) {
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
