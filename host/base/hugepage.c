#define _DEFAULT_SOURCE /* madvise */
#include "base/hugepage.h"

#include <stdlib.h>
#include <sys/mman.h>

enum { HUGEPAGE_SMALL = 4096, HUGEPAGE_BYTES = 2 << 20 };

void *hugepage_alloc(size_t bytes) {
    bytes = bytes ? bytes : 1;
    size_t align = bytes >= HUGEPAGE_BYTES ? HUGEPAGE_BYTES : HUGEPAGE_SMALL;
    void *p = NULL;
    if (posix_memalign(&p, align, bytes) != 0)
        return NULL;
#ifdef MADV_HUGEPAGE
    if (align == HUGEPAGE_BYTES)
        madvise(p, bytes, MADV_HUGEPAGE); /* advice only: failure changes nothing */
#endif
    return p;
}
