/* The value range scan of the load stage (load.h: load_range; docs/design.md:
 * Value range). Each rank reads its contiguous share of the raw voxels in
 * chunks and either bins them per value (8- and 16-bit data: one pass gives
 * exact min, max and percentiles) or takes their finite min/max and a keyed
 * histogram, refined for AUTO's percentiles in a second pass (float data).
 * Both histograms give the auto transfer function's marks. */
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "base/clock.h"
#include "input/hdf5.h"
#include "load/load.h"

#define RANGE_CHUNK_BYTES ((size_t)8 << 20)
#define RANGE_INT_BINS 65536 /* one per 16-bit value */

/* One bin per value of an integer type: 256 for 8-bit data. */
static int range_int_bins(ivr_voxel_type type) {
    return type == IVR_U8 ? 256 : RANGE_INT_BINS;
}

typedef struct {
    const ivr_volume_info *info;
    int fd;
    ivr_hdf5_reader *h5; /* an HDF5 volume's dataset, instead of fd */
    size_t first, count; /* this rank's voxels, in file order */
    size_t file_size;    /* bytes per voxel in the file */
    void *raw;           /* one chunk as read */
    float *values;       /* int16 chunk as float */
    uint64_t bytes_read;
} range_scan;

/* What one pass does with a chunk of n voxels in memory type. */
typedef struct {
    uint64_t *bins;
    int nbins;
    double min, max;
    uint64_t non_finite, nan, fill;
    int has_fill;
    float fill_value; /* as the memory type holds it */
    /* The refining pass: the sub-bins of the coarse bins targets[t]. */
    const int *targets;
    int ntargets;
    uint64_t *const *sub;
} range_acc;

static void range_acc_u16(range_acc *acc, const uint16_t *v, size_t n) {
    for (size_t i = 0; i < n; i++)
        acc->bins[v[i]]++;
}

/* Four counts per value, summed at the end: runs of one value (air) would
 * otherwise wait on each increment's store. A chunk's n fits 32 bits. */
static void range_acc_u8(range_acc *acc, const uint8_t *v, size_t n) {
    uint32_t h[4][256] = {{0}};
    size_t i = 0;
    for (; i + 4 <= n; i += 4)
        h[0][v[i]]++, h[1][v[i + 1]]++, h[2][v[i + 2]]++, h[3][v[i + 3]]++;
    for (; i < n; i++)
        h[0][v[i]]++;
    for (int b = 0; b < 256; b++)
        acc->bins[b] += (uint64_t)h[0][b] + h[1][b] + h[2][b] + h[3][b];
}

/* The refining pass: the low key bits of the values whose top bits are a
 * target (ascending, so one range test rejects most values). */
static void range_acc_refine(range_acc *acc, const float *v, size_t n) {
    if (acc->ntargets == 0)
        return;
    const uint32_t first = (uint32_t)acc->targets[0];
    const uint32_t width = (uint32_t)acc->targets[acc->ntargets - 1] - first;
    for (size_t i = 0; i < n; i++) {
        float x = v[i];
        uint32_t key = range_key(x);
        if ((key >> 16) - first > width || !isfinite(x) || (acc->has_fill && x == acc->fill_value))
            continue;
        for (int t = 0; t < acc->ntargets; t++)
            if ((uint32_t)acc->targets[t] == key >> 16) {
                acc->sub[t][key & 0xffffu]++;
                break;
            }
    }
}

/* int16 data as float: one bin per value. */
static void range_acc_int16(range_acc *acc, const float *v, size_t n) {
    for (size_t i = 0; i < n; i++) {
        float x = v[i];
        if (acc->has_fill && x == acc->fill_value)
            acc->fill++;
        else
            acc->bins[(int)x + 32768]++;
    }
}

/* The first pass over float data: finite min/max, the counts of
 * non-finite and fill values, and the keyed bins (when acc->bins). The
 * extremes are kept as floats, exact for float data. */
static void range_acc_float(range_acc *acc, const float *v, size_t n) {
    float lo = (float)acc->min, hi = (float)acc->max;
    uint64_t *bins = acc->bins;
    for (size_t i = 0; i < n; i++) {
        float x = v[i];
        if (!isfinite(x) || (acc->has_fill && x == acc->fill_value)) {
            acc->non_finite += !isfinite(x);
            acc->nan += isnan(x) != 0;
            acc->fill += isfinite(x);
            continue;
        }
        lo = x < lo ? x : lo;
        hi = x > hi ? x : hi;
        if (bins)
            bins[range_key(x) >> 16]++;
    }
    acc->min = lo, acc->max = hi;
}

