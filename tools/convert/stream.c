#define _GNU_SOURCE /* copy_file_range */
#include "cv_stream.h"

#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "cv_codes.h"
#include "input/hdf5.h"
#include "cv_io.h"
#include "cv_order.h"
#include "cv_quant.h"
#include "cv_write.h"

cv_type cv_output_type(const cv_options *opt, const cv_volume *vol) {
    if (opt->has_out_type)
        return opt->out_type;
    if (opt->window.mode != CV_WINDOW_DEFAULT)
        return CV_UINT8;
    return cv_type_natural_output(vol->type);
}

/* Operations that move voxels between planes, or that need all of them. */
static int stream_needs_whole(const cv_options *opt) {
    return opt->generate || opt->info || opt->gen_steps || opt->has_crop || opt->has_permute ||
           opt->flip[0] || opt->flip[1] || opt->flip[2] || opt->has_resample;
}

/* The raw dump's geometry as the flags give it (its voxels unread). */
static cv_volume stream_raw_geometry(const cv_options *opt) {
    cv_volume geom;
    cv_volume_init(&geom);
    memcpy(geom.dims, opt->raw_params.dims, sizeof geom.dims);
    geom.type = opt->raw_params.type;
    return geom;
}

/* No voxel changes: the type kept, no window, no --fill. */
static int stream_keeps_voxels(const cv_options *opt, const cv_volume *geom) {
    double w[2];
    cv_type out = cv_output_type(opt, geom);
    return out == geom->type && cv_convert_check(out, NULL, NULL) == 0 &&
           !cv_window_plan(geom, out, &opt->window, w) && !(w[0] < w[1]) && !opt->has_fill;
}

int cv_stream_prepare(const cv_options *opt, const char *output, cv_stream_plan *plan,
                      ivr_err *err) {
    memset(plan, 0, sizeof *plan);
    if (stream_needs_whole(opt))
        return 0;
    if (opt->raw) {
        cv_volume geom = stream_raw_geometry(opt);
        plan->in_place =
            cv_write_is_detached(output, opt->detached) && stream_keeps_voxels(opt, &geom);
    }
    if (cv_slab_disabled() && !plan->in_place)
        return 0;
    if (cv_write_refuse_input(output, !plan->in_place, opt->detached, opt->input, err) != 0)
        return -1;
    int found = cv_slab_source_find(opt->input, opt->raw ? &opt->raw_params : NULL, &opt->choice,
                                    &plan->src, err);
    if (found <= 0)
        return found;
    /* A detached input's data file is an input too. */
    if (cv_write_refuse_input(output, !plan->in_place, opt->detached, plan->src.path, err) != 0)
        return -1;
    return cv_volume_aligned(&plan->src.geom);
}

typedef struct {
    const cv_options *opt;
    const cv_slab_source *src;
    FILE *in;
    ivr_hdf5_reader *h5; /* an HDF5 source's dataset, instead of in */
    int planes;
    cv_type out;
    double win[2];
    int copy;      /* the stored bytes are the output's (an integer type kept) */
    int use_codes; /* 8- or 16-bit integers: through a table (cv_codes.h) */
    cv_codes codes;
    size_t plane_voxels, missing;
    unsigned char *bytes;
    float *values;
    void *packed;
} stream_ctx;

static void stream_free(stream_ctx *c) {
    if (c->in)
        fclose(c->in);
    hdf5_reader_close(c->h5);
    free(c->bytes);
    free(c->values);
    free(c->packed);
    cv_codes_free(&c->codes);
}

static int stream_open(stream_ctx *c, const cv_options *opt, const cv_slab_source *src,
                       ivr_err *err) {
    memset(c, 0, sizeof *c);
    c->opt = opt;
    c->src = src;
    c->planes = cv_slab_planes(src);
    c->plane_voxels = (size_t)src->geom.dims[0] * (size_t)src->geom.dims[1];
    size_t n = c->plane_voxels * (size_t)c->planes;
    if (src->hdf5 && !(c->h5 = hdf5_reader_open(&src->h5, err)))
        return -1;
    c->in = src->hdf5 ? NULL : fopen(src->path, "rb");
    if (!src->hdf5 && !c->in)
        return ivr_fail(err, "%s: cannot open: %s", src->path, strerror(errno));
    c->bytes = malloc(n * cv_type_size(src->type));
    c->values = malloc(n * sizeof(float));
    c->packed = malloc(n * sizeof(float));
    if (!c->bytes || !c->values || !c->packed)
        return ivr_fail(err, "out of memory for a slab of %d planes", c->planes);
    c->use_codes = cv_codes_fit(src->type);
    if (c->use_codes)
        return cv_codes_init(&c->codes, src->type, src->big_endian, opt->has_fill, opt->fill, err);
    return 0;
}

