/* The in-memory source of the load stage (load_internal.h: load_source;
 * docs/library.md): the library's callers hold the grid as blocks, one per
 * rank, in their own memory. A read of the round's planes is then a
 * redistribution: every rank tells every other the box it reads this round
 * (an allgather of six ints), and each pair exchanges the intersection of
 * the sender's block and the receiver's box, point to point, described by
 * derived datatypes over the sender's strides and the receiver's slab, so
 * that nothing is copied on either side beyond the slab itself. The plan,
 * the filters, the group exchange and the memory model are the file's: the
 * image is bit for bit the one a file of the same grid gives. Of load_ctx
 * it writes its handles (mem), the opened flag, the bytes read and the
 * failed flag. */
#include "load/load_internal.h"

#include <stdlib.h>

/* A box as MPI moves it: six ints (lo, then hi). */
#define MEMORY_BOX_INTS 6
_Static_assert(sizeof(ivr_box3i) == MEMORY_BOX_INTS * sizeof(int), "a box is six ints");

struct load_memory {
    MPI_Comm comm;
    int rank, ranks;
    ivr_box3i *blocks;   /* every rank's block */
    ivr_box3i *wants;    /* every rank's box this round */
    MPI_Request *reqs;   /* 2 per rank: receives, then sends */
    MPI_Datatype *types; /* 2 per rank, as reqs */
};

size_t load_memory_source_bytes(int ranks) {
    size_t per = 2 * sizeof(ivr_box3i) + 2 * sizeof(MPI_Request) + 2 * sizeof(MPI_Datatype);
    return sizeof(struct load_memory) + (size_t)ranks * per;
}

static void memory_free(load_ctx *c) {
    struct load_memory *m = c->mem;
    if (!m)
        return;
    free(m->blocks);
    free(m->wants);
    free(m->reqs);
    free(m->types);
    free(m);
    c->mem = NULL;
}

static void memory_open(load_ctx *c, MPI_Comm comm, ivr_err *err) {
    int ranks;
    MPI_Comm_size(comm, &ranks);
    struct load_memory *m = c->mem = calloc(1, sizeof *m);
    if (m) {
        m->comm = comm, m->ranks = ranks;
        MPI_Comm_rank(comm, &m->rank);
        m->blocks = malloc(sizeof *m->blocks * (size_t)ranks);
        m->wants = malloc(sizeof *m->wants * (size_t)ranks);
        m->reqs = malloc(sizeof(MPI_Request) * 2 * (size_t)ranks);
        m->types = malloc(sizeof(MPI_Datatype) * 2 * (size_t)ranks);
    }
    int ok = m && m->blocks && m->wants && m->reqs && m->types, all = 0;
    MPI_Allreduce(&ok, &all, 1, MPI_INT, MPI_MIN, comm);
    if (all) /* every rank can take every block: the gather goes ahead */
        MPI_Allgather(&c->info->block.box, MEMORY_BOX_INTS, MPI_INT, m->blocks, MEMORY_BOX_INTS,
                      MPI_INT, comm);
    c->opened = all;
    if (!ok && !c->failed)
        load_fail_here(c, err, "out of memory for the redistribution's plan");
    else if (!all && !c->failed) {
        c->failed = 1;
        ivr_fail(err, "%s: not loaded: another rank ran out of memory", c->info->data_path);
        err->echo = 1;
    }
}

static void memory_begin(load_ctx *c, ivr_err *err) {
    (void)c, (void)err;
}

/* Box `box` (inside `within`) of a strided array whose voxel within.lo is
 * at base: its first byte and a datatype of its voxels. */
static int memory_type(const unsigned char *base, const ivr_box3i *within,
                       const long long stride[3], const ivr_box3i *box, size_t fsize,
                       const unsigned char **first, MPI_Datatype *out) {
    MPI_Datatype t, next;
    if (MPI_Type_contiguous((int)fsize, MPI_BYTE, &t) != MPI_SUCCESS)
        return -1;
    long long offset = 0;
    for (int k = 0; k < 3; k++) {
        offset += (long long)(box->lo[k] - within->lo[k]) * stride[k];
        int rc = MPI_Type_create_hvector(box->hi[k] - box->lo[k], 1, (MPI_Aint)stride[k], t, &next);
        MPI_Type_free(&t);
        if (rc != MPI_SUCCESS)
            return -1;
        t = next;
    }
    *first = base + offset;
    *out = t;
    return MPI_Type_commit(out) == MPI_SUCCESS ? 0 : -1;
}

