/* The load stage (docs/design.md: Object-space partition, Volume
 * interleaving): the ranks read the raw NRRD data with MPI-IO (a subarray
 * file view and collective reads), or an HDF5 dataset with parallel HDF5
 * (hyperslabs of the same boxes, collective transfers: load_internal.h,
 * load_source), filter it (filter.h) along the interleaved
 * axes and each keeps its member's lattice points.
 *
 * Who reads what. A member of a group of one, or any member with volume
 * interleaving off, reads its own source box. With member lattices (groups
 * of M > 1, volume interleaving on) the members' boxes overlap almost
 * entirely, so instead the group reads its box once (the union of its
 * members' boxes) and exchanges:
 *   - the box's rows (from the first held row centre of any member lattice
 *     to the last) are cut into M contiguous bands, member p taking band p;
 *   - member p finishes, for EVERY member's lattice and on every held
 *     plane, the held rows whose centre lies in its band: it reads their
 *     footprints on every plane of the box (its band plus up to the
 *     filter's reach rows on each side, so a group reads at most 2 reach
 *     rows per member boundary twice) and runs all three passes itself,
 *     one X pass per x lattice and one Y pass per (x, y) lattice serving
 *     the members that share them;
 *   - after each collective read (one slab of P planes, the same planes on
 *     every member), one MPI_Alltoallv inside the group sends the band's
 *     rows of the held planes finished in that slab, in the memory type,
 *     one contiguous message per member; the receiver copies each sender's
 *     rows of its run of consecutive held planes to their place.
 * So each byte of the file is read about once per group, and what crosses
 * between ranks is the held voxels themselves. Cutting the box by rows, not
 * by planes, keeps a rank's filter state (the z accumulators of all M
 * lattices) to its band: about 1/M of the planes of every lattice, which
 * with M = 8 and the opacity filter's four channels and four slots was
 * twice the rank's own voxels when each rank finished whole planes
 * (docs/design.md: Memory). Every held point is computed by the same float
 * operations in the same order on whichever rank, so the result is
 * bit-identical to the per-member path (load_member_own).
 *
 * Streaming: planes are read in slabs, one collective read per slab with a
 * file view of that slab alone (MPI-IO keeps a view's list of rows); each
 * plane is filtered as it arrives and only held points are kept, so a
 * rank's peak memory is its held voxels plus one slab (with the exchange:
 * P raw planes of its band, the band's rows of the held planes they
 * finish, the X and Y planes of one source plane of the band and the
 * accumulator slots of every member lattice over the band), never the
 * whole source box. load_model gives those bytes before anything is
 * allocated (the memory model, host/run/memory.h).
 *
 * Filter (docs/design.md: Volume interleaving; tent of half-width s_a along
 * each axis with s_a > 1; stride 1 leaves an axis alone). The order is part
 * of the contract, so a reference can match the result bit for bit. All
 * arithmetic is float, each product a separate statement (no fused
 * multiply-add):
 *   X(x', y, z)  = sum_dx w_x(dx) * v(x' + dx, y, z)  / W_x(x')
 *   Y(x', y', z) = sum_dy w_y(dy) * X(x', y' + dy, z) / W_y(y')
 *   V(x', y', z')= sum_dz w_z(dz) * Y(x', y', z' + dz) / W_z(z')
 * with w_a(d) = s_a - |d| for |d| < s_a, d summed in ascending order over the
 * voxels that exist (0 <= index < dims), each sum starting from 0, W_a the
 * sum of those weights (so the faces renormalise), v the voxel converted to
 * float. With stride 1 the pass is the identity. uint8 and uint16 results
 * are rounded half away from zero (roundf) and clamped to the type's range;
 * int16 and float volumes give float voxels. With FILTER_NONE the
 * lattice points are subsampled unfiltered (the source box is then the
 * lattice span; planes between lattice planes are read and skipped).
 *
 * FILTER_LSQ and FILTER_OPACITY (filter.h) run the same passes on several
 * channels at once, each pass over the taps within the axis's reach (2 s_a
 * - 1 for lsq's kernel: its weights w_a(d) replace s_a - |d| above, summed
 * and divided the same way; a plane then feeds up to four held planes, and
 * four accumulator slots k mod 4 hold them): lsq's weighted sum of the
 * voxels and, over the tent's footprint in the same order of taps, the
 * window's minimum and maximum (x < acc ? x : acc, acc kept on ties; along
 * z from +inf / -inf); FILTER_OPACITY adds the tent of the voxels'
 * extinction (filter_sigma of the float voxel). When a held point's last
 * plane has arrived, lsq's value is its sum clamped to the extremes
 * (x < lo ? lo : x > hi ? hi : x) and FILTER_OPACITY's is filter_choose of
 * the extinction's tent, the extremes and lsq's value; both are stored as
 * the tent's is. The slab work space grows up to fourfold; the held voxels
 * do not. */
