/* The value range scan of the load stage (load.h: load_range; docs/design.md:
 * Value range). Each rank reads its contiguous share of the raw voxels in
 * chunks and either bins them per value (16-bit data: one pass gives exact
 * min, max and percentiles) or takes their finite min/max and, for AUTO, bins
 * them over that range in a second pass (float data). */
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "clock.h"
#include "load.h"

#define RANGE_CHUNK_BYTES ((size_t)8 << 20)
#define RANGE_INT_BINS 65536 /* one per 16-bit value */

typedef struct {
    const ivr_volume_info *info;
    int fd;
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
    double base, inv_width; /* float binning: bin = (v - base) * inv_width */
    double min, max;
    uint64_t non_finite;
} range_acc;

static void range_acc_u16(range_acc *acc, const uint16_t *v, size_t n) {
    for (size_t i = 0; i < n; i++)
        acc->bins[v[i]]++;
}

static void range_acc_float(range_acc *acc, const float *v, size_t n, int integer) {
    for (size_t i = 0; i < n; i++) {
        float x = v[i];
        if (!isfinite(x)) {
            acc->non_finite++;
            continue;
        }
        if (integer) { /* int16 as float: one bin per value */
            acc->bins[(int)x + 32768]++;
            continue;
        }
        acc->min = x < acc->min ? x : acc->min;
        acc->max = x > acc->max ? x : acc->max;
        if (acc->bins) {
            double b = floor((x - acc->base) * acc->inv_width);
            int bin = b < 0 ? 0 : b >= acc->nbins ? acc->nbins - 1 : (int)b;
            acc->bins[bin]++;
        }
    }
}

