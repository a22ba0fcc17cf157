/* The header part of an HDF5 volume (hdf5.h; docs/formats.md: HDF5): the
 * name's file and dataset, the checks (3-D, or 4-D with --volume K; a type
 * ivr keeps; filters the library has) and the geometry, from the VTKHDF
 * image-data layout, else the dataset's `spacing` and `origin` attributes,
 * else unit spacing at 0. Opened with the serial driver: every rank reads
 * the header alone. */
#include "input/hdf5.h"
#include "input/hdf5_types.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

static const char *const hdf5_suffixes[] = {".h5", ".hdf5", ".he5", ".vtkhdf"};

static int hdf5_has_suffix(const char *file, size_t len) {
    for (size_t i = 0; i < sizeof hdf5_suffixes / sizeof *hdf5_suffixes; i++) {
        size_t n = strlen(hdf5_suffixes[i]);
        if (len >= n && !strncmp(file + len - n, hdf5_suffixes[i], n))
            return 1;
    }
    return 0;
}

static int hdf5_is_file(const char *path) {
    struct stat st;
    return stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

/* The HDF5 signature, at 0 or after a user block (512, 1024, ... bytes). */
static int hdf5_has_signature(const char *path) {
    static const unsigned char sig[8] = {0x89, 'H', 'D', 'F', '\r', '\n', 0x1a, '\n'};
    FILE *f = fopen(path, "rb");
    int found = 0;
    for (long at = 0; f && !found && at <= 65536; at = at ? at * 2 : 512) {
        unsigned char b[8];
        found = fseek(f, at, SEEK_SET) == 0 && fread(b, 1, 8, f) == 8 && !memcmp(b, sig, 8);
    }
    if (f)
        fclose(f);
    return found;
}

/* Splits name at its last ":/" into file and dataset ("" when none). */
static int hdf5_split(const char *name, char *file, size_t flen, char *dset, size_t dlen) {
    const char *colon = strstr(name, ":/"), *next;
    while (colon && (next = strstr(colon + 1, ":/")))
        colon = next;
    if (!colon || hdf5_is_file(name)) {
        dset[0] = 0;
        return snprintf(file, flen, "%s", name) < (int)flen ? 0 : -1;
    }
    size_t n = (size_t)(colon - name);
    if (n >= flen || strlen(colon + 1) >= dlen)
        return -1;
    memcpy(file, name, n);
    file[n] = 0;
    snprintf(dset, dlen, "%s", colon + 1);
    return 0;
}

int hdf5_is_name(const char *name) {
    char file[IVR_PATH_LEN], dset[IVR_DATASET_LEN];
    if (hdf5_split(name, file, sizeof file, dset, sizeof dset) != 0)
        return 0;
    if (dset[0] && hdf5_is_file(file))
        return 1;
    return hdf5_has_suffix(file, strlen(file)) || (hdf5_is_file(file) && hdf5_has_signature(file));
}

void hdf5_quiet(void) {
    H5Eset_auto2(H5E_DEFAULT, NULL, NULL);
}

static herr_t hdf5_first_error(unsigned n, const H5E_error2_t *e, void *data) {
    char **why = data;
    if (n == 0 && e->desc)
        snprintf(why[0], (size_t)(why[1] - why[0]), "%s", e->desc);
    return 0;
}

void hdf5_why(char *why, size_t len) {
    char *span[2] = {why, why + len};
    snprintf(why, len, "no reason given");
    H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, hdf5_first_error, span); /* innermost first */
    H5Eclear2(H5E_DEFAULT);
}

/* What one header read holds open. */
typedef struct {
    const char *file, *dset;
    hid_t fid, did, space, type, dcpl;
    int rank;
    int volume; /* --volume K, or -1 */
    hsize_t ext[H5S_MAX_RANK];
} hdf5_ctx;

static void hdf5_ctx_close(hdf5_ctx *h) {
    if (h->dcpl >= 0)
        H5Pclose(h->dcpl);
    if (h->type >= 0)
        H5Tclose(h->type);
    if (h->space >= 0)
        H5Sclose(h->space);
    if (h->did >= 0)
        H5Dclose(h->did);
    if (h->fid >= 0)
        H5Fclose(h->fid);
}