/* The stored bytes of planes z0 .. z0+nz-1. */
static int stream_bytes(stream_ctx *c, int z0, int nz, ivr_err *err) {
    if (c->h5) /* ivr's messages name the file and the dataset */
        return hdf5_reader_run(c->h5, (size_t)z0 * c->plane_voxels, (size_t)nz * c->plane_voxels,
                               c->bytes, err);
    if (cv_slab_read_bytes(c->in, c->src, z0, nz, c->bytes, err) != 0)
        return ivr_fail_prefix(err, "%s", c->src->path);
    return 0;
}

/* Planes z0.. of the slab as float values, --fill marked missing (NaN). */
static int stream_values(stream_ctx *c, int z0, int nz, ivr_err *err) {
    size_t n = c->plane_voxels * (size_t)nz;
    if (stream_bytes(c, z0, nz, err) != 0)
        return -1;
    cv_decode(c->bytes, c->src->type, c->src->big_endian, n, c->values);
    if (c->src->nonfinite_zero)
        for (size_t i = 0; i < n; i++)
            c->values[i] = isfinite(c->values[i]) ? c->values[i] : 0.0f;
    float fill = (float)c->opt->fill;
    for (size_t i = 0; i < n; i++) {
        if (c->opt->has_fill && c->values[i] == fill)
            c->values[i] = NAN;
        c->missing += isnan(c->values[i]) != 0;
    }
    return 0;
}

/* The codes' histogram, counted once, stands in for both passes. */
static int stream_order_codes(stream_ctx *c, cv_order *o, int refine, ivr_err *err) {
    int nz = c->src->geom.dims[2];
    for (int z = 0; !refine && z < nz; z += c->planes) {
        int k = nz - z < c->planes ? nz - z : c->planes;
        if (stream_bytes(c, z, k, err) != 0)
            return -1;
        cv_codes_count(&c->codes, c->bytes, c->plane_voxels * (size_t)k);
    }
    for (size_t code = 0; code < c->codes.ncodes; code++)
        if (refine)
            cv_order_refine_n(o, c->codes.values[code], c->codes.counts[code]);
        else
            cv_order_count_n(o, c->codes.values[code], c->codes.counts[code]);
    return 0;
}

/* One pass of the percentile window over every slab. */
static int stream_order_pass(stream_ctx *c, cv_order *o, int refine, ivr_err *err) {
    if (c->use_codes)
        return stream_order_codes(c, o, refine, err);
    int nz = c->src->geom.dims[2];
    for (int z = 0; z < nz; z += c->planes) {
        int k = nz - z < c->planes ? nz - z : c->planes;
        if (stream_values(c, z, k, err) != 0)
            return -1;
        size_t n = c->plane_voxels * (size_t)k;
        if (refine)
            cv_order_refine(o, c->values, n);
        else
            cv_order_count(o, c->values, n);
    }
    c->missing = 0;
    return 0;
}

/* The window cv_convert would choose, counting the values when it is the
 * percentile window. */
static int stream_window(stream_ctx *c, ivr_err *err) {
    cv_volume geom = c->src->geom;
    if (!cv_window_plan(&geom, c->out, &c->opt->window, c->win))
        return 0;
    cv_order o;
    if (cv_order_init(&o, CV_AUTO_PERCENT_LO, CV_AUTO_PERCENT_HI, err) != 0)
        return -1;
    int rc = stream_order_pass(c, &o, 0, err);
    if (rc == 0 && cv_order_plan(&o, err) != 0)
        rc = ivr_fail_prefix(err, "%s", c->src->path);
    if (rc == 0)
        rc = stream_order_pass(c, &o, 1, err);
    if (rc == 0)
        cv_order_window(&o, c->win);
    cv_order_free(&o);
    return rc;
}

static void stream_swap16(unsigned char *b, size_t n) {
    for (size_t i = 0; i + 1 < n; i += 2) {
        unsigned char t = b[i];
        b[i] = b[i + 1];
        b[i + 1] = t;
    }
}

/* Bytes that stay as they are go file to file in the kernel (no copy
 * through this process): 1 when done, 0 when the file systems cannot
 * (then the slabs are copied), -1 on an error. */
