/* The HDF5 memory type ivr asks the library for: the native type of what
 * ivr keeps (volume.h: ivr_voxel_type), so that the library converts byte
 * order and float64 on read. For the HDF5 readers only (it includes hdf5.h). */
#ifndef IVR_HDF5_TYPES_H
#define IVR_HDF5_TYPES_H

#include <hdf5.h>

#include "input/volume.h"

static inline hid_t hdf5_native_type(ivr_voxel_type type) {
    switch (type) {
    case IVR_U8:
        return H5T_NATIVE_UINT8;
    case IVR_U16:
        return H5T_NATIVE_UINT16;
    case IVR_I16:
        return H5T_NATIVE_INT16;
    default:
        return H5T_NATIVE_FLOAT;
    }
}

/* A dataset access list with ivr's bounded chunk cache (docs/memory.md). */
static inline hid_t hdf5_dataset_access(void) {
    hid_t dapl = H5Pcreate(H5P_DATASET_ACCESS);
    if (dapl >= 0)
        H5Pset_chunk_cache(dapl, IVR_HDF5_CHUNK_SLOTS, IVR_HDF5_CHUNK_CACHE, 1.0);
    return dapl;
}

/* Selects the block start + count (z, y, x) of fspace, in volume
 * info->volume_index (its first axis) of a 4-D dataset, and makes *mspace
 * a memory space of the block's shape: HDF5 then maps each chunk's part as a
 * block, where a differently shaped (1-D) space makes it walk the selection
 * voxel by voxel (many times slower). -1 on failure (*mspace may be open). */
static inline int hdf5_select_block(const ivr_volume_info *info, hid_t fspace,
                                    const hsize_t start[3], const hsize_t count[3], hid_t *mspace) {
    const int four = info->volume_index >= 0;
    hsize_t s[4] = {(hsize_t)info->volume_index}, c[4] = {1};
    for (int a = 0; a < 3; a++)
        s[a + four] = start[a], c[a + four] = count[a];
    *mspace = H5Screate_simple(3 + four, c, NULL);
    if (*mspace < 0)
        return -1;
    return H5Sselect_hyperslab(fspace, H5S_SELECT_SET, s, NULL, c, NULL) < 0 ? -1 : 0;
}

#endif