static int hdf5_open_file(hdf5_ctx *h, ivr_err *err) {
    char why[256];
    if (!hdf5_is_file(h->file))
        return ivr_fail(err, "%s: cannot open HDF5 file: %s", h->file,
                        errno ? strerror(errno) : "not a regular file");
    if (!hdf5_has_signature(h->file))
        return ivr_fail(err, "%s: not an HDF5 file (no HDF5 signature)", h->file);
    h->fid = H5Fopen(h->file, H5F_ACC_RDONLY, H5P_DEFAULT);
    if (h->fid < 0) {
        hdf5_why(why, sizeof why);
        return ivr_fail(err, "%s: cannot open as HDF5 (truncated or damaged?): %s", h->file, why);
    }
    return 0;
}

/* The 3-D datasets found while visiting the file. */
typedef struct {
    int count;
    char first[IVR_DATASET_LEN], list[512];
} hdf5_found;

static herr_t hdf5_visit(hid_t g, const char *name, const H5L_info_t *info, void *data) {
    hdf5_found *f = data;
    if (info->type != H5L_TYPE_HARD)
        return 0;
    hid_t o = H5Oopen(g, name, H5P_DEFAULT);
    if (o < 0)
        return 0;
    if (H5Iget_type(o) == H5I_DATASET) {
        hid_t s = H5Dget_space(o);
        if (s >= 0 && H5Sget_simple_extent_ndims(s) == 3) {
            if (f->count++ == 0)
                snprintf(f->first, sizeof f->first, "/%s", name);
            size_t n = strlen(f->list);
            if (n + strlen(name) + 4 < sizeof f->list)
                snprintf(f->list + n, sizeof f->list - n, "%s/%s", n ? ", " : "", name);
        }
        if (s >= 0)
            H5Sclose(s);
    }
    H5Oclose(o);
    return 0;
}

/* FILE alone: its one 3-D dataset. */
static int hdf5_find_dataset(hdf5_ctx *h, char *dset, size_t len, ivr_err *err) {
    hdf5_found f = {0};
    H5Lvisit(h->fid, H5_INDEX_NAME, H5_ITER_NATIVE, hdf5_visit, &f);
    if (f.count == 0)
        return ivr_fail(err, "%s: holds no 3-D dataset", h->file);
    if (f.count > 1)
        return ivr_fail(err, "%s: holds %d 3-D datasets (%s): name one as %s:/PATH", h->file,
                        f.count, f.list, h->file);
    snprintf(dset, len, "%s", f.first);
    return 0;
}

static int hdf5_open_dataset(hdf5_ctx *h, ivr_err *err) {
    char why[256];
    htri_t there = H5Lexists(h->fid, h->dset, H5P_DEFAULT);
    hid_t o = there > 0 ? H5Oopen(h->fid, h->dset, H5P_DEFAULT) : -1;
    H5I_type_t kind = o >= 0 ? H5Iget_type(o) : H5I_BADID;
    if (o >= 0)
        H5Oclose(o);
    H5Eclear2(H5E_DEFAULT);
    if (kind != H5I_DATASET)
        return ivr_fail(err, "%s: no dataset %s in the file%s", h->file, h->dset,
                        o >= 0 ? " (it is a group)" : "");
    hid_t dapl = hdf5_dataset_access();
    h->did = H5Dopen2(h->fid, h->dset, dapl);
    if (h->did < 0)
        hdf5_why(why, sizeof why); /* before H5Pclose clears the error stack */
    H5Pclose(dapl);
    if (h->did < 0 || (h->space = H5Dget_space(h->did)) < 0 ||
        (h->type = H5Dget_type(h->did)) < 0 || (h->dcpl = H5Dget_create_plist(h->did)) < 0) {
        if (h->did >= 0)
            hdf5_why(why, sizeof why);
        return ivr_fail(err, "%s: dataset %s: cannot open: %s", h->file, h->dset, why);
    }
    return 0;
}