static int stream_copy_range(FILE *f, stream_ctx *c, ivr_err *err) {
    size_t left = cv_slab_plane_bytes(c->src) * (size_t)c->src->geom.dims[2];
    loff_t from = (loff_t)c->src->offset;
    if (fflush(f) != 0)
        return ivr_fail(err, "cannot write: %s", strerror(errno));
    int first = 1;
    while (left > 0) {
        ssize_t got = copy_file_range(fileno(c->in), &from, fileno(f), NULL,
                                      left < (1u << 30) ? left : (1u << 30), 0);
        if (got < 0 && first &&
            (errno == EXDEV || errno == ENOSYS || errno == EINVAL || errno == EOPNOTSUPP ||
             errno == EBADF))
            return 0;
        if (got <= 0)
            return ivr_fail(err, "cannot copy the voxels of %s: %s", c->src->path,
                            got < 0 ? strerror(errno) : "the file ends early");
        left -= (size_t)got;
        first = 0;
    }
    return 1;
}

/* cv_write_data_fn: every slab, converted and packed, to f. */
static int stream_write(FILE *f, void *ctx, ivr_err *err) {
    stream_ctx *c = ctx;
    if (c->copy && c->in &&
        (cv_type_size(c->out) == 1 || c->src->big_endian == cv_host_big_endian())) {
        int done = stream_copy_range(f, c, err);
        if (done != 0)
            return done < 0 ? -1 : 0;
    }
    int nz = c->src->geom.dims[2];
    size_t osize = cv_type_size(c->out);
    for (int z = 0; z < nz; z += c->planes) {
        int k = nz - z < c->planes ? nz - z : c->planes;
        size_t n = c->plane_voxels * (size_t)k;
        const void *out = c->packed;
        if (c->copy) {
            if (stream_bytes(c, z, k, err) != 0)
                return -1;
            if (osize == 2 && c->src->big_endian != cv_host_big_endian())
                stream_swap16(c->bytes, n * osize);
            out = c->bytes;
        } else if (c->use_codes) {
            if (stream_bytes(c, z, k, err) != 0)
                return -1;
            c->missing += cv_codes_apply(&c->codes, c->bytes, n, c->packed);
        } else {
            if (stream_values(c, z, k, err) != 0)
                return -1;
            cv_convert_values(c->values, n, c->out, c->win);
            cv_pack(c->values, n, c->out, c->packed);
        }
        if (fwrite(out, osize, n, f) != n)
            return ivr_fail(err, "cannot write: %s", strerror(errno));
    }
    return 0;
}

static void stream_summary(const stream_ctx *c, const char *output, const cv_volume *geom,
                           int in_place) {
    printf("%s: %dx%dx%d %s", output, geom->dims[0], geom->dims[1], geom->dims[2],
           cv_type_name(geom->type));
    if (c->win[0] < c->win[1])
        printf(", window %.9g..%.9g", c->win[0], c->win[1]);
    if (c->missing)
        printf(", %zu missing voxels (NaN%s) %s", c->missing, c->opt->has_fill ? " or --fill" : "",
               cv_type_is_integer(geom->type) ? "written as 0: --type float keeps them NaN"
                                              : "written as NaN");
    if (in_place)
        printf(", header only: voxels read in place from %s (byte skip %lld)", c->src->path,
               c->src->offset);
    printf("\n");
}

static int stream_run(stream_ctx *c, const char *output, int in_place, ivr_err *err) {
    const cv_options *opt = c->opt;
    cv_volume geom = c->src->geom;
    if (opt->has_spacing)
        memcpy(geom.spacing, opt->spacing, sizeof geom.spacing);
    if (opt->has_origin)
        memcpy(geom.origin, opt->origin, sizeof geom.origin);
    c->out = cv_output_type(opt, &geom);
    if (cv_convert_check(c->out, NULL, err) != 0 || stream_window(c, err) != 0 ||
        cv_convert_check(c->out, c->win, err) != 0)
        return -1;
    geom.type = c->out;
    int rc;
    if (in_place) {
        cv_write_in_place place = {c->src->path, c->src->offset, c->src->big_endian};
        rc = cv_write_nrrd_in_place(output, &geom, &place, err);
    } else {
        c->copy = c->out == c->src->type && !(c->win[0] < c->win[1]) && !opt->has_fill &&
                  cv_type_is_integer(c->out);
        if (c->use_codes && !c->copy && cv_codes_convert(&c->codes, c->out, c->win, err) != 0)
            return -1;
        rc = cv_write_nrrd_stream(output, &geom, opt->detached, stream_write, c, err);
    }
    if (rc == 0)
        stream_summary(c, output, &geom, in_place);
    return rc;
}

int cv_stream_convert(const cv_options *opt, const cv_stream_plan *plan, const char *output,
                      ivr_err *err) {
    stream_ctx c;
    int rc = stream_open(&c, opt, &plan->src, err);
    if (rc == 0)
        rc = stream_run(&c, output, plan->in_place, err);
    stream_free(&c);
    return rc;
}
