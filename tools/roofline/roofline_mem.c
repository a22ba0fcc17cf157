/* Streaming memory bandwidth on one core (docs/benchmarks.md: Roofline):
 * the limit of a load stage that reads or copies its bytes once. */
#include "roofline.h"

#include <string.h>

/* Four sums, so that the loop is bound by the loads, not by one chain of
 * additions (GCC vectorises each). */
uint64_t roof_mem_sum(const uint64_t *a, size_t n) {
    uint64_t s0 = 0, s1 = 0, s2 = 0, s3 = 0;
    size_t i = 0;
    for (; i + 4 <= n; i += 4) {
        s0 += a[i];
        s1 += a[i + 1];
        s2 += a[i + 2];
        s3 += a[i + 3];
    }
    for (; i < n; i++)
        s0 += a[i];
    return s0 + s1 + s2 + s3;
}

void roof_mem_copy(void *dst, const void *src, size_t bytes) {
    memcpy(dst, src, bytes);
}
