/* The serial HDF5 reader (hdf5.h): one dataset opened with the default
 * (sec2) driver, read by hyperslabs into a contiguous memory space of the
 * native type, so that the library converts byte order and float64. It
 * serves volume_read_box and the value-range scan, which read on each rank
 * independently, as their raw-file readers do. */
#include "input/hdf5.h"
#include "input/hdf5_types.h"

#include <stdlib.h>
#include <string.h>

struct ivr_hdf5_reader {
    const ivr_volume_info *info;
    hid_t fid, did, fspace, mtype;
};

void hdf5_reader_close(ivr_hdf5_reader *r) {
    if (!r)
        return;
    if (r->fspace >= 0)
        H5Sclose(r->fspace);
    if (r->did >= 0)
        H5Dclose(r->did);
    if (r->fid >= 0)
        H5Fclose(r->fid);
    free(r);
}

ivr_hdf5_reader *hdf5_reader_open(const ivr_volume_info *info, ivr_err *err) {
    ivr_hdf5_reader *r = calloc(1, sizeof *r);
    if (!r) {
        ivr_fail(err, "out of memory for the HDF5 reader");
        return NULL;
    }
    hdf5_quiet();
    r->info = info;
    r->mtype = hdf5_native_type(info->type);
    r->did = r->fspace = -1;
    r->fid = H5Fopen(info->data_path, H5F_ACC_RDONLY, H5P_DEFAULT);
    hid_t dapl = hdf5_dataset_access();
    if (r->fid >= 0)
        r->did = H5Dopen2(r->fid, info->dataset, dapl);
    H5Pclose(dapl);
    if (r->did >= 0)
        r->fspace = H5Dget_space(r->did);
    if (r->fspace < 0) {
        char why[256];
        hdf5_why(why, sizeof why);
        ivr_fail(err, "%s: dataset %s: cannot open: %s", info->data_path, info->dataset, why);
        hdf5_reader_close(r);
        return NULL;
    }
    return r;
}

/* Reads the block start + count (z, y, x) of the file, of the volume read
 * (hdf5_select_block), into dst. */
static int hdf5_reader_block(ivr_hdf5_reader *r, const hsize_t start[3], const hsize_t count[3],
                             void *dst, ivr_err *err) {
    hid_t mspace = -1;
    herr_t rc = hdf5_select_block(r->info, r->fspace, start, count, &mspace) == 0
                    ? H5Dread(r->did, r->mtype, mspace, r->fspace, H5P_DEFAULT, dst)
                    : -1;
    char why[256] = "";
    if (rc < 0)
        hdf5_why(why, sizeof why); /* before any other call clears the stack */
    if (mspace >= 0)
        H5Sclose(mspace);
    if (rc < 0) {
        return ivr_fail(err, "%s: dataset %s: read failed (file truncated or damaged?): %s",
                        r->info->data_path, r->info->dataset, why);
    }
    return 0;
}

int hdf5_reader_box(ivr_hdf5_reader *r, const ivr_box3i *box, void *dst, ivr_err *err) {
    if (box_voxels(box) == 0)
        return 0;
    hsize_t start[3] = {(hsize_t)box->lo[2], (hsize_t)box->lo[1], (hsize_t)box->lo[0]};
    hsize_t count[3] = {(hsize_t)(box->hi[2] - box->lo[2]), (hsize_t)(box->hi[1] - box->lo[1]),
                        (hsize_t)(box->hi[0] - box->lo[0])};
    return hdf5_reader_block(r, start, count, dst, err);
}

/* A linear run is at most five blocks in C order, read one after the
 * other: the rest of a row, the rest of a plane, whole planes, rows of the
 * last plane, part of a row. */
int hdf5_reader_run(ivr_hdf5_reader *r, size_t idx, size_t n, void *dst, ivr_err *err) {
    const size_t nx = (size_t)r->info->dims[0], ny = (size_t)r->info->dims[1], plane = nx * ny;
    const size_t size = voxel_type_size(r->info->type);
    unsigned char *out = dst;
    for (size_t left = n, at = idx; left > 0;) {
        size_t x = at % nx, y = at / nx % ny, z = at / plane, take;
        hsize_t start[3] = {z, y, x}, count[3] = {1, 1, 1};
        if (x > 0 || left < nx) {
            take = nx - x < left ? nx - x : left;
            count[2] = take;
        } else if (y > 0 || left < plane) {
            size_t rows = left / nx < ny - y ? left / nx : ny - y;
            count[1] = rows, count[2] = nx, take = rows * nx;
        } else {
            count[0] = left / plane, count[1] = ny, count[2] = nx, take = left / plane * plane;
        }
        if (hdf5_reader_block(r, start, count, out, err) != 0)
            return -1;
        left -= take, at += take, out += take * size;
    }
    return 0;
}

/* volume_read_box for HDF5: int16 goes through a bounce buffer to float,
 * as the raw reader's does. */
int hdf5_read_box(const ivr_volume_info *info, const ivr_box3i *box, void *dst, ivr_err *err) {
    size_t n = box_voxels(box);
    if (n == 0)
        return 0;
    void *raw = info->type == IVR_I16 ? malloc(n * voxel_type_size(IVR_I16)) : dst;
    if (!raw)
        return ivr_fail(err, "%s: out of memory for the read buffer", info->data_path);
    ivr_hdf5_reader *r = hdf5_reader_open(info, err);
    int rc = r ? hdf5_reader_box(r, box, raw, err) : -1;
    hdf5_reader_close(r);
    if (rc == 0 && raw != dst)
        voxels_to_memory(info->type, raw, dst, n, 0);
    if (rc == 0 && voxel_memory_type(info->type) == IVR_F32)
        volume_mark_missing(&info->missing, dst, n);
    if (raw != dst)
        free(raw);
    return rc;
}
