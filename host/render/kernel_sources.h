/* The kernel sources embedded at build time (tools/embed-kernels.sh). */
#ifndef IVR_KERNEL_SOURCES_H
#define IVR_KERNEL_SOURCES_H

typedef struct {
    const char *name; /* file name under kernels/, e.g. "raycast.cl" */
    const char *source;
} ivr_kernel_source;

extern const ivr_kernel_source ivr_kernel_sources[]; /* ends with {0, 0} */

#endif
