/* HDF5 datasets (`FILE.h5:/path/to/dataset`, or FILE.h5 holding one 3-D
 * dataset) through ivr's own header and reader (host/input/hdf5_header.c,
 * hdf5_read.c; docs/formats.md: HDF5): the same checks, geometry rules and
 * `--volume K` of a 4-D dataset as ivr, so that the NRRD written holds
 * the voxels ivr would render. Read whole, with the serial driver. */
#include "cv_read.h"
#include "cv_slab.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "input/hdf5.h"

int cv_is_hdf5(const char *path) {
    return hdf5_is_name(path);
}

static cv_type read_hdf5_type(ivr_voxel_type type) {
    switch (type) {
    case IVR_U8:
        return CV_UINT8;
    case IVR_U16:
        return CV_UINT16;
    case IVR_I16:
        return CV_INT16;
    default:
        return CV_FLOAT; /* float32, and float64 as ivr reads it */
    }
}

/* n voxels of memory type `type` (u8, u16 or float) to float, in place
 * from the end (the float array is the widest). */
static void read_hdf5_widen(ivr_voxel_type type, float *v, size_t n) {
    if (type == IVR_U8)
        for (size_t i = n; i-- > 0;)
            v[i] = ((const unsigned char *)v)[i];
    else if (type == IVR_U16)
        for (size_t i = n; i-- > 0;)
            v[i] = ((const unsigned short *)v)[i];
}

int cv_hdf5_source(const char *path, long long volume, cv_slab_source *src, ivr_err *err) {
    memset(src, 0, sizeof *src);
    if (volume > 1000000000LL)
        return ivr_fail(err, "--volume %lld is too large", volume);
    if (hdf5_read_header(path, (int)volume, &src->h5, err))
        return -1;
    const ivr_volume_info *info = &src->h5;
    src->hdf5 = 1;
    snprintf(src->path, sizeof src->path, "%s", info->data_path);
    src->type = read_hdf5_type(info->type);
    src->big_endian = info->big_endian; /* the host's: the library converts */
    cv_volume_init(&src->geom);
    for (int a = 0; a < 3; a++) {
        src->geom.dims[a] = info->dims[a];
        src->geom.spacing[a] = info->spacing[a];
        src->geom.origin[a] = info->origin[a];
    }
    src->geom.type = src->type;
    return 1;
}

int cv_read_hdf5(const char *path, long long volume, cv_volume *vol, ivr_err *err) {
    ivr_volume_info info;
    if (volume > 1000000000LL)
        return ivr_fail(err, "--volume %lld is too large", volume);
    if (hdf5_read_header(path, (int)volume, &info, err))
        return -1;
    if (cv_volume_alloc(vol, info.dims, err))
        return -1;
    ivr_box3i box = {{0, 0, 0}, {info.dims[0], info.dims[1], info.dims[2]}};
    if (hdf5_read_box(&info, &box, vol->data, err))
        return -1;
    read_hdf5_widen(voxel_memory_type(info.type), vol->data, box_voxels(&box));
    for (int a = 0; a < 3; a++) {
        vol->spacing[a] = info.spacing[a];
        vol->origin[a] = info.origin[a];
    }
    vol->type = read_hdf5_type(info.type);
    return 0;
}
