/* The MPI-IO source of the load stage (load_internal.h: load_source): the
 * raw data of a NRRD volume, a subarray file view per slab and collective
 * reads of read rows. Of load_ctx it writes the file handle, its view and
 * size, the opened flag, the statistics' bytes read and the failed flag. */
#include "load/load_internal.h"

static void mpiio_open(load_ctx *c, MPI_Comm comm, ivr_err *err) {
    c->collective = load_reads_collective(c->info->read_mode, comm);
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

/* Collective: the file view of one slab, read planes z0 .. z0 + nz - 1
 * (relative) of the read box inside the whole volume (C order, z slowest),
 * after the data offset; reads go by read rows. One view per slab, not one
 * for the whole box, because MPI-IO flattens a view into one entry per
 * contiguous run (a row here) and keeps the list until the next view: per
 * slab it stays proportional to the slab (docs/design.md: Memory). A rank
 * with nothing to read in the round (nz = 0) still takes part, with a
 * one-plane view it does not read. Every rank calls it, whatever happened
 * before; a failure is recorded, not returned early. */
static void load_view_slab(load_ctx *c, int z0, int nz, ivr_err *err) {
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
static void mpiio_begin(load_ctx *c, ivr_err *err) {
    int rs = MPI_File_get_size(c->file, &c->file_size);
    if (rs != MPI_SUCCESS && !c->failed) {
        load_fail_here(c, err, "cannot get the file's size");
    }
}

/* Bytes from the start of the file to the end of read planes up to z
 * (relative): the last voxel they need is the box's corner in plane z. */
static long long load_end_byte(const load_ctx *c, int z) {
    const int *d = c->info->dims;
    long long idx =
        ((long long)(c->rbox.lo[2] + z) * d[1] + (c->rbox.hi[1] - 1)) * d[0] + (c->rbox.hi[0] - 1);
    return c->info->data_offset + (idx + 1) * (long long)c->fsize;
}

/* OMPIO reports a collective read past the end of the file as complete, so
 * the file's size decides before reading; the status check catches the
 * rest (ROMIO reports short reads). */
static int load_check_end(load_ctx *c, int z0, int nz, ivr_err *err) {
    long long need = load_end_byte(c, z0 + nz - 1);
    if (c->file_size >= need) {
        return nz;
    }
    c->failed = 1;
    ivr_fail(err,
             "%s: truncated: source planes z %d..%d need %lld bytes but the file has %lld "
             "(shorter than its header says)",
             c->info->data_path, c->rbox.lo[2] + z0, c->rbox.lo[2] + z0 + nz - 1, need,
             c->file_size);
    return 0;
}

static int load_check_read(load_ctx *c, int rc, MPI_Status *status, size_t want, ivr_err *err) {
    MPI_Count got = 0;
    if (rc != MPI_SUCCESS) {
        char why[MPI_MAX_ERROR_STRING];
        int len = 0;
        MPI_Error_string(rc, why, &len);
        c->failed = 1;
        return ivr_fail(err, "%s: read failed: %s", c->info->data_path, why);
    }
    MPI_Get_elements_x(status, c->row_type, &got);
    c->st.bytes_read += got > 0 ? (size_t)got : 0;
    if ((size_t)got != want) {
        c->failed = 1;
        return ivr_fail(err, "%s: truncated: read %lld of %zu bytes (shorter than its header says)",
                        c->info->data_path, (long long)got, want);
    }
    return 0;
}

/* Read planes z0 .. z0 + nz - 1 (relative) into buf, collectively or
 * each rank on its own (--read); nz may be 0. Returns 1 if they arrived. */
static int mpiio_read(load_ctx *c, int z0, int nz, unsigned char *buf, ivr_err *err) {
    nz = nz > 0 && !c->failed ? load_check_end(c, z0, nz, err) : 0;
    load_view_slab(c, z0, nz, err);
    nz = c->failed ? 0 : nz;
    int rows = nz * c->rdims[1];
    MPI_Status status;
    int rc = c->collective ? MPI_File_read_at_all(c->file, 0, buf, rows, c->row_type, &status)
             : rows > 0    ? MPI_File_read_at(c->file, 0, buf, rows, c->row_type, &status)
                           : MPI_SUCCESS;
    return nz > 0 && load_check_read(c, rc, &status, (size_t)rows * c->row_raw, err) == 0;
}

static void mpiio_close(load_ctx *c) {
    MPI_File_close(&c->file);
    c->opened = 0;
}

const load_source load_source_mpiio = {"MPI-IO", mpiio_open, mpiio_begin, mpiio_read, mpiio_close};