#ifndef IVR_LOAD_H
#define IVR_LOAD_H

#include <mpi.h>
#include <stddef.h>

#include "base/error.h"
#include "plan/filter.h"
#include "plan/layout.h"
#include "input/range.h"
#include "input/volume.h"

/* Default bound on the bytes of one slab (with the exchange: its raw planes
 * and the held planes they finish). A slab is also at most a quarter of the
 * held bytes (a direct read's too), and never less than one source
 * z-plane. 8 MiB: with 16, a 1024^3 uint8 volume on 8 ranks at i = 3
 * needed 207 MiB a rank (the memory model) for no faster load
 * (docs/design.md: Memory). */
#define LOAD_SLAB_BYTES ((size_t)8 << 20)

typedef struct {
    double read_seconds;     /* MPI_File_open, set_view, read_at_all, close */
    double filter_seconds;   /* conversion, filtering, subsampling */
    size_t bytes_read;       /* bytes this rank read from the file */
    size_t held_bytes;       /* the returned voxels */
    size_t slab_bytes;       /* streaming buffers: raw slab and per-plane work space */
    size_t peak_bytes;       /* held_bytes + slab_bytes: all the stage allocated at once */
    size_t voxels_held;      /* = member->held_voxels on success */
    int slabs;               /* collective reads that carried data for this rank */
    int slab_planes;         /* source z-planes per slab (exchange: per member and round) */
    int planes_read;         /* source z-planes this rank read */
    int exchange;            /* 1: the group read its box once and exchanged (see above) */
    double exchange_seconds; /* MPI_Alltoallv inside the group */
    size_t bytes_sent;       /* exchange bytes this rank sent to the others */
    int collective;          /* the reads were collective (--read; the same on every rank) */
} load_stats;

/* Call before MPI_Init (the driver and the tests do). Open MPI 4.1.0 to
 * 4.1.4 (OMPIO, data sieving in fbtl/posix) drops bytes from collective
 * reads when some ranks' file views are contiguous and others' strided
 * (open-mpi/ompi#10546; seen here as the last voxel of a slab missing).
 * This turns read data sieving off through the environment unless the user
 * has set it, and bounds OMPIO's collective buffer per aggregator to 1 MiB
 * (io_ompio_bytes_per_agg, default 32 MiB: twice a rank's share of 512^3
 * on 8 ranks) unless the user has set it. Does nothing with other MPI
 * libraries. */
void load_before_mpi_init(void);

/* Collective over comm (every rank calls it, with its own member; rank r of
 * comm is rank r of the layout, whose group it exchanges with): loads the
 * member's held lattice points, x fastest, member->held_dims, in
 * voxel_memory_type(info->type), into a page-aligned *voxels_out the caller
 * frees with free(). stats may be NULL. On failure returns -1 with
 * *voxels_out NULL and err naming the file (cannot open, truncated, out of
 * memory); every rank returns, but not every rank need fail (a read past
 * the end fails the ranks that read there and, with the exchange, the rest
 * of their group, whose planes they would have filtered; those echo it):
 * agree with an MPI_Allreduce afterwards. */
