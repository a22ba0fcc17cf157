/* The OpenCL device: platform and device choice, context, queue, and the
 * program built from the kernel sources embedded in the binary. Every OpenCL
 * call is checked and a failure names the call and the error. */
#ifndef IVR_DEVICE_H
#define IVR_DEVICE_H

#define CL_TARGET_OPENCL_VERSION 120
#include <CL/cl.h>

#include <stdio.h>

#include "base/error.h"

typedef struct {
    cl_platform_id platform;
    cl_device_id device;
    cl_context context;
    cl_command_queue queue;
    char name[256];
    cl_device_type type;
    cl_ulong max_alloc;  /* CL_DEVICE_MAX_MEM_ALLOC_SIZE */
    cl_ulong global_mem; /* CL_DEVICE_GLOBAL_MEM_SIZE */
    cl_uint float_width; /* CL_DEVICE_NATIVE_VECTOR_WIDTH_FLOAT: floats per vector register */
    int build_log;       /* -v: build with warnings and print the log (else -w) */
    int build_report;    /* print build notes (rank 0 only, so they come once) */
} ivr_device;

/* "cpu", "gpu" or a device index as printed by device_list (across all
 * platforms, in order); NULL or "" takes the first device. `rank_on_node`
 * spreads ranks round-robin over the matching devices (pass 0 for one rank). */
int device_open(const char *choice, int rank_on_node, ivr_device *dev, ivr_err *err);
void device_close(ivr_device *dev);

/* Prints every platform and device with its index (for --list-devices). */
int device_list(FILE *out, ivr_err *err);

/* Builds a program from the embedded sources named (e.g. {"params.h",
 * "common.cl"}), concatenated in order, with `options` (e.g. -D flags); a
 * name that starts with '#' is itself source (a preprocessor line). If
 * IVR_KERNEL_DIR is set the sources are read from that folder instead, for
 * kernel development. A failed build puts the build log in the message.
 * Warnings are silenced (-w) unless dev->build_log is set; then the log is
 * printed to stderr when dev->build_report is set too. */
int device_build(ivr_device *dev, const char *const *names, int count, const char *options,
                 cl_program *program, ivr_err *err);

/* PoCL's kernel cache: its folder in dir and the number of programs it
 * holds, or -1 when the platform is not PoCL or its cache is off. Comparing
 * the count before and after a build tells whether the build was cold. */
int device_kernel_cache(const ivr_device *dev, char *dir, size_t size);

/* The name of an OpenCL error code, e.g. "CL_OUT_OF_RESOURCES". */
const char *device_error_name(cl_int code);

/* Checks an OpenCL status: 0 if CL_SUCCESS, else fills err with
 * "<what>: <error name>" and returns -1. */
int device_check(cl_int status, const char *what, ivr_err *err);

#endif
