/* ivr-convert's in-memory volume: every reader fills one, every operation
 * (crop, permute, flip, resample, quantise) transforms one, the NRRD writer
 * saves one. Voxels are kept as float whatever the source type: exact for
 * every type ivr renders (uint8, uint16, int16, float), so operations need
 * only one code path. */
#ifndef CV_VOLUME_H
#define CV_VOLUME_H

#include <stddef.h>

#include "base/error.h"

/* Voxel types a reader may meet. Only U8, U16, I16 and F32 are written. */
typedef enum {
    CV_INT8,
    CV_UINT8,
    CV_INT16,
    CV_UINT16,
    CV_INT32,
    CV_UINT32,
    CV_INT64,
    CV_UINT64,
    CV_FLOAT,
    CV_DOUBLE,
    CV_TYPE_COUNT
} cv_type;

/* The world space a volume's coordinates are in, written as the output's
 * NRRD `space:`. NIfTI is RAS by definition, MetaImage (ITK) is LPS; formats
 * without one stay in a generic right-handed space. */
typedef enum { CV_SPACE_RIGHT_HANDED, CV_SPACE_RAS, CV_SPACE_LPS } cv_space;

/* Geometry is a full index->world affine: the centre of voxel idx lies at
 * origin + sum_k idx[k] * spacing[k] * dir[k]. Readers fill it as the file
 * says; cv_orient (cv_orient.h) then reorders the voxels so that dir is the
 * identity, which is what the operations and the writer work on. */
typedef struct {
    int dims[3];       /* voxels along x, y, z (x fastest) */
    double spacing[3]; /* distance between voxel centres along each index axis (> 0) */
    double origin[3];  /* world position of the centre of voxel (0,0,0) */
    double dir[3][3];  /* dir[k]: unit world direction of index axis k */
    cv_space space;
    cv_type type;   /* type of the values: source type, then output type */
    int unit_range; /* values lie in [0,1] by construction (generators) */
    float *data;    /* dims[0]*dims[1]*dims[2] values, owned */
} cv_volume;

/* Initialises geometry to spacing 1, origin 0, identity directions in the
 * generic right-handed space, no data. */
void cv_volume_init(cv_volume *vol);

/* Whether dir is exactly the identity (the volume is axis-aligned). */
int cv_volume_aligned(const cv_volume *vol);

/* The NRRD name of a space: "right-anterior-superior", ... */
const char *cv_space_name(cv_space space);

/* Allocates vol->data for dims (which must be >= 1), freeing any old data;
 * fails on sizes whose byte count overflows or memory that is not there. */
int cv_volume_alloc(cv_volume *vol, const int dims[3], ivr_err *err);
void cv_volume_free(cv_volume *vol);

/* Voxel count of dims, or 0 when a dimension is < 1 or the product of
 * voxels and `elem` bytes does not fit in size_t. */
size_t cv_voxel_count(const int dims[3], size_t elem);

size_t cv_type_size(cv_type type);
const char *cv_type_name(cv_type type); /* "uint8", "int16", "float", ... */
/* Parses a type name (also "uchar", "short", "float32", "double", ...);
 * returns -1 for an unknown name. */
int cv_type_parse(const char *name, cv_type *type);
/* The type ivr-convert writes for source data of `type` when --type is not
 * given: U8, U16 and I16 stay, I8 widens to I16, the rest becomes float. */
cv_type cv_type_natural_output(cv_type type);
/* Whether every value of `src` is representable in `dst`. */
int cv_type_fits(cv_type src, cv_type dst);
/* Value range of an integer type (for float, -FLT_MAX..FLT_MAX). */
void cv_type_range(cv_type type, double *lo, double *hi);
int cv_type_is_integer(cv_type type);

#endif
