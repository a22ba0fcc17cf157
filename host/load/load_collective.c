/* The load stage's collective steps: every rank calls each the same
 * number of times (open, agreement, the slab's file view, the file size).
 * Of load_ctx it writes the file handle and view, the slab planes and the
 * group's rounds, and the failed flag when a step fails. */
#include "load/load_internal.h"

void load_open(load_ctx *c, MPI_Comm comm, ivr_err *err) {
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
int load_agree(load_ctx *c, MPI_Comm comm, int *rounds, ivr_err *err) {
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

/* Collective: the file view of one slab, read planes z0 .. z0 + nz - 1
 * (relative) of the read box inside the whole volume (C order, z slowest),
 * after the data offset; reads go by read rows. One view per slab, not one
 * for the whole box, because MPI-IO flattens a view into one entry per
 * contiguous run (a row here) and keeps the list until the next view: per
 * slab it stays proportional to the slab (docs/design.md: Memory). A rank
 * with nothing to read in the round (nz = 0) still takes part, with a
 * one-plane view it does not read. Every rank calls it, whatever happened
 * before; a failure is recorded, not returned early. */
void load_view_slab(load_ctx *c, int z0, int nz, ivr_err *err) {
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
void load_file_size(load_ctx *c, ivr_err *err) {
    int rs = MPI_File_get_size(c->file, &c->file_size);
    if (rs != MPI_SUCCESS && !c->failed) {
        load_fail_here(c, err, "cannot get the file's size");
    }
}