static void hdf5_shape_text(const hdf5_ctx *h, char *shape, size_t len) {
    snprintf(shape, len, "%s", h->rank ? "" : "scalar");
    for (int a = 0; a < h->rank && strlen(shape) + 24 < len; a++)
        snprintf(shape + strlen(shape), len - strlen(shape), "%s%llu", a ? "x" : "",
                 (unsigned long long)h->ext[a]);
}

/* 3-D, or 4-D with --volume K inside its first axis (docs/formats.md: HDF5). */
static int hdf5_check_rank(const hdf5_ctx *h, ivr_err *err) {
    char shape[128];
    hdf5_shape_text(h, shape, sizeof shape);
    if (h->rank == 4 && h->volume < 0)
        return ivr_fail(err,
                        "%s: dataset %s is 4-D (%s): ivr renders one 3-D volume of it; pick one "
                        "of its first axis with --volume K (0 <= K < %llu)",
                        h->file, h->dset, shape, (unsigned long long)h->ext[0]);
    if (h->rank == 4 && (hsize_t)h->volume >= h->ext[0])
        return ivr_fail(err, "%s: dataset %s is 4-D (%s): --volume %d is outside 0 .. %llu",
                        h->file, h->dset, shape, h->volume, (unsigned long long)h->ext[0] - 1);
    if (h->rank == 3 && h->volume >= 0)
        return ivr_fail(err,
                        "%s: dataset %s is 3-D (%s), one volume: --volume %d is for 4-D "
                        "datasets; drop it",
                        h->file, h->dset, shape, h->volume);
    if (h->rank != 3 && h->rank != 4)
        return ivr_fail(err, "%s: dataset %s is %d-D (%s): ivr renders 3-D datasets", h->file,
                        h->dset, h->rank, shape);
    return 0;
}

static int hdf5_check_shape(hdf5_ctx *h, ivr_volume_info *info, ivr_err *err) {
    h->rank = H5Sget_simple_extent_ndims(h->space);
    if (h->rank < 0 || h->rank > H5S_MAX_RANK)
        return ivr_fail(err, "%s: dataset %s: not a simple dataspace", h->file, h->dset);
    H5Sget_simple_extent_dims(h->space, h->ext, NULL);
    if (hdf5_check_rank(h, err))
        return -1;
    const hsize_t *ext = h->ext + (h->rank - 3); /* a 4-D dataset's last three axes */
    for (int a = 0; a < 3; a++) {
        if (ext[a] < 1 || ext[a] > (hsize_t)INT32_MAX / 4)
            return ivr_fail(err, "%s: dataset %s: extent %llu along axis %d is not usable", h->file,
                            h->dset, (unsigned long long)ext[a], a + h->rank - 3);
        info->dims[a] = (int)ext[2 - a]; /* C order: the last axis is x, the fastest */
    }
    info->volume_index = h->rank == 4 ? h->volume : -1;
    return 0;
}

static const char *hdf5_order_name(hid_t type) {
    H5T_order_t o = H5Tget_order(type);
    return o == H5T_ORDER_BE ? "big-endian" : o == H5T_ORDER_LE ? "little-endian" : "";
}

/* The file's type as ivr keeps it; `what` names it for the note. */
static int hdf5_check_type(hdf5_ctx *h, ivr_volume_info *info, char *what, size_t len,
                           ivr_err *err) {
    H5T_class_t cls = H5Tget_class(h->type);
    size_t size = H5Tget_size(h->type);
    int is_signed = cls == H5T_INTEGER && H5Tget_sign(h->type) == H5T_SGN_2;
    const char *order = size > 1 ? hdf5_order_name(h->type) : "";
    if (cls == H5T_INTEGER && size == 1 && !is_signed)
        info->type = IVR_U8;
    else if (cls == H5T_INTEGER && size == 2)
        info->type = is_signed ? IVR_I16 : IVR_U16;
    else if (cls == H5T_FLOAT && (size == 4 || size == 8))
        info->type = IVR_F32;
    else
        return ivr_fail(err,
                        "%s: dataset %s: unsupported type (%s %s, %zu bytes): ivr reads uint8, "
                        "uint16, int16, float32 and float64",
                        h->file, h->dset,
                        cls == H5T_INTEGER ? (is_signed ? "signed integer" : "unsigned integer")
                        : cls == H5T_FLOAT ? "float"
                                           : "not a number",
                        order, size);
    snprintf(what, len, "%s%s%zu%s%s%s",
             cls == H5T_FLOAT ? "float"
             : is_signed      ? "int"
                              : "uint",
             "", size * 8, *order ? " " : "", order,
             cls == H5T_FLOAT && size == 8 ? " (read as float32)" : "");
    return 0;
}

