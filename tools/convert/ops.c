#include "cv_ops.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static size_t ops_index(const int dims[3], size_t x, size_t y, size_t z) {
    return x + (size_t)dims[0] * (y + (size_t)dims[1] * z);
}

int cv_crop(cv_volume *vol, const int box[6], ivr_err *err) {
    static const char xyz[] = "xyz";
    int dims[3];
    for (int a = 0; a < 3; a++) {
        if (box[a] < 0 || box[a + 3] > vol->dims[a] || box[a] >= box[a + 3])
            return ivr_fail(err, "crop %c range [%d,%d) is empty or outside 0..%d", xyz[a], box[a],
                            box[a + 3], vol->dims[a]);
        dims[a] = box[a + 3] - box[a];
    }
    cv_volume out = *vol;
    out.data = NULL;
    if (cv_volume_alloc(&out, dims, err) != 0)
        return -1;
    for (int z = 0; z < dims[2]; z++)
        for (int y = 0; y < dims[1]; y++)
            memcpy(out.data + ops_index(dims, 0, y, z),
                   vol->data + ops_index(vol->dims, box[0], y + box[1], z + box[2]),
                   (size_t)dims[0] * sizeof(float));
    for (int a = 0; a < 3; a++)
        out.origin[a] += box[a] * vol->spacing[a];
    free(vol->data);
    *vol = out;
    return 0;
}

static int ops_is_permutation(const int perm[3]) {
    int seen[3] = {0, 0, 0};
    for (int a = 0; a < 3; a++) {
        if (perm[a] < 0 || perm[a] > 2 || seen[perm[a]]++)
            return 0;
    }
    return 1;
}

int cv_permute(cv_volume *vol, const int perm[3], ivr_err *err) {
    if (!ops_is_permutation(perm))
        return ivr_fail(err, "permute %d,%d,%d is not a permutation of 0,1,2", perm[0], perm[1],
                        perm[2]);
    cv_volume out = *vol;
    int dims[3];
    for (int a = 0; a < 3; a++) {
        dims[a] = vol->dims[perm[a]];
        out.spacing[a] = vol->spacing[perm[a]];
        out.origin[a] = vol->origin[perm[a]];
    }
    out.data = NULL;
    if (cv_volume_alloc(&out, dims, err) != 0)
        return -1;
    /* Strides of the old volume along each new axis. */
    size_t old_stride[3] = {1, (size_t)vol->dims[0], (size_t)vol->dims[0] * vol->dims[1]};
    size_t s0 = old_stride[perm[0]], s1 = old_stride[perm[1]], s2 = old_stride[perm[2]];
    float *dst = out.data;
    for (size_t z = 0; z < (size_t)dims[2]; z++)
        for (size_t y = 0; y < (size_t)dims[1]; y++)
            for (size_t x = 0; x < (size_t)dims[0]; x++)
                *dst++ = vol->data[x * s0 + y * s1 + z * s2];
    free(vol->data);
    *vol = out;
    return 0;
}

void cv_flip(cv_volume *vol, int axis) {
    const int *d = vol->dims;
    size_t stride[3] = {1, (size_t)d[0], (size_t)d[0] * d[1]};
    size_t n = (size_t)d[axis], s = stride[axis];
    size_t lines = cv_voxel_count(d, 1) / n;
    /* Each line along `axis` starts at an index whose axis coordinate is 0. */
    for (size_t l = 0; l < lines; l++) {
        size_t inner = l % s, outer = l / s;
        float *base = vol->data + inner + outer * s * n;
        for (size_t i = 0, j = n - 1; i < j; i++, j--) {
            float t = base[i * s];
            base[i * s] = base[j * s];
            base[j * s] = t;
        }
    }
}

/* Resamples one axis (stride s, n samples) into m samples; the other axes
 * are unchanged. src and dst dims differ only along `axis`. */
static void ops_resample_axis(const float *src, const int sdims[3], float *dst, int axis, int m) {
    int ddims[3] = {sdims[0], sdims[1], sdims[2]};
    ddims[axis] = m;
    size_t sstride[3] = {1, (size_t)sdims[0], (size_t)sdims[0] * sdims[1]};
    size_t dstride[3] = {1, (size_t)ddims[0], (size_t)ddims[0] * ddims[1]};
    size_t n = (size_t)sdims[axis];
    size_t lines = cv_voxel_count(sdims, 1) / n;
    size_t ss = sstride[axis], ds = dstride[axis];
    for (size_t l = 0; l < lines; l++) {
        size_t inner = l % ss, outer = l / ss;
        const float *in = src + inner + outer * ss * n;
        float *out = dst + inner + outer * ds * (size_t)m;
        for (int j = 0; j < m; j++) {
            /* Position of new sample j in old index units. */
            double u = m > 1 ? (double)j * (double)(n - 1) / (double)(m - 1) : 0.0;
            size_t i0 = n > 1 ? (size_t)floor(u) : 0;
            if (i0 + 1 >= n)
                i0 = n > 1 ? n - 2 : 0;
            double t = n > 1 ? u - (double)i0 : 0.0;
            double a = in[i0 * ss], b = n > 1 ? in[(i0 + 1) * ss] : a;
            out[(size_t)j * ds] = (float)(a + t * (b - a));
        }
    }
}

int cv_resample(cv_volume *vol, const int dims[3], ivr_err *err) {
    for (int a = 0; a < 3; a++) {
        if (dims[a] < 1)
            return ivr_fail(err, "resample size %d,%d,%d must be positive", dims[0], dims[1],
                            dims[2]);
    }
    /* Separable: one linear pass per axis is exactly trilinear. */
    for (int a = 0; a < 3; a++) {
        if (dims[a] == vol->dims[a])
            continue;
        cv_volume out = *vol;
        int nd[3] = {vol->dims[0], vol->dims[1], vol->dims[2]};
        nd[a] = dims[a];
        out.data = NULL;
        if (cv_volume_alloc(&out, nd, err) != 0)
            return -1;
        ops_resample_axis(vol->data, vol->dims, out.data, a, dims[a]);
        if (dims[a] > 1)
            out.spacing[a] = vol->spacing[a] * (vol->dims[a] - 1) / (dims[a] - 1);
        free(vol->data);
        *vol = out;
    }
    return 0;
}
