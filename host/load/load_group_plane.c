/* The group exchange's per-plane work: the same passes over a band of
 * rows for every member lattice, then the held rows packed and exchanged.
 * Of load_ctx it writes the group's per-round buffers (c->g: planes, send and
 * receive), the rows finished and the exchange's statistics. */
#include "load/load_internal.h"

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
int load_group_share(const load_ctx *c, int p, int r, int *z0) {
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
void load_group_exchange(load_ctx *c, int r, int z0, int nz) {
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
