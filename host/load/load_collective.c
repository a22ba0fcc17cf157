/* The load stage's agreement after the source's open: every rank calls it
 * once. Of load_ctx it writes the slab planes and the group's rounds, the
 * failed flag when a step fails, and closes the source when it must. */
#include "load/load_internal.h"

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
            c->src->close(c);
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
