/* The load stage: reads in z-slabs from a source (MPI-IO or HDF5), member-lattice filter (tent or
 * opacity, as channels over the tent's taps) and subsampling plane
 * by plane; with member lattices, the group reads its box once, each member
 * filters a band of rows for every member and sends the held rows (see load.h
 * for the contract and the design).
 * Of load_ctx (load_internal.h) it sets up the header's part (info, member,
 * types and sizes, the file and its datatypes) and fills the statistics (st). */
#include "load/load_internal.h"

#include "input/hdf5.h"

/* Read planes z0 .. z0 + nz - 1 (relative) into buf from the source,
 * collectively; nz may be 0. Returns 1 if they arrived. */
static int load_read_planes(load_ctx *c, int z0, int nz, unsigned char *buf, ivr_err *err) {
    double t0 = ivr_now();
    int got = c->src->read(c, z0, nz, buf, err);
    c->st.read_seconds += ivr_now() - t0;
    if (!got) {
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
    c->src = info->source == IVR_SOURCE_HDF5     ? &load_source_hdf5
             : info->source == IVR_SOURCE_MEMORY ? &load_source_memory
                                                 : &load_source_mpiio;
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
    int rank, ranks;
    MPI_Comm_rank(comm, &rank);
    MPI_Comm_size(comm, &ranks);
    if (ranks != lay->ranks) {
        load_fail_here(c, err, "internal error: the communicator is not the layout's");
        return;
    }
    if (inject_failure("load", rank, err) != 0) {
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
    c->st.collective = c->collective;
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

int load_reads_collective(ivr_read_mode mode, MPI_Comm comm) {
    if (mode != IVR_READ_AUTO)
        return mode == IVR_READ_COLLECTIVE;
    /* The same answer on every rank: all of comm on one node or not. */
    MPI_Comm node;
    int size = 0, node_size = 0;
    MPI_Comm_size(comm, &size);
    MPI_Comm_split_type(comm, MPI_COMM_TYPE_SHARED, 0, MPI_INFO_NULL, &node);
    MPI_Comm_size(node, &node_size);
    MPI_Comm_free(&node);
    return node_size < size;
}

/* The rounds of reads (and exchanges), then the collective close. */
static void load_stream(load_ctx *c, MPI_Comm comm, int rounds, ivr_err *err) {
    double t0 = ivr_now();
    c->src->begin(c, err);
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
    c->src->close(c);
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
    c.src->open(&c, comm, err);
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
        /* HDF5: its chunk cache and one chunk decompressed beside it
         * (docs/memory.md: HDF5). */
        if (info->source == IVR_SOURCE_HDF5)
            out->mpi_io += IVR_HDF5_CHUNK_CACHE + info->chunk_bytes;
        /* In memory, no MPI-IO: the redistribution's plan (point-to-point
         * messages of derived types, nothing staged). */
        if (info->source == IVR_SOURCE_MEMORY)
            out->mpi_io = load_memory_source_bytes(lay->ranks);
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
