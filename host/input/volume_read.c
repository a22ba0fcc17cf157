/* Serial reader of an index box of a raw volume, and the voxel conversion it
 * shares with the MPI-IO loader. Plain stdio: neither MPI nor Teem (an
 * HDF5 volume goes to hdf5_read.c). */
#include "input/volume.h"
#include "input/hdf5.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/types.h>

/* Bounds the bounce buffer int16 voxels need on their way to float. */
#define READ_CHUNK_BYTES ((size_t)4 << 20)

static int read_host_big_endian(void) {
    const uint16_t one = 1;
    unsigned char first;
    memcpy(&first, &one, 1);
    return first == 0;
}

int volume_needs_swap(const ivr_volume_info *info) {
    return voxel_type_size(info->type) > 1 && !!info->big_endian != read_host_big_endian();
}

/* Loads go through memcpy: file bytes have no alignment and no type. */
static uint16_t read_u16(const unsigned char *p, int swap) {
    uint16_t v;
    memcpy(&v, p, sizeof v);
    return swap ? (uint16_t)((v >> 8) | (v << 8)) : v;
}

static uint32_t read_u32(const unsigned char *p, int swap) {
    uint32_t v;
    memcpy(&v, p, sizeof v);
    if (swap) {
        v = (v >> 24) | ((v >> 8) & 0xff00u) | ((v << 8) & 0xff0000u) | (v << 24);
    }
    return v;
}

static void read_convert_u16(const unsigned char *src, unsigned char *dst, size_t n) {
    for (size_t i = 0; i < n; i++) {
        uint16_t v = read_u16(src + 2 * i, 1);
        memcpy(dst + 2 * i, &v, sizeof v);
    }
}

static void read_convert_u32(const unsigned char *src, unsigned char *dst, size_t n) {
    for (size_t i = 0; i < n; i++) {
        uint32_t v = read_u32(src + 4 * i, 1);
        memcpy(dst + 4 * i, &v, sizeof v);
    }
}

/* int16 -> float is exact: every int16 is a float. */
static void read_convert_i16(const unsigned char *src, unsigned char *dst, size_t n, int swap) {
    for (size_t i = 0; i < n; i++) {
        uint16_t bits = read_u16(src + 2 * i, swap);
        int16_t v;
        memcpy(&v, &bits, sizeof v);
        float f = (float)v;
        memcpy(dst + 4 * i, &f, sizeof f);
    }
}

void voxels_to_memory(ivr_voxel_type type, const void *src, void *dst, size_t n, int swap) {
    const unsigned char *s = src;
    unsigned char *d = dst;
    size_t size = voxel_type_size(type);
    if (type == IVR_I16) {
        read_convert_i16(s, d, n, swap);
    } else if (swap && size == 2) {
        read_convert_u16(s, d, n);
    } else if (swap && size == 4) {
        read_convert_u32(s, d, n);
    } else if (s != d) {
        memmove(d, s, n * size);
    }
}

void volume_mark_missing(const ivr_missing *m, float *v, size_t n) {
    if (!m->active)
        return;
    for (size_t i = 0; i < n; i++) {
        float x = v[i];
        if (isnan(x) || (m->has_fill && x == m->fill))
            v[i] = m->reserved;
        else if (x < m->floor)
            v[i] = m->floor;
    }
}

static int read_check_box(const ivr_volume_info *info, const ivr_box3i *box, ivr_err *err) {
    for (int a = 0; a < 3; a++) {
        if (box->lo[a] < 0 || box->lo[a] > box->hi[a] || box->hi[a] > info->dims[a]) {
            return ivr_fail(err, "%s: box [%d,%d)x[%d,%d)x[%d,%d) is outside the volume %dx%dx%d",
                            info->data_path, box->lo[0], box->hi[0], box->lo[1], box->hi[1],
                            box->lo[2], box->hi[2], info->dims[0], info->dims[1], info->dims[2]);
        }
    }
    return 0;
}