/* The fill as the memory type holds it; 0 when no voxel can equal it. */
static int range_fill_of(const ivr_volume_info *info, const range_request *req, float *out) {
    if (!req->has_fill)
        return 0;
    double f = req->fill;
    *out = (float)f;
    if (info->type == IVR_F32)
        return 1;
    double lo = info->type == IVR_I16 ? -32768 : 0, hi = info->type == IVR_U8 ? 255 : 65535;
    hi = info->type == IVR_I16 ? 32767 : hi;
    return f == floor(f) && f >= lo && f <= hi;
}

/* 16-bit unsigned data bins the fill's value too: moved to the count. */
static void range_drop_fill_bin(range_acc *acc) {
    if (!acc->has_fill)
        return;
    uint64_t *b = &acc->bins[(int)acc->fill_value];
    acc->fill += *b;
    *b = 0;
}

/* In memory (the library): voxels idx .. idx + n - 1 of this rank's own
 * block, x fastest, gathered from its strides into dst. */
static void range_copy_block(const ivr_memory_block *b, size_t fsize, size_t idx, size_t n,
                             unsigned char *dst) {
    size_t nx = (size_t)(b->box.hi[0] - b->box.lo[0]), ny = (size_t)(b->box.hi[1] - b->box.lo[1]);
    for (size_t done = 0; done < n;) {
        size_t v = idx + done, x = v % nx, y = v / nx % ny, z = v / nx / ny;
        size_t run = nx - x < n - done ? nx - x : n - done;
        const unsigned char *row = (const unsigned char *)b->data + (long long)y * b->stride[1] +
                                   (long long)z * b->stride[2];
        if (b->stride[0] == (long long)fsize) /* a contiguous row: one copy */
            memcpy(dst + done * fsize, row + (long long)x * b->stride[0], run * fsize);
        else
            for (size_t i = 0; i < run; i++)
                memcpy(dst + (done + i) * fsize, row + (long long)(x + i) * b->stride[0], fsize);
        done += run;
    }
}

/* Reads n voxels from voxel index idx and feeds them to acc. */
static int range_chunk(range_scan *s, size_t idx, size_t n, range_acc *acc, ivr_err *err) {
    const ivr_volume_info *info = s->info;
    size_t bytes = n * s->file_size, done = 0;
    off_t off = (off_t)(info->data_offset + (long long)(idx * s->file_size));
    if (s->h5 && hdf5_reader_run(s->h5, idx, n, s->raw, err) != 0)
        return -1;
    if (info->source == IVR_SOURCE_MEMORY)
        range_copy_block(&info->block, s->file_size, idx, n, s->raw), done = bytes;
    while (!s->h5 && done < bytes) {
        ssize_t got = pread(s->fd, (char *)s->raw + done, bytes - done, off + (off_t)done);
        if (got < 0 && errno == EINTR)
            continue;
        if (got <= 0)
            return ivr_fail(err, "%s: short read near byte %lld (file truncated?)", info->data_path,
                            (long long)(off + (off_t)done));
        done += (size_t)got;
    }
    s->bytes_read += bytes;
    int swap = volume_needs_swap(info);
    if (info->type == IVR_I16) {
        voxels_to_memory(info->type, s->raw, s->values, n, swap);
        range_acc_int16(acc, s->values, n);
    } else {
        voxels_to_memory(info->type, s->raw, s->raw, n, swap);
        if (info->type == IVR_U16)
            range_acc_u16(acc, s->raw, n);
        else if (info->type == IVR_U8)
            range_acc_u8(acc, s->raw, n);
        else if (acc->sub)
            range_acc_refine(acc, s->raw, n);
        else
            range_acc_float(acc, s->raw, n);
    }
    return 0;
}

/* Voxels per chunk: RANGE_CHUNK_BYTES, or the rank's whole share when smaller. */
static size_t range_chunk_voxels(size_t file_size, size_t count) {
    size_t chunk = RANGE_CHUNK_BYTES / file_size;
    return count < chunk ? (count > 0 ? count : 1) : chunk;
}

