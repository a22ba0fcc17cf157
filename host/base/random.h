/* The one pseudo-random generator of the project (tests, benchmarks):
 * splitmix64, so that a seed gives the same stream on every rank and every
 * machine and a failure reproduces. Nothing in a render is random. */
#ifndef IVR_RANDOM_H
#define IVR_RANDOM_H

#include <stdint.h>

static inline uint64_t ivr_random_next(uint64_t *state) {
    uint64_t z = (*state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

/* Uniform in [0, 1), 53 bits. */
static inline double ivr_random_unit(uint64_t *state) {
    return (double)(ivr_random_next(state) >> 11) / 9007199254740992.0;
}

#endif