/* Reads n voxels from voxel index idx and feeds them to acc. */
static int range_chunk(range_scan *s, size_t idx, size_t n, range_acc *acc, ivr_err *err) {
    const ivr_volume_info *info = s->info;
    size_t bytes = n * s->file_size, done = 0;
    off_t off = (off_t)(info->data_offset + (long long)(idx * s->file_size));
    while (done < bytes) {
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
        range_acc_float(acc, s->values, n, 1);
    } else {
        voxels_to_memory(info->type, s->raw, s->raw, n, swap);
        if (info->type == IVR_U16)
            range_acc_u16(acc, s->raw, n);
        else
            range_acc_float(acc, s->raw, n, 0);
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

static int range_open(range_scan *s, int rank, int ranks, ivr_err *err) {
    const ivr_volume_info *info = s->info;
    size_t total = (size_t)info->dims[0] * (size_t)info->dims[1] * (size_t)info->dims[2];
    s->first = range_share_start(total, rank, ranks);
    s->count = range_share_start(total, rank + 1, ranks) - s->first;
    s->file_size = voxel_type_size(info->type);
    s->fd = -1;
    size_t chunk = range_chunk_voxels(s->file_size, s->count);
    s->raw = malloc(chunk * s->file_size);
    s->values = info->type == IVR_I16 ? malloc(chunk * sizeof(float)) : NULL;
    if (!s->raw || (info->type == IVR_I16 && !s->values))
        return ivr_fail(err, "out of memory for the value range scan");
    if (s->count == 0)
        return 0;
    s->fd = open(info->data_path, O_RDONLY);
    if (s->fd < 0)
        return ivr_fail(err, "%s: cannot open: %s", info->data_path, strerror(errno));
    return 0;
}

static void range_close(range_scan *s) {
    if (s->fd >= 0)
        close(s->fd);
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

/* 16-bit data: one pass, one bin per value. */
static int range_integer(MPI_Comm comm, range_scan *s, const range_request *req, range_result *out,
                         ivr_err *err) {
    range_acc acc = {.nbins = RANGE_INT_BINS};
    acc.bins = calloc(RANGE_INT_BINS, sizeof *acc.bins);
    int failed = !acc.bins ? ivr_fail(err, "out of memory for the value histogram") != 0
                           : range_pass(s, &acc, err) != 0;
    int rc = range_agree(comm, failed, err);
    if (rc == 0) {
        MPI_Allreduce(MPI_IN_PLACE, acc.bins, RANGE_INT_BINS, MPI_UINT64_T, MPI_SUM, comm);
        MPI_Allreduce(MPI_IN_PLACE, &acc.non_finite, 1, MPI_UINT64_T, MPI_SUM, comm);
        double base = s->info->type == IVR_I16 ? -32768 : 0;
        int b0 = 0, b1 = RANGE_INT_BINS - 1;
        while (b0 < b1 && !acc.bins[b0])
            b0++;
        while (b1 > b0 && !acc.bins[b1])
            b1--;
        out->min = base + b0, out->max = base + b1, out->non_finite = acc.non_finite;
        range_choose(req, acc.bins, RANGE_INT_BINS, base, 1.0, 0.0, out);
    }
    free(acc.bins);
    return rc;
}

/* Float data: min/max, then (AUTO) a histogram over them. */
static int range_float(MPI_Comm comm, range_scan *s, const range_request *req, range_result *out,
                       ivr_err *err) {
    range_acc acc = {.min = INFINITY, .max = -INFINITY};
    if (range_agree(comm, range_pass(s, &acc, err) != 0, err))
        return -1;
    MPI_Allreduce(MPI_IN_PLACE, &acc.min, 1, MPI_DOUBLE, MPI_MIN, comm);
    MPI_Allreduce(MPI_IN_PLACE, &acc.max, 1, MPI_DOUBLE, MPI_MAX, comm);
    MPI_Allreduce(MPI_IN_PLACE, &acc.non_finite, 1, MPI_UINT64_T, MPI_SUM, comm);
    int any = acc.min <= acc.max;
    out->min = any ? acc.min : 0, out->max = any ? acc.max : 0, out->non_finite = acc.non_finite;
    if (req->mode != RANGE_AUTO || !(acc.max > acc.min)) {
        range_choose(req, NULL, 0, 0, 0, 0, out);
        return 0;
    }
    range_acc bin = {.nbins = RANGE_FLOAT_BINS, .base = acc.min, .min = INFINITY, .max = -INFINITY};
    double width = (acc.max - acc.min) / RANGE_FLOAT_BINS;
    bin.inv_width = 1.0 / width;
    bin.bins = calloc(RANGE_FLOAT_BINS, sizeof *bin.bins);
    int failed = !bin.bins ? ivr_fail(err, "out of memory for the value histogram") != 0
                           : range_pass(s, &bin, err) != 0;
    int rc = range_agree(comm, failed, err);
    if (rc == 0) {
        MPI_Allreduce(MPI_IN_PLACE, bin.bins, RANGE_FLOAT_BINS, MPI_UINT64_T, MPI_SUM, comm);
        range_choose(req, bin.bins, RANGE_FLOAT_BINS, acc.min, width, 0.5, out);
    }
    free(bin.bins);
    return rc;
}

size_t load_range_bytes(const ivr_volume_info *info, const range_request *req, int rank,
                        int ranks) {
    if (req->mode == RANGE_FIXED || info->type == IVR_U8)
        return 0;
    size_t total = (size_t)info->dims[0] * (size_t)info->dims[1] * (size_t)info->dims[2];
    size_t count =
        range_share_start(total, rank + 1, ranks) - range_share_start(total, rank, ranks);
    size_t fsize = voxel_type_size(info->type), chunk = range_chunk_voxels(fsize, count);
    size_t values = info->type == IVR_I16 ? chunk * sizeof(float) : 0;
    size_t bins = (info->type == IVR_F32 ? RANGE_FLOAT_BINS : RANGE_INT_BINS) * sizeof(uint64_t);
    return chunk * fsize + values + bins;
}

int load_range(MPI_Comm comm, const ivr_volume_info *info, const range_request *req,
               range_result *out, ivr_err *err) {
    double t0 = ivr_now();
    memset(out, 0, sizeof *out);
    if (req->mode == RANGE_FIXED || info->type == IVR_U8) {
        out->min = info->type == IVR_U8 ? 0 : req->lo;
        out->max = info->type == IVR_U8 ? 255 : req->hi;
        range_choose(req, NULL, 0, 0, 0, 0, out);
        return 0;
    }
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
