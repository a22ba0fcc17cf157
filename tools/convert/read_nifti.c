/* NIfTI-1 and NIfTI-2 (.nii, .nii.gz, .hdr/.img) through nifticlib. The
 * geometry is the file's whole sform or qform affine; cv_orient applies it. */
#include "cv_read.h"

#include <errno.h>
#include <limits.h>
#include <math.h>
#include <nifti2_io.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <zlib.h>

#include "cv_io.h"
#include "cv_orient.h"
#include "cv_slab.h"

static int nifti_voxel_type(int datatype, cv_type *type) {
    switch (datatype) {
    case DT_INT8:
        *type = CV_INT8;
        return 0;
    case DT_UINT8:
        *type = CV_UINT8;
        return 0;
    case DT_INT16:
        *type = CV_INT16;
        return 0;
    case DT_UINT16:
        *type = CV_UINT16;
        return 0;
    case DT_INT32:
        *type = CV_INT32;
        return 0;
    case DT_UINT32:
        *type = CV_UINT32;
        return 0;
    case DT_INT64:
        *type = CV_INT64;
        return 0;
    case DT_UINT64:
        *type = CV_UINT64;
        return 0;
    case DT_FLOAT32:
        *type = CV_FLOAT;
        return 0;
    case DT_FLOAT64:
        *type = CV_DOUBLE;
        return 0;
    default:
        return -1;
    }
}

/* nifticlib 3.0 trusts a NIfTI-2 header's 64-bit dim[0]: it loops up to it
 * over the 8-element dim[] and pixdim[] of a header copy on the stack before
 * it checks the range, so a large dim[0] overwrites the stack. NIfTI-1 is
 * safe (its dim[0] decides the byte order and is checked first). So the
 * header nifti_image_read will read is checked here first; gzread reads
 * .nii.gz and plain files alike. */
static int nifti_check_dim0(const char *path, ivr_err *err) {
    char *hname = nifti_findhdrname(path);
    if (!hname)
        return 0; /* nifti_image_read fails on it with its own message */
    gzFile gz = gzopen(hname, "rb");
    free(hname);
    if (!gz)
        return 0;
    nifti_2_header hdr;
    int got = gzread(gz, &hdr, sizeof hdr);
    gzclose(gz);
    if (got < (int)sizeof hdr || nifti_header_version((const char *)&hdr, sizeof hdr) != 2)
        return 0;
    int64_t dim0 = hdr.dim[0];
    if (NIFTI2_NEEDS_SWAP(hdr)) {
        unsigned char b[8], r[8];
        memcpy(b, &dim0, sizeof b);
        for (int i = 0; i < 8; i++)
            r[i] = b[7 - i];
        memcpy(&dim0, r, sizeof r);
    }
    if (dim0 < 1 || dim0 > 7)
        return ivr_fail(err, "bad NIfTI-2 header: dim[0] is %lld, must be 1 to 7", (long long)dim0);
    return 0;
}

/* Volumes of a 4-D (or higher) file: the product of the sizes past z
 * (unused ones may read 0 or 1), saturating since the header is not trusted. */
static long long nifti_volume_count(const nifti_image *nim) {
    long long count = 1;
    const int64_t more[4] = {nim->nt, nim->nu, nim->nv, nim->nw};
    for (int i = 0; i < 4; i++)
        if (more[i] > 1)
            count = count > LLONG_MAX / more[i] ? LLONG_MAX : count * more[i];
    return count;
}

/* `volume` (-1: none asked for) must name one of the file's volumes; a 3-D
 * file has the one volume 0. */
static int nifti_check_volume(const nifti_image *nim, long long volumes, long long volume,
                              ivr_err *err) {
    if (volume < 0 && volumes > 1)
        return ivr_fail(err,
                        "NIfTI image is %lld-D with %lld volumes: pick one with --volume K "
                        "(K = 0 to %lld)",
                        (long long)nim->ndim, volumes, volumes - 1);
    if (volume >= volumes)
        return ivr_fail(err, "--volume %lld: the NIfTI image has %lld volume%s (K = 0 to %lld)",
                        volume, volumes, volumes == 1 ? "" : "s", volumes - 1);
    return 0;
}

