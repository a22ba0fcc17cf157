/* The load stage (docs/design.md: Object-space partition, Volume interleaving):
 * every rank reads only its own member's source voxels from the raw NRRD
 * data with MPI-IO (a subarray file view and collective reads), tent-filters
 * them along the interleaved axes and keeps the member's lattice points.
 *
 * Streaming: the source box is read in slabs of whole source z-planes, one
 * collective read per slab; each plane is filtered as it arrives and only
 * the held lattice points are kept, so a rank's peak memory is its held
 * voxels plus one slab, never the whole source box. Every source plane is
 * read exactly once.
 *
 * Filter (docs/design.md: Volume interleaving; tent of half-width s_a along each axis with s_a > 1;
 * stride 1 leaves an axis alone). The order is part of the contract, so a
 * reference can match the result bit for bit. All arithmetic is float, each
 * product a separate statement (no fused multiply-add):
 *   X(x', y, z)  = sum_dx w_x(dx) * v(x' + dx, y, z)  / W_x(x')
 *   Y(x', y', z) = sum_dy w_y(dy) * X(x', y' + dy, z) / W_y(y')
 *   V(x', y', z')= sum_dz w_z(dz) * Y(x', y', z' + dz) / W_z(z')
 * with w_a(d) = s_a - |d| for |d| < s_a, d summed in ascending order over the
 * voxels that exist (0 <= index < dims), W_a the sum of those weights (so the
 * faces renormalise), v the voxel converted to float. With stride 1 the pass
 * is the identity. uint8 and uint16 results are rounded with roundf and
 * clamped to the type's range; int16 and float volumes give float voxels.
 * With tent_filter = 0 the lattice points are subsampled unfiltered (the
 * source box is then the lattice span; planes between lattice planes are
 * read and skipped). */
#ifndef IVR_LOAD_H
#define IVR_LOAD_H

#include <mpi.h>
#include <stddef.h>

#include "error.h"
#include "layout.h"
#include "range.h"
#include "volume.h"

/* Default bound on the raw bytes of one slab. A slab buffer is also at most
 * a quarter of the held bytes, and never less than one source z-plane. */
#define LOAD_SLAB_BYTES ((size_t)16 << 20)

typedef struct {
    double read_seconds;     /* MPI_File_open, set_view, read_all, close */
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
} load_stats;

/* Call before MPI_Init (the driver and the tests do). Open MPI 4.1.0 to
 * 4.1.4 (OMPIO, data sieving in fbtl/posix) drops bytes from collective
 * reads when some ranks' file views are contiguous and others' strided
 * (open-mpi/ompi#10546; seen here as the last voxel of a slab missing).
 * This turns read data sieving off through the environment unless the user
 * has set it. Does nothing with other MPI libraries. */
void load_before_mpi_init(void);

/* Collective over comm (every rank calls it, with its own member): loads the
 * member's held lattice points, x fastest, member->held_dims, in
 * voxel_memory_type(info->type), into a page-aligned *voxels_out the caller
 * frees with free(). stats may be NULL. On failure returns -1 with *voxels_out NULL and
 * err naming the file (cannot open, truncated, out of memory); every rank
 * returns, but not every rank need fail (a read past the end fails only the
 * ranks that read there): agree with an MPI_Allreduce afterwards. */
int load_member(MPI_Comm comm, const ivr_volume_info *info, const ivr_layout *lay,
                const ivr_member *member, int tent_filter, void **voxels_out, load_stats *stats,
                ivr_err *err);

/* The same with an explicit bound on a slab's raw bytes (tests use a tiny
 * one to stream one plane per slab). Ranks may pass different bounds: the
 * number of collective reads is agreed inside. */
int load_member_slab(MPI_Comm comm, const ivr_volume_info *info, const ivr_layout *lay,
                     const ivr_member *member, int tent_filter, size_t slab_budget,
                     void **voxels_out, load_stats *stats, ivr_err *err);

/* The same without the group exchange: every member reads and filters its
 * own source box (the path for groups of one and --volume-interleave off).
 * Tests and benchmarks compare the two; the results are bit-identical. */
int load_member_own(MPI_Comm comm, const ivr_volume_info *info, const ivr_layout *lay,
                    const ivr_member *member, int tent_filter, size_t slab_budget,
                    void **voxels_out, load_stats *stats, ivr_err *err);

/* Collective over comm: the value range of the whole file for req
 * (range.h). uint8 data and a FIXED request read nothing; otherwise every
 * rank reads a disjoint, contiguous 1/N of the file's voxels with pread
 * (float data with AUTO twice: min/max, then the histogram) and the ranks
 * sum their histograms, so the result is bit-identical for every N and i.
 * Returns 0 with the same *out on every rank, or -1 on every rank (err
 * names the file on the ranks whose read failed, echo on the others). */
int load_range(MPI_Comm comm, const ivr_volume_info *info, const range_request *req,
               range_result *out, ivr_err *err);

#endif