int load_member(MPI_Comm comm, const ivr_volume_info *info, const ivr_layout *lay,
                const ivr_member *member, const filter_spec *filter, void **voxels_out,
                load_stats *stats, ivr_err *err);

/* The same with an explicit bound on a slab's raw bytes (tests use a tiny
 * one to stream one plane per slab). Ranks may pass different bounds: the
 * number of collective reads is agreed inside. */
int load_member_slab(MPI_Comm comm, const ivr_volume_info *info, const ivr_layout *lay,
                     const ivr_member *member, const filter_spec *filter, size_t slab_budget,
                     void **voxels_out, load_stats *stats, ivr_err *err);

/* The same without the group exchange: every member reads and filters its
 * own source box (the path for groups of one and --volume-interleave off).
 * Tests and benchmarks compare the two; the results are bit-identical. */
int load_member_own(MPI_Comm comm, const ivr_volume_info *info, const ivr_layout *lay,
                    const ivr_member *member, const filter_spec *filter, size_t slab_budget,
                    void **voxels_out, load_stats *stats, ivr_err *err);

/* What load_member allocates on rank `rank` of the layout with a filter of
 * kind `filter_kind` (filter.h; memory model, host/run/memory.h), computed by
 * the same plan with c->sizing on, which sizes every streaming buffer
 * without allocating it: the held voxels and everything else it takes
 * while it runs (load_stats.slab_bytes: the slab, the filter's kernels,
 * work space and accumulators of every channel, the exchange's send
 * buffer, the plan's arrays), exactly; and an allowance for the MPI-IO
 * library during one collective read, which ivr does not allocate itself:
 * two aggregator buffers (io_ompio_bytes_per_agg, or what all ranks read
 * at once when that is less) and LOAD_MPIIO_ROW_BYTES per row the read
 * takes (the library lists every contiguous run of the file view and, on
 * an aggregator, those of the ranks it serves; measured with Open MPI 4.1,
 * docs/design.md: Memory). */
typedef struct {
    size_t held;    /* the member's voxels */
    size_t staging; /* the rest of what load_member allocates (load_stats.slab_bytes) */
    size_t mpi_io;  /* the MPI-IO allowance */
    int read_rows;  /* rows of this rank's largest collective read */
} load_memory;

#define LOAD_MPIIO_ROW_BYTES 512

/* What the in-memory source (load_source_memory.c) allocates on one of
 * `ranks` ranks: its plan of every rank's block and round box. */
size_t load_memory_source_bytes(int ranks);

int load_model(const ivr_volume_info *info, const ivr_layout *lay, int rank, int filter_kind,
               load_memory *out, ivr_err *err);

/* Refuses, before anything is allocated, a member share larger than limit
 * bytes (`what` names the limit: the device's largest allocation or
 * --mem-limit), saying about how many ranks would fit. */
int load_check_share(const ivr_member *member, ivr_voxel_type type, double limit, const char *what,
                     int rank, int ranks, int volume_interleave, ivr_err *err);

/* Collective over comm: the value range of the whole file for req
 * (range.h). uint8 data and a FIXED request read nothing; otherwise every
 * rank reads a disjoint, contiguous 1/N of the file's voxels with pread
 * (float data with AUTO twice: min/max, then the histogram) and the ranks
 * sum their histograms, so the result is bit-identical for every N and i.
 * Returns 0 with the same *out on every rank, or -1 on every rank (err
 * names the file on the ranks whose read failed, echo on the others). */
int load_range(MPI_Comm comm, const ivr_volume_info *info, const range_request *req,
               range_result *out, ivr_err *err);

/* What load_range allocates on rank `rank` of `ranks` (memory model,
 * host/run/memory.h): one chunk of at most 8 MiB of its share as read (and as
 * float for int16) and the histogram (8 bytes a bin); 0 when it reads
 * nothing. */
size_t load_range_bytes(const ivr_volume_info *info, const range_request *req, int rank, int ranks);

#endif