static int range_pass(range_scan *s, range_acc *acc, ivr_err *err) {
    size_t chunk = range_chunk_voxels(s->file_size, s->count);
    for (size_t i = 0; i < s->count; i += chunk) {
        size_t n = s->count - i < chunk ? s->count - i : chunk;
        if (range_chunk(s, s->first + i, n, acc, err))
            return -1;
    }
    return 0;
}

/* floor(total * rank / ranks) without overflowing. */
static size_t range_share_start(size_t total, int rank, int ranks) {
    size_t r = (size_t)rank, n = (size_t)ranks;
    return total / n * r + total % n * r / n;
}

/* This rank's share of the voxels: 1/N of the file, or its own block in
 * memory (the sums and extremes do not depend on who counts what). */
static void range_share(range_scan *s, int rank, int ranks) {
    const ivr_volume_info *info = s->info;
    size_t total = (size_t)info->dims[0] * (size_t)info->dims[1] * (size_t)info->dims[2];
    if (info->source == IVR_SOURCE_MEMORY) {
        s->first = 0, s->count = box_voxels(&info->block.box);
        return;
    }
    s->first = range_share_start(total, rank, ranks);
    s->count = range_share_start(total, rank + 1, ranks) - s->first;
}

static int range_open(range_scan *s, int rank, int ranks, ivr_err *err) {
    const ivr_volume_info *info = s->info;
    range_share(s, rank, ranks);
    s->file_size = voxel_type_size(info->type);
    s->fd = -1;
    size_t chunk = range_chunk_voxels(s->file_size, s->count);
    s->raw = malloc(chunk * s->file_size);
    s->values = info->type == IVR_I16 ? malloc(chunk * sizeof(float)) : NULL;
    if (!s->raw || (info->type == IVR_I16 && !s->values))
        return ivr_fail(err, "out of memory for the value range scan");
    if (s->count == 0 || info->source == IVR_SOURCE_MEMORY)
        return 0;
    if (info->source == IVR_SOURCE_HDF5) {
        s->h5 = hdf5_reader_open(info, err);
        return s->h5 ? 0 : -1;
    }
    s->fd = open(info->data_path, O_RDONLY);
    if (s->fd < 0)
        return ivr_fail(err, "%s: cannot open: %s", info->data_path, strerror(errno));
    return 0;
}

static void range_close(range_scan *s) {
    if (s->fd >= 0)
        close(s->fd);
    hdf5_reader_close(s->h5);
    free(s->raw);
    free(s->values);
}

/* All ranks learn whether any failed; the ones that did not say so echo. */
static int range_agree(MPI_Comm comm, int failed, ivr_err *err) {
    int any = failed;
    MPI_Allreduce(MPI_IN_PLACE, &any, 1, MPI_INT, MPI_MAX, comm);
    if (any && !failed) {
        ivr_fail(err, "the value range scan failed on another rank");
        if (err)
            err->echo = 1;
    }
    return any ? -1 : 0;
}

/* The auto transfer function's marks from the reduced bins: the same on
 * every rank, for every N and i (range.h: range_marks_of). */
static void range_mark_span(const range_result *out, double *lo, double *hi) {
    *lo = out->lo, *hi = out->hi;
    if (!isfinite(*hi - *lo)) /* a --range LO,HI wider than doubles span: the data's */
        *lo = out->min, *hi = out->max > out->min ? out->max : out->min + 1;
}

static void range_mark_integer(const uint64_t *bins, int nbins, double first, range_result *out) {
    double coarse[RANGE_COARSE_BINS], base, width, lo, hi;
    range_mark_span(out, &lo, &hi);
    int n = range_coarse_integer(bins, nbins, first, lo, hi, coarse, &base, &width);
    range_marks_of(coarse, n, base, width, &out->marks);
}

static void range_mark_keyed(const uint64_t *bins, range_result *out) {
    double coarse[RANGE_COARSE_BINS], base, width, lo, hi;
    range_mark_span(out, &lo, &hi);
    int n = range_coarse_keyed(bins, lo, hi, coarse, &base, &width);
    range_marks_of(coarse, n, base, width, &out->marks);
}