/* Real scalar voxels and sane sizes; a 4-D file only with a valid --volume. */
static int nifti_check_shape(const nifti_image *nim, long long volume, cv_type *type,
                             ivr_err *err) {
    if (nifti_voxel_type(nim->datatype, type) != 0)
        return ivr_fail(err, "unsupported NIfTI data type %s (need a real scalar type)",
                        nifti_datatype_string(nim->datatype));
    long long volumes = nifti_volume_count(nim);
    if (nifti_check_volume(nim, volumes, volume, err) != 0)
        return -1;
    if (nim->nx < 1 || nim->ny < 1 || nim->nz < 1 || nim->nx > INT_MAX || nim->ny > INT_MAX ||
        nim->nz > INT_MAX)
        return ivr_fail(err, "bad NIfTI dimensions %lldx%lldx%lld", (long long)nim->nx,
                        (long long)nim->ny, (long long)nim->nz);
    /* nifticlib multiplies the sizes without an overflow check: its nvox must
     * be the true voxel count (every volume), and the bytes must fit in memory. */
    const int dims[3] = {(int)nim->nx, (int)nim->ny, (int)nim->nz};
    size_t size = cv_type_size(*type);
    size_t n = cv_voxel_count(dims, size);
    int fits = n > 0 && (unsigned long long)volumes <= SIZE_MAX / size / n;
    if (!fits || nim->nvox < 0 || (unsigned long long)nim->nvox != n * (size_t)volumes ||
        nim->nbyper != (int)size)
        return ivr_fail(err, "NIfTI dimensions %lldx%lldx%lld%s are too large", (long long)nim->nx,
                        (long long)nim->ny, (long long)nim->nz,
                        volumes > 1 ? " (with all the volumes)" : "");
    return 0;
}

/* Uncompressed data can be checked against the file size before reading,
 * which gives a precise message for a truncated file. */
static int nifti_check_size(const nifti_image *nim, ivr_err *err) {
    if (nifti_is_gzfile(nim->iname))
        return 0;
    long long have = cv_file_size(nim->iname);
    /* nifticlib names the .img of a .hdr even when there is none. */
    if (have < 0 && errno == ENOENT)
        return ivr_fail(err, "the image file %s that holds the voxels is missing", nim->iname);
    if (nim->iname_offset < 0)
        return ivr_fail(err, "bad NIfTI vox_offset %lld", (long long)nim->iname_offset);
    /* nvox * nbyper fits in size_t (nifti_check_shape); the sum may not. */
    unsigned long long bytes = (unsigned long long)nim->nvox * (unsigned long long)nim->nbyper;
    unsigned long long offset = (unsigned long long)nim->iname_offset;
    if (have >= 0 &&
        (offset > (unsigned long long)have || (unsigned long long)have - offset < bytes))
        return ivr_fail(err, "NIfTI data ends after %llu of %llu bytes (truncated file?)",
                        offset < (unsigned long long)have ? (unsigned long long)have - offset : 0,
                        bytes);
    return 0;
}

/* The sform when sform_code > 0, else the qform (nifticlib folds pixdim and
 * qfac into qto_xyz), in NIfTI's RAS world. With neither (method 1) the
 * file has no world: pixdim spacing, origin 0, the generic space. */
static int nifti_geometry(const nifti_image *nim, cv_volume *vol, ivr_err *err) {
    const nifti_dmat44 *m = nim->sform_code > 0   ? &nim->sto_xyz
                            : nim->qform_code > 0 ? &nim->qto_xyz
                                                  : NULL;
    if (!m) {
        const double pix[3] = {nim->dx, nim->dy, nim->dz};
        for (int k = 0; k < 3; k++)
            vol->spacing[k] = isfinite(pix[k]) && pix[k] != 0 ? fabs(pix[k]) : 1.0;
        return 0;
    }
    double step[3][3], origin[3];
    for (int w = 0; w < 3; w++) {
        for (int k = 0; k < 3; k++)
            step[k][w] = m->m[w][k];
        origin[w] = m->m[w][3];
    }
    if (cv_set_affine(vol, step, origin, err) != 0)
        return ivr_fail_prefix(err, "NIfTI %s", m == &nim->sto_xyz ? "sform" : "qform");
    vol->space = CV_SPACE_RAS;
    return 0;
}

/* Copies volume `volume` (-1 counts as 0) of the loaded voxels, applying
 * scl_slope/scl_inter when they mean something (then the values are float). */
