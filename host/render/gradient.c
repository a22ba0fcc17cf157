#include "render/gradient.h"

#include <pthread.h>
#include <stddef.h>

typedef struct {
    const uint8_t *vox;
    int dims[3], z0, z1;
    uint32_t *out;
} gradient_job;

/* The planes z0 .. z1 - 1. */
static void *gradient_run(void *arg) {
    const gradient_job *j = arg;
    const int nx = j->dims[0], ny = j->dims[1], nz = j->dims[2];
    const size_t row = (size_t)nx, plane = (size_t)nx * ny;
    const uint32_t mask = (1u << GRADIENT_FIELD_BITS) - 1;
    for (int z = j->z0; z < j->z1; z++) {
        size_t zm = (size_t)(z > 0 ? z - 1 : z) * plane,
               zp = (size_t)(z + 1 < nz ? z + 1 : z) * plane;
        for (int y = 0; y < ny; y++) {
            size_t ym = (size_t)(y > 0 ? y - 1 : y) * row,
                   yp = (size_t)(y + 1 < ny ? y + 1 : y) * row;
            const uint8_t *here = j->vox + (size_t)z * plane + (size_t)y * row;
            uint32_t *o = j->out + (size_t)z * plane + (size_t)y * row;
            for (int x = 0; x < nx; x++) {
                int gx = here[x + 1 < nx ? x + 1 : x] - here[x > 0 ? x - 1 : x];
                int gy = j->vox[(size_t)z * plane + yp + x] - j->vox[(size_t)z * plane + ym + x];
                int gz = j->vox[zp + (size_t)y * row + x] - j->vox[zm + (size_t)y * row + x];
                o[x] = ((uint32_t)gx & mask) | ((uint32_t)gy & mask) << GRADIENT_FIELD_BITS |
                       (uint32_t)gz << (2 * GRADIENT_FIELD_BITS);
            }
        }
    }
    return NULL;
}

void gradient_pack_u8(const uint8_t *vox, const int dims[3], int threads, uint32_t *out) {
    enum { MAX_THREADS = 64 };
    threads = threads < 1 ? 1 : threads > MAX_THREADS ? MAX_THREADS : threads;
    threads = threads > dims[2] ? dims[2] : threads;
    gradient_job jobs[MAX_THREADS];
    pthread_t ids[MAX_THREADS];
    int started[MAX_THREADS] = {0};
    for (int t = 0; t < threads; t++) {
        jobs[t] = (gradient_job){vox,
                                 {dims[0], dims[1], dims[2]},
                                 dims[2] * t / threads,
                                 dims[2] * (t + 1) / threads,
                                 out};
        started[t] = t > 0 && pthread_create(&ids[t], NULL, gradient_run, &jobs[t]) == 0;
    }
    /* This thread takes job 0, and any job whose thread did not start. */
    for (int t = 0; t < threads; t++)
        if (!started[t])
            gradient_run(&jobs[t]);
    for (int t = 0; t < threads; t++)
        if (started[t])
            pthread_join(ids[t], NULL);
}

const char *gradient_mode_name(gradient_mode mode) {
    return mode == GRADIENT_PACKED ? "packed" : "sampled";
}

const char *gradient_refusal_text(int refusal) {
    static const char *const text[GRADIENT_REFUSAL_COUNT] = {
        "used",
        "the voxels are not 8-bit",
        "above the device's allocation limit",
        "brick and gradients above --mem-limit",
        "out of memory for the gradient buffer",
    };
    return refusal >= 0 && refusal < GRADIENT_REFUSAL_COUNT ? text[refusal] : "unknown";
}

void gradient_use_add(gradient_use *sum, const gradient_use *frame) {
    sum->frames_sampled += frame->frames_sampled;
    sum->frames_packed += frame->frames_packed;
    if (frame->refused > sum->refused)
        sum->refused = frame->refused;
}

size_t gradient_bytes(const size_t dims[3]) {
    return dims[0] * dims[1] * dims[2] * sizeof(uint32_t);
}