/* 8- and 16-bit data: one pass, one bin per value. 8-bit data keeps the
 * range 0..255 unless --range LO,HI gives one (docs/design.md: Value
 * range); its min, max and counts are measured all the same. */
static int range_integer(MPI_Comm comm, range_scan *s, const range_request *req, range_result *out,
                         ivr_err *err) {
    const int nbins = range_int_bins(s->info->type);
    range_acc acc = {.nbins = nbins};
    acc.has_fill = range_fill_of(s->info, req, &acc.fill_value);
    acc.bins = calloc((size_t)nbins, sizeof *acc.bins);
    int failed = !acc.bins ? ivr_fail(err, "out of memory for the value histogram") != 0
                           : range_pass(s, &acc, err) != 0;
    int rc = range_agree(comm, failed, err);
    if (rc == 0) {
        MPI_Allreduce(MPI_IN_PLACE, acc.bins, nbins, MPI_UINT64_T, MPI_SUM, comm);
        MPI_Allreduce(MPI_IN_PLACE, &acc.fill, 1, MPI_UINT64_T, MPI_SUM, comm); /* int16's */
        if (s->info->type == IVR_U16 || s->info->type == IVR_U8)
            range_drop_fill_bin(&acc); /* of the summed bins: the whole count */
        out->fill = acc.fill;
        double base = s->info->type == IVR_I16 ? -32768 : 0;
        int b0 = 0, b1 = nbins - 1;
        while (b0 < b1 && !acc.bins[b0])
            b0++;
        while (b1 > b0 && !acc.bins[b1])
            b1--;
        out->min = base + b0, out->max = base + b1, out->non_finite = acc.non_finite;
        out->at_min = acc.bins[b0], out->at_max = acc.bins[b1];
        for (int b = b0; b <= b1; b++)
            out->counted += acc.bins[b];
        range_choose(req, acc.bins, nbins, base, 1.0, 0.0, out);
        if (s->info->type == IVR_U8 && req->mode != RANGE_FIXED)
            out->lo = 0, out->hi = 255;
        range_mark_integer(acc.bins, nbins, base, out);
    }
    free(acc.bins);
    return rc;
}

/* How many voxels equal min and max, where the refining pass binned them. */
static void range_count_extremes(const int *targets, uint64_t *const *sub, int n,
                                 range_result *out) {
    const double ends[2] = {out->min, out->max};
    uint64_t *counts[2] = {&out->at_min, &out->at_max};
    for (int e = 0; e < 2; e++) {
        uint32_t key = range_key((float)ends[e]);
        for (int t = 0; t < n; t++)
            if ((uint32_t)targets[t] == key >> 16)
                *counts[e] = sub[t][key & 0xffffu];
    }
}

/* The refining pass over the keyed histogram acc->bins (range.h). */
static int range_refine(MPI_Comm comm, range_scan *s, const range_request *req, range_acc *acc,
                        range_result *out, ivr_err *err) {
    int targets[RANGE_REFINE_BINS];
    int n = range_refine_targets(acc->bins, RANGE_FLOAT_BINS, targets);
    uint64_t *sub[RANGE_REFINE_BINS] = {0};
    uint64_t *all = calloc((size_t)RANGE_REFINE_BINS * RANGE_FLOAT_BINS, sizeof *all);
    for (int t = 0; all && t < n; t++)
        sub[t] = all + (size_t)t * RANGE_FLOAT_BINS;
    range_acc r = *acc;
    r.targets = targets, r.ntargets = n, r.sub = sub;
    int failed = !all ? ivr_fail(err, "out of memory for the value histogram") != 0
                      : range_pass(s, &r, err) != 0;
    int rc = range_agree(comm, failed, err);
    if (rc == 0) {
        MPI_Allreduce(MPI_IN_PLACE, all, RANGE_REFINE_BINS * RANGE_FLOAT_BINS, MPI_UINT64_T,
                      MPI_SUM, comm);
        range_choose_keyed(req, acc->bins, targets, sub, n, out);
        range_count_extremes(targets, sub, n, out);
    }
    free(all);
    return rc;
}

/* Float data: min/max and the keyed histogram in one pass, then for AUTO
 * the refining pass over the bins that hold the percentiles. The keyed
 * bins also give the auto transfer function's marks, for every --range. */