/* This round's box of this rank's read: planes z0 .. z0 + nz - 1
 * (relative) of its read box, empty when nz < 1. */
static ivr_box3i memory_want(const load_ctx *c, int z0, int nz) {
    ivr_box3i w = c->rbox;
    w.lo[2] = c->rbox.lo[2] + z0;
    w.hi[2] = w.lo[2] + (nz > 0 ? nz : 0);
    return w;
}

/* Posts the receives of this rank's box from every block that meets it
 * and the sends of its block to every box it meets; counts the voxels. */
static int memory_post(load_ctx *c, unsigned char *buf, long long *received, int *posted) {
    struct load_memory *m = c->mem;
    const ivr_box3i *want = &m->wants[m->rank], *mine = &m->blocks[m->rank];
    long long slab_stride[3] = {(long long)c->fsize, (long long)c->row_raw,
                                (long long)c->plane_raw};
    const ivr_memory_block *block = &c->info->block;
    int failed = 0;
    for (int p = 0; p < m->ranks; p++) {
        const unsigned char *at;
        for (int dir = 0; dir < 2; dir++) { /* 0: receive from p, 1: send to p */
            ivr_box3i box = dir ? box_meet(mine, &m->wants[p]) : box_meet(&m->blocks[p], want);
            size_t n = box_voxels(&box);
            if (n == 0)
                continue;
            MPI_Datatype *t = &m->types[*posted];
            int rc = dir ? memory_type(block->data, mine, block->stride, &box, c->fsize, &at, t)
                         : memory_type(buf, want, slab_stride, &box, c->fsize, &at, t);
            if (rc != 0) {
                failed = 1;
                continue;
            }
            MPI_Request *r = &m->reqs[(*posted)++];
            if (dir)
                MPI_Isend(at, 1, *t, p, 0, m->comm, r);
            else
                MPI_Irecv((void *)at, 1, *t, p, 0, m->comm, r);
            *received += dir ? 0 : (long long)n;
        }
    }
    return failed ? -1 : 0;
}

/* Read planes z0 .. z0 + nz - 1 (relative) into buf: collective over the
 * load's communicator, nz = 0 taking part. Returns 1 if they arrived. */
static int memory_read(load_ctx *c, int z0, int nz, unsigned char *buf, ivr_err *err) {
    struct load_memory *m = c->mem;
    nz = c->failed || nz < 0 || z0 < 0 || z0 + nz > c->rdims[2] ? 0 : nz;
    if (!c->opened) /* only after a failure: the verdict stops the load */
        return 0;
    ivr_box3i mine = memory_want(c, z0, nz);
    MPI_Allgather(&mine, MEMORY_BOX_INTS, MPI_INT, m->wants, MEMORY_BOX_INTS, MPI_INT, m->comm);
    long long received = 0;
    int posted = 0;
    int bad = memory_post(c, buf, &received, &posted);
    MPI_Waitall(posted, m->reqs, MPI_STATUSES_IGNORE);
    for (int t = 0; t < posted; t++)
        MPI_Type_free(&m->types[t]);
    long long want = (long long)nz * c->rdims[1] * c->rdims[0];
    if (bad && !c->failed)
        load_fail_here(c, err, "cannot describe a block to MPI (MPI_Type_create_hvector)");
    else if (received != want && !c->failed) { /* the blocks were checked to tile the grid */
        c->failed = 1;
        ivr_fail(err, "%s: planes z %d..%d: %lld of their %lld voxels are in no rank's block",
                 c->info->data_path, c->rbox.lo[2] + z0, c->rbox.lo[2] + z0 + nz - 1,
                 want - received, want);
    }
    c->st.bytes_read += (size_t)received * c->fsize;
    return !c->failed && nz > 0;
}

static void memory_close(load_ctx *c) {
    memory_free(c);
    c->opened = 0;
}

const load_source load_source_memory = {"memory", memory_open, memory_begin, memory_read,
                                        memory_close};