/* Every filter of a chunked dataset must be in this library. */
static int hdf5_check_filters(hdf5_ctx *h, char *what, size_t len, ivr_err *err) {
    int n = H5Pget_nfilters(h->dcpl);
    what[0] = 0;
    for (int i = 0; i < n; i++) {
        unsigned flags = 0, conf = 0;
        size_t nv = 0;
        char name[64] = "";
        H5Z_filter_t id =
            H5Pget_filter2(h->dcpl, (unsigned)i, &flags, &nv, NULL, sizeof name, name, &conf);
        if (id < 0 || H5Zfilter_avail(id) <= 0) {
            H5Eclear2(H5E_DEFAULT);
            return ivr_fail(err,
                            "%s: dataset %s needs HDF5 filter %d (%s), which this HDF5 library "
                            "does not have",
                            h->file, h->dset, (int)id, name[0] ? name : "unnamed");
        }
        size_t at = strlen(what);
        snprintf(what + at, len - at, "%s%s", at ? "+" : ", ", name[0] ? name : "filter");
    }
    return 0;
}

static void hdf5_layout_note(hdf5_ctx *h, ivr_volume_info *info, const char *filters, char *out,
                             size_t len) {
    H5D_layout_t lay = H5Pget_layout(h->dcpl);
    if (lay == H5D_CHUNKED) {
        hsize_t c[4] = {1, 1, 1, 1};
        int n = H5Pget_chunk(h->dcpl, 4, c) == 4 ? 4 : 3;
        const hsize_t *k = c + (n - 3); /* z, y, x; a 4-D chunk's first extent before */
        info->chunk_bytes =
            (size_t)(c[0] * c[1] * c[2] * (n == 4 ? c[3] : 1)) * voxel_type_size(info->type);
        char first[32] = "";
        if (n == 4)
            snprintf(first, sizeof first, "%llux", (unsigned long long)c[0]);
        snprintf(out, len, "chunked %s%llux%llux%llu (%sz,y,x)%s", first, (unsigned long long)k[0],
                 (unsigned long long)k[1], (unsigned long long)k[2], n == 4 ? "k," : "", filters);
    } else {
        snprintf(out, len, "%s", lay == H5D_COMPACT ? "compact" : "contiguous");
    }
}

/* A contiguous dataset's bytes must lie inside the file. */
static int hdf5_check_extent(hdf5_ctx *h, ivr_err *err) {
    haddr_t at = H5Dget_offset(h->did);
    hsize_t bytes = H5Dget_storage_size(h->did);
    H5Eclear2(H5E_DEFAULT);
    struct stat st;
    if (at == HADDR_UNDEF || stat(h->file, &st) != 0)
        return 0;
    if ((unsigned long long)at + bytes > (unsigned long long)st.st_size)
        return ivr_fail(err,
                        "%s: dataset %s: truncated: its data ends at byte %llu but the file has "
                        "%lld",
                        h->file, h->dset, (unsigned long long)(at + bytes), (long long)st.st_size);
    return 0;
}