static int range_float(MPI_Comm comm, range_scan *s, const range_request *req, range_result *out,
                       ivr_err *err) {
    range_acc acc = {.min = INFINITY, .max = -INFINITY, .nbins = RANGE_FLOAT_BINS};
    acc.has_fill = range_fill_of(s->info, req, &acc.fill_value);
    acc.bins = calloc(RANGE_FLOAT_BINS, sizeof *acc.bins);
    int failed = !acc.bins ? ivr_fail(err, "out of memory for the value histogram") != 0
                           : range_pass(s, &acc, err) != 0;
    if (range_agree(comm, failed, err)) {
        free(acc.bins);
        return -1;
    }
    MPI_Allreduce(MPI_IN_PLACE, &acc.min, 1, MPI_DOUBLE, MPI_MIN, comm);
    MPI_Allreduce(MPI_IN_PLACE, &acc.max, 1, MPI_DOUBLE, MPI_MAX, comm);
    MPI_Allreduce(MPI_IN_PLACE, &acc.non_finite, 1, MPI_UINT64_T, MPI_SUM, comm);
    MPI_Allreduce(MPI_IN_PLACE, &acc.nan, 1, MPI_UINT64_T, MPI_SUM, comm);
    MPI_Allreduce(MPI_IN_PLACE, &acc.fill, 1, MPI_UINT64_T, MPI_SUM, comm);
    MPI_Allreduce(MPI_IN_PLACE, acc.bins, RANGE_FLOAT_BINS, MPI_UINT64_T, MPI_SUM, comm);
    int any = acc.min <= acc.max, rc = 0;
    out->min = any ? acc.min : 0, out->max = any ? acc.max : 0, out->non_finite = acc.non_finite;
    out->nan = acc.nan, out->fill = acc.fill;
    for (int b = 0; b < RANGE_FLOAT_BINS; b++) /* every finite value not missing */
        out->counted += acc.bins[b];
    if (req->mode != RANGE_AUTO || !(acc.max > acc.min))
        range_choose(req, NULL, 0, 0, 0, 0, out);
    else
        rc = range_refine(comm, s, req, &acc, out, err);
    if (rc == 0)
        range_mark_keyed(acc.bins, out);
    free(acc.bins);
    return rc;
}

size_t load_range_bytes(const ivr_volume_info *info, const range_request *req, int rank,
                        int ranks) {
    range_scan share = {.info = info};
    range_share(&share, rank, ranks);
    size_t fsize = voxel_type_size(info->type), chunk = range_chunk_voxels(fsize, share.count);
    size_t values = info->type == IVR_I16 ? chunk * sizeof(float) : 0;
    size_t bins = (size_t)(info->type == IVR_F32 ? RANGE_FLOAT_BINS : range_int_bins(info->type)) *
                  sizeof(uint64_t);
    if (req->mode == RANGE_AUTO && info->type == IVR_F32) /* the refining pass's, alongside */
        bins += (size_t)RANGE_REFINE_BINS * RANGE_FLOAT_BINS * sizeof(uint64_t);
    /* HDF5: the serial reader's chunk cache and one chunk beside it. */
    size_t hdf5 = info->source == IVR_SOURCE_HDF5 ? IVR_HDF5_CHUNK_CACHE + info->chunk_bytes : 0;
    return chunk * fsize + values + bins + hdf5;
}

/* Every type and every --range reads the file, so that the statistics' min,
 * max, non-finite and fill counts are the data's own (a FIXED range only
 * chooses lo and hi). */
int load_range(MPI_Comm comm, const ivr_volume_info *info, const range_request *req,
               range_result *out, ivr_err *err) {
    double t0 = ivr_now();
    memset(out, 0, sizeof *out);
    int rank, ranks;
    MPI_Comm_rank(comm, &rank);
    MPI_Comm_size(comm, &ranks);
    range_scan s = {.info = info};
    int rc = range_agree(comm, range_open(&s, rank, ranks, err) != 0, err);
    if (rc == 0 && info->type == IVR_F32)
        rc = range_float(comm, &s, req, out, err);
    else if (rc == 0)
        rc = range_integer(comm, &s, req, out, err);
    out->bytes_read = s.bytes_read;
    range_close(&s);
    out->seconds = ivr_now() - t0;
    return rc;
}
