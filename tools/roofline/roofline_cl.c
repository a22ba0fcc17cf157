/* The roofline's OpenCL side (docs/benchmarks.md: Roofline): the first
 * device, as ivr's default, the kernels of tools/roofline/roofline.cl built
 * from the file, and timed runs of one of them. */
#include "roofline.h"

#include <CL/cl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

struct roof_cl {
    cl_device_id device;
    cl_context context;
    cl_command_queue queue;
    cl_program program;
    char name[256];
    cl_uint units;
};

static char *roof_read_file(const char *path, char *err, size_t size) {
    FILE *f = fopen(path, "rb");
    if (!f) {
        snprintf(err, size, "cannot open the kernels %s", path);
        return NULL;
    }
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    rewind(f);
    char *text = n >= 0 ? malloc((size_t)n + 1) : NULL;
    if (!text || fread(text, 1, (size_t)n, f) != (size_t)n) {
        snprintf(err, size, "cannot read the kernels %s", path);
        free(text);
        fclose(f);
        return NULL;
    }
    text[n] = 0;
    fclose(f);
    return text;
}

static int roof_build(roof_cl *cl, const char *path, char *err, size_t size) {
    char *text = roof_read_file(path, err, size);
    if (!text)
        return -1;
    cl_int st;
    const char *src = text;
    cl->program = clCreateProgramWithSource(cl->context, 1, &src, NULL, &st);
    free(text);
    if (st != CL_SUCCESS) {
        snprintf(err, size, "clCreateProgramWithSource: error %d", st);
        return -1;
    }
    if (clBuildProgram(cl->program, 1, &cl->device, "-w", NULL, NULL) != CL_SUCCESS) {
        char log[4096] = "";
        clGetProgramBuildInfo(cl->program, cl->device, CL_PROGRAM_BUILD_LOG, sizeof log - 1, log,
                              NULL);
        snprintf(err, size, "%s does not build:\n%s", path, log);
        return -1;
    }
    return 0;
}

roof_cl *roof_cl_open(const char *kernel_file, char *err, size_t size) {
    cl_platform_id platform;
    cl_uint n = 0;
    roof_cl *cl = calloc(1, sizeof *cl);
    if (!cl) {
        snprintf(err, size, "out of memory");
        return NULL;
    }
    if (clGetPlatformIDs(1, &platform, &n) != CL_SUCCESS || n == 0 ||
        clGetDeviceIDs(platform, CL_DEVICE_TYPE_ALL, 1, &cl->device, &n) != CL_SUCCESS || n == 0) {
        snprintf(err, size, "no OpenCL device");
        free(cl);
        return NULL;
    }
    clGetDeviceInfo(cl->device, CL_DEVICE_NAME, sizeof cl->name - 1, cl->name, NULL);
    clGetDeviceInfo(cl->device, CL_DEVICE_MAX_COMPUTE_UNITS, sizeof cl->units, &cl->units, NULL);
    cl_int st;
    cl->context = clCreateContext(NULL, 1, &cl->device, NULL, NULL, &st);
    if (st == CL_SUCCESS)
        cl->queue = clCreateCommandQueue(cl->context, cl->device, 0, &st);
    if (st != CL_SUCCESS) {
        snprintf(err, size, "OpenCL context or queue: error %d", st);
        roof_cl_close(cl);
        return NULL;
    }
    if (roof_build(cl, kernel_file, err, size)) {
        roof_cl_close(cl);
        return NULL;
    }
    return cl;
}

void roof_cl_close(roof_cl *cl) {
    if (!cl)
        return;
    if (cl->program)
        clReleaseProgram(cl->program);
    if (cl->queue)
        clReleaseCommandQueue(cl->queue);
    if (cl->context)
        clReleaseContext(cl->context);
    free(cl);
}

const char *roof_cl_name(const roof_cl *cl) {
    return cl->name;
}

unsigned roof_cl_units(const roof_cl *cl) {
    return cl->units;
}

/* Arguments 0..5 of both kernels: the volume and the rays. */
static cl_int roof_set_rays(cl_kernel k, cl_mem vol, const roof_rays *r) {
    cl_int4 dims = {{r->dims[0], r->dims[1], r->dims[2], 0}};
    cl_float4 ray = {{r->ray[0], r->ray[1], 0, 0}}, dir = {{r->dir[0], r->dir[1], r->dir[2], 0}};
    cl_int st = clSetKernelArg(k, 0, sizeof vol, &vol);
    st |= clSetKernelArg(k, 1, sizeof dims, &dims);
    st |= clSetKernelArg(k, 2, sizeof ray, &ray);
    st |= clSetKernelArg(k, 3, sizeof dir, &dir);
    st |= clSetKernelArg(k, 4, sizeof r->steps, &r->steps);
    st |= clSetKernelArg(k, 5, sizeof r->nu, &r->nu);
    return st;
}

int roof_cl_run(roof_cl *cl, const roof_rays *r, const uint8_t *vol, const float *table, float *out,
                int runs, double *seconds, char *err, size_t size) {
    size_t voxels = (size_t)r->dims[0] * r->dims[1] * r->dims[2] + 4;
    size_t out_bytes = (size_t)r->nu * r->nv * (table ? 4 : 1) * sizeof(float);
    cl_int st;
    cl_kernel k =
        clCreateKernel(cl->program, table ? "roofline_composite" : "roofline_gather", &st);
    cl_mem dvol = NULL, dtab = NULL, dout = NULL;
    int rc = -1;
    if (st != CL_SUCCESS)
        goto done;
    dvol = clCreateBuffer(cl->context, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, voxels, (void *)vol,
                          &st);
    if (st == CL_SUCCESS && table)
        dtab = clCreateBuffer(cl->context, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR,
                              8 * 256 * sizeof(float), (void *)table, &st);
    if (st == CL_SUCCESS)
        dout = clCreateBuffer(cl->context, CL_MEM_WRITE_ONLY, out_bytes, NULL, &st);
    if (st != CL_SUCCESS)
        goto done;
    st = roof_set_rays(k, dvol, r);
    if (table)
        st |= clSetKernelArg(k, 6, sizeof dtab, &dtab);
    st |= clSetKernelArg(k, table ? 7 : 6, sizeof dout, &dout);
    if (st != CL_SUCCESS)
        goto done;
    /* A packet per work item, 4 x 4 packets a work group (as ivr's). */
    size_t global[2] = {(size_t)r->nu / 4, (size_t)r->nv / 4};
    size_t local[2] = {global[0] % 4 ? 1 : 4, global[1] % 4 ? 1 : 4};
    for (int i = -1; i < runs; i++) { /* run -1: the warm-up */
        double t0 = roof_now();
        st = clEnqueueNDRangeKernel(cl->queue, k, 2, NULL, global, local, 0, NULL, NULL);
        if (st == CL_SUCCESS)
            st = clFinish(cl->queue);
        if (st != CL_SUCCESS)
            goto done;
        if (i >= 0)
            seconds[i] = roof_now() - t0;
    }
    st = clEnqueueReadBuffer(cl->queue, dout, CL_TRUE, 0, out_bytes, out, 0, NULL, NULL);
    if (st == CL_SUCCESS)
        rc = 0;
done:
    if (rc)
        snprintf(err, size, "OpenCL run of %s: error %d",
                 table ? "roofline_composite" : "roofline_gather", st);
    if (dout)
        clReleaseMemObject(dout);
    if (dtab)
        clReleaseMemObject(dtab);
    if (dvol)
        clReleaseMemObject(dvol);
    if (k)
        clReleaseKernel(k);
    return rc;
}