static int nifti_copy_data(const nifti_image *nim, long long volume, cv_type type, cv_volume *vol,
                           ivr_err *err) {
    const int dims[3] = {(int)nim->nx, (int)nim->ny, (int)nim->nz};
    if (cv_volume_alloc(vol, dims, err) != 0)
        return -1;
    size_t n = cv_voxel_count(dims, 1);
    /* nifti_check_shape has checked that every volume's bytes fit in size_t. */
    size_t skip = (size_t)(volume > 0 ? volume : 0) * n * cv_type_size(type);
    cv_decode((const unsigned char *)nim->data + skip, type, cv_host_big_endian(), n, vol->data);
    vol->type = type;
    double slope = nim->scl_slope, inter = nim->scl_inter;
    if (isfinite(slope) && isfinite(inter) && slope != 0 && (slope != 1 || inter != 0)) {
        for (size_t i = 0; i < n; i++)
            vol->data[i] = (float)(vol->data[i] * slope + inter);
        vol->type = CV_FLOAT;
    }
    return 0;
}

int cv_read_nifti(const char *path, long long volume, cv_volume *vol, ivr_err *err) {
    /* nifticlib prints its own diagnostics otherwise; ours name the problem. */
    nifti_set_debug_level(0);
    if (nifti_check_dim0(path, err) != 0)
        return -1;
    nifti_image *nim = nifti_image_read(path, 0);
    if (!nim)
        return ivr_fail(err, "not a readable NIfTI-1/NIfTI-2 header");
    cv_type type = CV_UINT8;
    int rc = -1;
    if (nifti_check_shape(nim, volume, &type, err) != 0 || nifti_check_size(nim, err) != 0)
        goto done;
    if (nifti_image_load(nim) != 0 || !nim->data) {
        ivr_fail(err,
                 "cannot read the NIfTI voxels (%lld x %d bytes): data truncated or "
                 "compressed stream corrupt",
                 (long long)nim->nvox, nim->nbyper);
        goto done;
    }
    if (nifti_copy_data(nim, volume, type, vol, err) != 0)
        goto done;
    if (nifti_geometry(nim, vol, err) != 0)
        goto done;
    rc = 0;
done:
    nifti_image_free(nim);
    return rc;
}

/* The source of an uncompressed file whose values need no scl_slope. */
static int nifti_fill_source(const nifti_image *nim, long long volume, cv_slab_source *src) {
    ivr_err quiet = {0};
    cv_type type;
    if (nifti_check_shape(nim, volume, &type, &quiet) != 0 || nifti_check_size(nim, &quiet) != 0 ||
        nifti_is_gzfile(nim->iname) || strlen(nim->iname) >= sizeof src->path)
        return 0;
    double slope = nim->scl_slope, inter = nim->scl_inter;
    if (isfinite(slope) && isfinite(inter) && slope != 0 && (slope != 1 || inter != 0))
        return 0; /* scaled values: read whole */
    cv_volume_init(&src->geom);
    src->geom.dims[0] = (int)nim->nx;
    src->geom.dims[1] = (int)nim->ny;
    src->geom.dims[2] = (int)nim->nz;
    if (nifti_geometry(nim, &src->geom, &quiet) != 0)
        return 0;
    size_t n = cv_voxel_count(src->geom.dims, cv_type_size(type));
    snprintf(src->path, sizeof src->path, "%s", nim->iname);
    src->offset = (long long)nim->iname_offset +
                  (volume > 0 ? volume : 0) * (long long)n * (long long)cv_type_size(type);
    src->nonfinite_zero = 1; /* as nifti_image_load does to float voxels */
    src->type = type;
    src->geom.type = type;
    src->big_endian = cv_type_size(type) > 1 && nim->byteorder == 2; /* MSB_FIRST */
    return 1;
}

int cv_nifti_source(const char *path, long long volume, cv_slab_source *src) {
    ivr_err quiet = {0};
    nifti_set_debug_level(0);
    if (nifti_check_dim0(path, &quiet) != 0)
        return 0;
    nifti_image *nim = nifti_image_read(path, 0);
    if (!nim)
        return 0;
    int ok = nifti_fill_source(nim, volume, src);
    nifti_image_free(nim);
    return ok;
}
