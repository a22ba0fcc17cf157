/* The HDF5 source of the load stage (load_internal.h: load_source;
 * docs/formats.md: HDF5): the dataset opened by every rank with the MPI-IO
 * file driver, each slab of the read box a hyperslab of the file space (the
 * box the MPI-IO view selects) into a contiguous memory space of the same
 * shape, in the native type, so that the library converts byte order and float64; collective
 * transfers (or independent ones, --read), a rank with nothing to read selecting none. */
#include "load/load_internal.h"

#include "input/hdf5.h"
#include "input/hdf5_types.h"

struct load_hdf5 {
    hid_t fid, did, fspace, dxpl, mtype;
};

static int hdf5_fail(load_ctx *c, ivr_err *err, const char *what) {
    char why[256];
    hdf5_why(why, sizeof why);
    c->failed = 1;
    return ivr_fail(err, "%s: dataset %s: %s: %s", c->info->data_path, c->info->dataset, what, why);
}

static void hdf5_src_free(load_ctx *c) {
    struct load_hdf5 *h = c->h5;
    if (!h)
        return;
    if (h->dxpl >= 0)
        H5Pclose(h->dxpl);
    if (h->fspace >= 0)
        H5Sclose(h->fspace);
    if (h->did >= 0)
        H5Dclose(h->did);
    if (h->fid >= 0)
        H5Fclose(h->fid); /* collective with the MPI-IO driver */
    free(h);
    c->h5 = NULL;
}

static void hdf5_src_open(load_ctx *c, MPI_Comm comm, ivr_err *err) {
    hdf5_quiet();
    struct load_hdf5 *h = c->h5 = malloc(sizeof *h);
    if (!h) {
        load_fail_here(c, err, "out of memory for the HDF5 reader");
        return;
    }
    h->fid = h->did = h->fspace = h->dxpl = -1;
    h->mtype = hdf5_native_type(c->info->type);
    hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
    if (fapl >= 0 && H5Pset_fapl_mpio(fapl, comm, MPI_INFO_NULL) >= 0)
        h->fid = H5Fopen(c->info->data_path, H5F_ACC_RDONLY, fapl);
    if (fapl >= 0)
        H5Pclose(fapl);
    hid_t dapl = hdf5_dataset_access();
    if (h->fid >= 0)
        h->did = H5Dopen2(h->fid, c->info->dataset, dapl);
    H5Pclose(dapl);
    if (h->did >= 0)
        h->fspace = H5Dget_space(h->did);
    h->dxpl = H5Pcreate(H5P_DATASET_XFER);
    c->collective = load_reads_collective(c->info->read_mode, comm);
    H5FD_mpio_xfer_t mode = c->collective ? H5FD_MPIO_COLLECTIVE : H5FD_MPIO_INDEPENDENT;
    if (h->dxpl >= 0 && H5Pset_dxpl_mpio(h->dxpl, mode) < 0) {
        H5Pclose(h->dxpl);
        h->dxpl = -1;
    }
    c->opened = h->fid >= 0;
    if ((h->fspace < 0 || h->dxpl < 0) && !c->failed)
        hdf5_fail(c, err, "cannot open with parallel HDF5");
}

static void hdf5_src_begin(load_ctx *c, ivr_err *err) {
    (void)c, (void)err;
}

/* This rank's selection of the round: the slab's hyperslab, or none. */
static int hdf5_select(load_ctx *c, int z0, int nz, hid_t *mspace) {
    struct load_hdf5 *h = c->h5;
    hsize_t start[3] = {(hsize_t)(c->rbox.lo[2] + z0), (hsize_t)c->rbox.lo[1],
                        (hsize_t)c->rbox.lo[0]};
    hsize_t count[3] = {(hsize_t)nz, (hsize_t)c->rdims[1], (hsize_t)c->rdims[0]};
    hsize_t one[3] = {1, 1, 1};
    if (nz > 0) /* of the volume read, in a memory space of the slab's shape */
        return hdf5_select_block(c->info, h->fspace, start, count, mspace);
    *mspace = H5Screate_simple(3, one, NULL);
    if (*mspace < 0)
        return -1;
    return H5Sselect_none(h->fspace) < 0 || H5Sselect_none(*mspace) < 0 ? -1 : 0;
}

static int hdf5_src_read(load_ctx *c, int z0, int nz, unsigned char *buf, ivr_err *err) {
    struct load_hdf5 *h = c->h5;
    nz = c->failed || nz < 0 || z0 < 0 || z0 + nz > c->rdims[2] ? 0 : nz;
    hid_t mspace = -1;
    if (!h || h->fspace < 0) /* only after a failure: the verdict stops the load */
        return 0;
    if (hdf5_select(c, z0, nz, &mspace) != 0) {
        if (mspace >= 0)
            H5Sclose(mspace);
        H5Sselect_none(h->fspace);
        nz = 0;
        if (!c->failed)
            hdf5_fail(c, err, "cannot select the slab");
        hdf5_select(c, 0, 0, &mspace);
    }
    herr_t rc = H5Dread(h->did, h->mtype, mspace, h->fspace, h->dxpl, buf);
    if (rc < 0 && !c->failed) /* before any other call clears the error stack */
        hdf5_fail(c, err, "read failed (file truncated or damaged?)");
    H5Sclose(mspace);
    if (rc < 0 || nz == 0)
        return 0;
    c->st.bytes_read += (size_t)nz * c->plane_raw;
    return 1;
}

static void hdf5_src_close(load_ctx *c) {
    hdf5_src_free(c);
    c->opened = 0;
}

const load_source load_source_hdf5 = {"HDF5", hdf5_src_open, hdf5_src_begin, hdf5_src_read,
                                      hdf5_src_close};