/* n numbers of attribute `name` of object obj, as doubles; 1 when found. */
static int hdf5_attr_doubles(hid_t obj, const char *name, double *out, int n, const char *file,
                             const char *dset, ivr_err *err) {
    if (H5Aexists(obj, name) <= 0) {
        H5Eclear2(H5E_DEFAULT);
        return 0;
    }
    hid_t a = H5Aopen(obj, name, H5P_DEFAULT), s = a >= 0 ? H5Aget_space(a) : -1;
    hssize_t count = s >= 0 ? H5Sget_simple_extent_npoints(s) : -1;
    int ok = count == n && H5Aread(a, H5T_NATIVE_DOUBLE, out) >= 0;
    if (s >= 0)
        H5Sclose(s);
    if (a >= 0)
        H5Aclose(a);
    H5Eclear2(H5E_DEFAULT);
    if (!ok) {
        ivr_fail(err, "%s: dataset %s: attribute %s must hold %d numbers", file, dset, name, n);
        return -1;
    }
    return 1;
}

static int hdf5_check_spacing(const hdf5_ctx *h, const ivr_volume_info *info, const char *from,
                              ivr_err *err) {
    for (int a = 0; a < 3; a++)
        if (!(info->spacing[a] > 0) || !isfinite(info->spacing[a]) || !isfinite(info->origin[a]))
            return ivr_fail(err,
                            "%s: dataset %s: %s spacing %g,%g,%g / origin must be finite, "
                            "spacing positive",
                            h->file, h->dset, from, info->spacing[0], info->spacing[1],
                            info->spacing[2]);
    return 0;
}

/* The /VTKHDF group's Type attribute is "ImageData". */
static int hdf5_is_vtkhdf_image(hid_t g) {
    if (H5Aexists(g, "Type") <= 0)
        return 0;
    hid_t a = H5Aopen(g, "Type", H5P_DEFAULT), t = a >= 0 ? H5Aget_type(a) : -1;
    char buf[64] = "";
    int ok = 0;
    if (t >= 0 && H5Tget_class(t) == H5T_STRING) {
        if (H5Tis_variable_str(t) > 0) {
            char *s = NULL;
            hid_t mt = H5Tcopy(H5T_C_S1);
            H5Tset_size(mt, H5T_VARIABLE);
            if (H5Aread(a, mt, &s) >= 0 && s) {
                snprintf(buf, sizeof buf, "%s", s);
                H5free_memory(s);
            }
            H5Tclose(mt);
        } else if (H5Tget_size(t) < sizeof buf) {
            H5Aread(a, t, buf);
        }
        ok = !strncmp(buf, "ImageData", 9);
    }
    if (t >= 0)
        H5Tclose(t);
    if (a >= 0)
        H5Aclose(a);
    return ok;
}

/* VTKHDF ImageData (docs/formats.md: HDF5): the point data's geometry.
 * 1 when it applies. */
static int hdf5_vtkhdf_geometry(hdf5_ctx *h, ivr_volume_info *info, ivr_err *err) {
    if (strncmp(h->dset, "/VTKHDF/PointData/", 18) != 0)
        return 0;
    hid_t g = H5Gopen2(h->fid, "/VTKHDF", H5P_DEFAULT);
    if (g < 0 || !hdf5_is_vtkhdf_image(g)) {
        if (g >= 0)
            H5Gclose(g);
        H5Eclear2(H5E_DEFAULT);
        return 0;
    }
    double ext[6], dir[9];
    const char *names[3] = {"WholeExtent", "Origin", "Spacing"};
    double *dst[3] = {ext, info->origin, info->spacing};
    int rc = 0;
    for (int i = 0; rc == 0 && i < 3; i++) {
        int got = hdf5_attr_doubles(g, names[i], dst[i], i ? 3 : 6, h->file, h->dset, err);
        rc = got < 0 ? -1 : got == 0 ? ivr_fail(err, "%s: /VTKHDF lacks %s", h->file, names[i]) : 0;
    }
    int has_dir = rc == 0 ? hdf5_attr_doubles(g, "Direction", dir, 9, h->file, h->dset, err) : 0;
    rc = has_dir < 0 ? -1 : rc;
    for (int i = 0; rc == 0 && has_dir && i < 9; i++)
        if (dir[i] != (i % 4 == 0 ? 1.0 : 0.0))
            rc = ivr_fail(err,
                          "%s: /VTKHDF Direction is not the identity: ivr renders axis-aligned "
                          "volumes",
                          h->file);
    for (int a = 0; rc == 0 && a < 3; a++) {
        if (ext[2 * a + 1] - ext[2 * a] + 1 != info->dims[a])
            rc = ivr_fail(err,
                          "%s: /VTKHDF WholeExtent %g..%g along axis %d does not match "
                          "dataset %s's %d points",
                          h->file, ext[2 * a], ext[2 * a + 1], a, h->dset, info->dims[a]);
        info->origin[a] += ext[2 * a] * info->spacing[a]; /* the extent's first point */
    }
    H5Gclose(g);
    return rc == 0 ? 1 : -1;
}

