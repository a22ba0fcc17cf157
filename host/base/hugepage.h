/* Large buffers the kernels read at random (a brick's voxels, its packed
 * gradients): aligned to 2 MiB and advised for transparent huge pages, so
 * that a ray crossing the volume plane by plane does not miss the TLB at
 * every step (docs/design.md: Performance). */
#ifndef IVR_HUGEPAGE_H
#define IVR_HUGEPAGE_H

#include <stddef.h>

/* bytes of memory, page-aligned (4 KiB below 2 MiB, 2 MiB from there on,
 * with MADV_HUGEPAGE where the system has it); free() releases it. NULL
 * when out of memory. */
void *hugepage_alloc(size_t bytes);

#endif
