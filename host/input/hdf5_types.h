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

#endif