/* One open file, the conversion it needs and the bounce buffer (int16 only:
 * the other types are read straight into the destination and converted in
 * place). */
typedef struct {
    const ivr_volume_info *info;
    FILE *file;
    size_t file_size, mem_size;
    int swap;
    unsigned char *bounce;
    size_t chunk; /* voxels per fread */
} read_ctx;

/* Reads n contiguous file voxels starting at voxel index idx into out. */
static int read_run(read_ctx *ctx, long long idx, size_t n, unsigned char *out, ivr_err *err) {
    const ivr_volume_info *info = ctx->info;
    long long off = info->data_offset + idx * (long long)ctx->file_size;
    if (fseeko(ctx->file, (off_t)off, SEEK_SET) != 0) {
        return ivr_fail(err, "%s: cannot seek to byte %lld: %s", info->data_path, off,
                        strerror(errno));
    }
    while (n > 0) {
        size_t k = n < ctx->chunk ? n : ctx->chunk;
        unsigned char *raw = ctx->bounce ? ctx->bounce : out;
        if (fread(raw, ctx->file_size, k, ctx->file) != k) {
            return ivr_fail(err, "%s: short read near byte %lld (file truncated?)", info->data_path,
                            off);
        }
        voxels_to_memory(info->type, raw, out, k, ctx->swap);
        if (voxel_memory_type(info->type) == IVR_F32)
            volume_mark_missing(&info->missing, (float *)out, k);
        out += k * ctx->mem_size;
        off += (long long)(k * ctx->file_size);
        n -= k;
    }
    return 0;
}

/* x-runs are contiguous in the file; whole rows make y-runs contiguous too,
 * and whole planes make the box one run. */
static int read_runs(read_ctx *ctx, const ivr_box3i *box, unsigned char *out, ivr_err *err) {
    const int *dims = ctx->info->dims;
    int ny = box->hi[1] - box->lo[1], nz = box->hi[2] - box->lo[2];
    size_t run = (size_t)(box->hi[0] - box->lo[0]);
    if ((int)run == dims[0]) {
        run *= (size_t)ny;
        ny = 1;
        if (box->hi[1] - box->lo[1] == dims[1]) {
            run *= (size_t)nz;
            nz = 1;
        }
    }
    for (int z = 0; z < nz; z++) {
        for (int y = 0; y < ny; y++) {
            long long idx =
                ((long long)(box->lo[2] + z) * dims[1] + (box->lo[1] + y)) * dims[0] + box->lo[0];
            if (read_run(ctx, idx, run, out, err) != 0) {
                return -1;
            }
            out += run * ctx->mem_size;
        }
    }
    return 0;
}

int volume_read_box(const ivr_volume_info *info, const ivr_box3i *box, void *dst, ivr_err *err) {
    if (read_check_box(info, box, err) != 0) {
        return -1;
    }
    if (box_voxels(box) == 0) {
        return 0;
    }
    if (info->source == IVR_SOURCE_HDF5) {
        return hdf5_read_box(info, box, dst, err);
    }
    read_ctx ctx = {.info = info,
                    .file_size = voxel_type_size(info->type),
                    .mem_size = voxel_type_size(voxel_memory_type(info->type)),
                    .swap = volume_needs_swap(info)};
    ctx.chunk = READ_CHUNK_BYTES / ctx.file_size;
    if (ctx.file_size != ctx.mem_size) {
        ctx.bounce = malloc(READ_CHUNK_BYTES);
        if (!ctx.bounce) {
            return ivr_fail(err, "%s: out of memory for the read buffer", info->data_path);
        }
    }
    ctx.file = fopen(info->data_path, "rb");
    int rc = ctx.file ? read_runs(&ctx, box, dst, err)
                      : ivr_fail(err, "%s: cannot open: %s", info->data_path, strerror(errno));
    if (ctx.file) {
        fclose(ctx.file);
    }
    free(ctx.bounce);
    return rc;
}
