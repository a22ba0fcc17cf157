/* The group exchange's plan (load.h: the group exchange): every member
 * derives the same bands of rows, reads and lattices from the layout alone.
 * Of load_ctx it writes the group (c->g: members, lines, bands, z passes,
 * buffers) and narrows the read box, its row and plane sizes and the slab to
 * the group's. */
#include "load/load_internal.h"

/* Held plane k of member m: its centre, and the last read plane it needs
 * (relative to the read box). */
int load_group_centre(const load_ctx *c, int m, int k) {
    const ivr_member *mm = &c->g.mem[m];
    return mm->first_voxel[2] + mm->stride[2] * k - c->rbox.lo[2];
}

int load_group_last(const load_ctx *c, int m, int k) {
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
int load_group_rows(const load_group *g, int p, int oy, int *j0) {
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
int load_group_reads(const load_group *g, int p) {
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
int load_group_prepare(load_ctx *c, const ivr_layout *lay, int rank, size_t budget, ivr_err *err) {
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
int load_make_types(load_ctx *c, ivr_err *err) {
    int ok = MPI_Type_contiguous((int)c->fsize, MPI_BYTE, &c->elem_type) == MPI_SUCCESS &&
             MPI_Type_contiguous((int)c->row_raw, MPI_BYTE, &c->row_type) == MPI_SUCCESS &&
             MPI_Type_commit(&c->row_type) == MPI_SUCCESS;
    return ok ? 0 : load_fail_here(c, err, "cannot build the MPI-IO file view types");
}

void load_free_type(MPI_Datatype *t) {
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

void load_release(load_ctx *c) {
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