/* VTKHDF, else the dataset's spacing and origin (x, y, z), else unit. */
static int hdf5_geometry(hdf5_ctx *h, ivr_volume_info *info, char *from, size_t len, ivr_err *err) {
    for (int a = 0; a < 3; a++)
        info->spacing[a] = 1, info->origin[a] = 0;
    int v = hdf5_vtkhdf_geometry(h, info, err);
    if (v < 0)
        return -1;
    snprintf(from, len, "VTKHDF");
    if (v == 0) {
        int s = hdf5_attr_doubles(h->did, "spacing", info->spacing, 3, h->file, h->dset, err);
        int o = s < 0 ? -1
                      : hdf5_attr_doubles(h->did, "origin", info->origin, 3, h->file, h->dset, err);
        if (s < 0 || o < 0)
            return -1;
        snprintf(from, len, "%s", s || o ? "attributes" : "unit spacing");
    }
    return hdf5_check_spacing(h, info, from, err);
}

static int hdf5_fill(hdf5_ctx *h, ivr_volume_info *info, ivr_err *err) {
    char type[64], filters[96], layout[160], geometry[32];
    if (hdf5_open_dataset(h, err) || hdf5_check_shape(h, info, err) ||
        hdf5_check_type(h, info, type, sizeof type, err) ||
        hdf5_check_filters(h, filters, sizeof filters, err) || hdf5_check_extent(h, err) ||
        hdf5_geometry(h, info, geometry, sizeof geometry, err))
        return -1;
    hdf5_layout_note(h, info, filters, layout, sizeof layout);
    char volume[64] = "";
    if (h->rank == 4)
        snprintf(volume, sizeof volume, " volume %d of %llu (--volume)", h->volume,
                 (unsigned long long)h->ext[0]);
    snprintf(info->source_note, sizeof info->source_note,
             "HDF5 dataset %.160s%s: %.100s, %s, C order (z slowest, x fastest), geometry from %s",
             h->dset, volume, layout, type, geometry);
    return 0;
}

static int hdf5_host_big_endian(void) {
    const unsigned short one = 1;
    unsigned char first;
    memcpy(&first, &one, 1);
    return first == 0;
}

int hdf5_read_header(const char *name, int volume, ivr_volume_info *info, ivr_err *err) {
    ivr_volume_info out;
    memset(&out, 0, sizeof out);
    char dset[IVR_DATASET_LEN];
    if (hdf5_split(name, out.data_path, sizeof out.data_path, dset, sizeof dset) != 0)
        return ivr_fail(err, "%s: name too long", name);
    hdf5_quiet();
    hdf5_ctx h = {.file = out.data_path,
                  .dset = dset,
                  .volume = volume,
                  .fid = -1,
                  .did = -1,
                  .space = -1,
                  .type = -1,
                  .dcpl = -1};
    errno = 0;
    int rc = hdf5_open_file(&h, err);
    if (rc == 0 && !dset[0])
        rc = hdf5_find_dataset(&h, dset, sizeof dset, err);
    if (rc == 0)
        rc = hdf5_fill(&h, &out, err);
    hdf5_ctx_close(&h);
    if (rc != 0)
        return -1;
    out.source = IVR_SOURCE_HDF5;
    snprintf(out.dataset, sizeof out.dataset, "%s", dset);
    out.big_endian = hdf5_host_big_endian();
    *info = out;
    return 0;
}
