/* The one clock every stage's seconds come from (docs/design.md:
 * Statistics): monotonic wall time, so that stage times add up and compare
 * across ranks of one node. Pure. */
#ifndef IVR_CLOCK_H
#define IVR_CLOCK_H

#include <time.h>

static inline double ivr_now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

#endif
