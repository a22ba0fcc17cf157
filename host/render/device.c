#include "render/device.h"

#include <dirent.h>
#include <stdlib.h>
#include <string.h>

#include "render/kernel_sources.h"
#include "base/textfile.h"

#define MAX_PLATFORMS 16
#define MAX_DEVICES 64
/* A kernel source over this is not one of ours. */
#define DEVICE_MAX_SOURCE_BYTES (4 << 20)

const char *device_error_name(cl_int code) {
    switch (code) {
#define NAME(c)                                                                                    \
    case c:                                                                                        \
        return #c;
        NAME(CL_SUCCESS)
        NAME(CL_DEVICE_NOT_FOUND)
        NAME(CL_DEVICE_NOT_AVAILABLE)
        NAME(CL_COMPILER_NOT_AVAILABLE)
        NAME(CL_MEM_OBJECT_ALLOCATION_FAILURE)
        NAME(CL_OUT_OF_RESOURCES)
        NAME(CL_OUT_OF_HOST_MEMORY)
        NAME(CL_PROFILING_INFO_NOT_AVAILABLE)
        NAME(CL_MEM_COPY_OVERLAP)
        NAME(CL_IMAGE_FORMAT_MISMATCH)
        NAME(CL_IMAGE_FORMAT_NOT_SUPPORTED)
        NAME(CL_BUILD_PROGRAM_FAILURE)
        NAME(CL_MAP_FAILURE)
        NAME(CL_MISALIGNED_SUB_BUFFER_OFFSET)
        NAME(CL_EXEC_STATUS_ERROR_FOR_EVENTS_IN_WAIT_LIST)
        NAME(CL_COMPILE_PROGRAM_FAILURE)
        NAME(CL_LINKER_NOT_AVAILABLE)
        NAME(CL_LINK_PROGRAM_FAILURE)
        NAME(CL_DEVICE_PARTITION_FAILED)
        NAME(CL_KERNEL_ARG_INFO_NOT_AVAILABLE)
        NAME(CL_INVALID_VALUE)
        NAME(CL_INVALID_DEVICE_TYPE)
        NAME(CL_INVALID_PLATFORM)
        NAME(CL_INVALID_DEVICE)
        NAME(CL_INVALID_CONTEXT)
        NAME(CL_INVALID_QUEUE_PROPERTIES)
        NAME(CL_INVALID_COMMAND_QUEUE)
        NAME(CL_INVALID_HOST_PTR)
        NAME(CL_INVALID_MEM_OBJECT)
        NAME(CL_INVALID_IMAGE_FORMAT_DESCRIPTOR)
        NAME(CL_INVALID_IMAGE_SIZE)
        NAME(CL_INVALID_SAMPLER)
        NAME(CL_INVALID_BINARY)
        NAME(CL_INVALID_BUILD_OPTIONS)
        NAME(CL_INVALID_PROGRAM)
        NAME(CL_INVALID_PROGRAM_EXECUTABLE)
        NAME(CL_INVALID_KERNEL_NAME)
        NAME(CL_INVALID_KERNEL_DEFINITION)
        NAME(CL_INVALID_KERNEL)
        NAME(CL_INVALID_ARG_INDEX)
        NAME(CL_INVALID_ARG_VALUE)
        NAME(CL_INVALID_ARG_SIZE)
        NAME(CL_INVALID_KERNEL_ARGS)
        NAME(CL_INVALID_WORK_DIMENSION)
        NAME(CL_INVALID_WORK_GROUP_SIZE)
        NAME(CL_INVALID_WORK_ITEM_SIZE)
        NAME(CL_INVALID_GLOBAL_OFFSET)
        NAME(CL_INVALID_EVENT_WAIT_LIST)
        NAME(CL_INVALID_EVENT)
        NAME(CL_INVALID_OPERATION)
        NAME(CL_INVALID_GL_OBJECT)
        NAME(CL_INVALID_BUFFER_SIZE)
        NAME(CL_INVALID_MIP_LEVEL)
        NAME(CL_INVALID_GLOBAL_WORK_SIZE)
        NAME(CL_INVALID_PROPERTY)
#undef NAME
    case -1001:
        return "CL_PLATFORM_NOT_FOUND_KHR (no OpenCL platform: is pocl-opencl-icd installed?)";
    default:
        return "unknown OpenCL error";
    }
}

int device_check(cl_int status, const char *what, ivr_err *err) {
    if (status == CL_SUCCESS)
        return 0;
    return ivr_fail(err, "OpenCL: %s failed: %s (%d)", what, device_error_name(status), status);
}

/* Every device of every platform, in the order --list-devices prints. */
typedef struct {
    int count;
    cl_platform_id platform[MAX_DEVICES];
    cl_device_id device[MAX_DEVICES];
} device_table;

static int device_enumerate(device_table *table, ivr_err *err) {
    cl_platform_id platforms[MAX_PLATFORMS];
    cl_uint np = 0;
    if (device_check(clGetPlatformIDs(MAX_PLATFORMS, platforms, &np), "clGetPlatformIDs", err))
        return -1;
    table->count = 0;
    for (cl_uint p = 0; p < np && p < MAX_PLATFORMS; p++) {
        cl_device_id devices[MAX_DEVICES];
        cl_uint nd = 0;
        cl_int st = clGetDeviceIDs(platforms[p], CL_DEVICE_TYPE_ALL, MAX_DEVICES, devices, &nd);
        if (st == CL_DEVICE_NOT_FOUND)
            continue;
        if (device_check(st, "clGetDeviceIDs", err))
            return -1;
        for (cl_uint d = 0; d < nd && table->count < MAX_DEVICES; d++) {
            table->platform[table->count] = platforms[p];
            table->device[table->count++] = devices[d];
        }
    }
    if (table->count == 0)
        return ivr_fail(err, "OpenCL: no device found (is pocl-opencl-icd installed?)");
    return 0;
}

int device_list(FILE *out, ivr_err *err) {
    device_table table;
    if (device_enumerate(&table, err))
        return -1;
    for (int i = 0; i < table.count; i++) {
        char pname[256] = "", dname[256] = "";
        cl_device_type type = 0;
        cl_ulong mem = 0;
        cl_uint width = 0;
        clGetPlatformInfo(table.platform[i], CL_PLATFORM_NAME, sizeof pname, pname, NULL);
        clGetDeviceInfo(table.device[i], CL_DEVICE_NAME, sizeof dname, dname, NULL);
        clGetDeviceInfo(table.device[i], CL_DEVICE_TYPE, sizeof type, &type, NULL);
        clGetDeviceInfo(table.device[i], CL_DEVICE_GLOBAL_MEM_SIZE, sizeof mem, &mem, NULL);
        clGetDeviceInfo(table.device[i], CL_DEVICE_NATIVE_VECTOR_WIDTH_FLOAT, sizeof width, &width,
                        NULL);
        fprintf(out, "%d: %s [%s] %s, %.1f GiB, %u floats per vector\n", i, dname, pname,
                type & CL_DEVICE_TYPE_GPU   ? "gpu"
                : type & CL_DEVICE_TYPE_CPU ? "cpu"
                                            : "other",
                mem / 1073741824.0, width);
    }
    return 0;
}

/* Index into the table of the device `choice` names, round-robin by rank. */
static int device_pick(const device_table *table, const char *choice, int rank_on_node,
                       ivr_err *err) {
    if (!choice || !*choice)
        return 0;
    char *end;
    long index = strtol(choice, &end, 10);
    if (*end == 0 && end != choice) {
        if (index < 0 || index >= table->count)
            return ivr_fail(err, "--device %s: there are %d devices (see --list-devices)", choice,
                            table->count);
        return (int)index;
    }
    cl_device_type want;
    if (strcmp(choice, "cpu") == 0)
        want = CL_DEVICE_TYPE_CPU;
    else if (strcmp(choice, "gpu") == 0)
        want = CL_DEVICE_TYPE_GPU;
    else
        return ivr_fail(err, "--device %s: expected cpu, gpu or a device index", choice);
    int matches[MAX_DEVICES], n = 0;
    for (int i = 0; i < table->count; i++) {
        cl_device_type type = 0;
        clGetDeviceInfo(table->device[i], CL_DEVICE_TYPE, sizeof type, &type, NULL);
        if (type & want)
            matches[n++] = i;
    }
    if (n == 0)
        return ivr_fail(err, "--device %s: no such OpenCL device (see --list-devices)", choice);
    return matches[rank_on_node % n];
}

int device_open(const char *choice, int rank_on_node, ivr_device *dev, ivr_err *err) {
    memset(dev, 0, sizeof *dev);
    device_table table;
    if (device_enumerate(&table, err))
        return -1;
    int index = device_pick(&table, choice, rank_on_node, err);
    if (index < 0)
        return -1;
    dev->platform = table.platform[index];
    dev->device = table.device[index];
    clGetDeviceInfo(dev->device, CL_DEVICE_NAME, sizeof dev->name, dev->name, NULL);
    clGetDeviceInfo(dev->device, CL_DEVICE_TYPE, sizeof dev->type, &dev->type, NULL);
    clGetDeviceInfo(dev->device, CL_DEVICE_MAX_MEM_ALLOC_SIZE, sizeof dev->max_alloc,
                    &dev->max_alloc, NULL);
    clGetDeviceInfo(dev->device, CL_DEVICE_GLOBAL_MEM_SIZE, sizeof dev->global_mem,
                    &dev->global_mem, NULL);
    clGetDeviceInfo(dev->device, CL_DEVICE_NATIVE_VECTOR_WIDTH_FLOAT, sizeof dev->float_width,
                    &dev->float_width, NULL);
    cl_int st;
    dev->context = clCreateContext(NULL, 1, &dev->device, NULL, NULL, &st);
    if (device_check(st, "clCreateContext", err))
        return -1;
    dev->queue = clCreateCommandQueue(dev->context, dev->device, 0, &st);
    if (device_check(st, "clCreateCommandQueue", err)) {
        device_close(dev);
        return -1;
    }
    return 0;
}

void device_close(ivr_device *dev) {
    if (dev->queue)
        clReleaseCommandQueue(dev->queue);
    if (dev->context)
        clReleaseContext(dev->context);
    dev->queue = NULL;
    dev->context = NULL;
}

/* Reads kernels/NAME from IVR_KERNEL_DIR (development) into a new string. */
static char *device_read_source_file(const char *dir, const char *name, ivr_err *err) {
    char path[4096], *text;
    int error_number;
    snprintf(path, sizeof path, "%s/%s", dir, name);
    textfile_status st = textfile_read(path, DEVICE_MAX_SOURCE_BYTES, &text, NULL, &error_number);
    if (st != TEXTFILE_OK)
        ivr_fail(err, "IVR_KERNEL_DIR: cannot read %s: %s", path,
                 textfile_reason(st, error_number));
    return text;
}

static const char *device_embedded_source(const char *name) {
    for (const ivr_kernel_source *k = ivr_kernel_sources; k->name; k++)
        if (strcmp(k->name, name) == 0)
            return k->source;
    return NULL;
}

static int device_report_build_failure(ivr_device *dev, cl_program program, cl_int status,
                                       ivr_err *err) {
    char log[8192] = "";
    clGetProgramBuildInfo(program, dev->device, CL_PROGRAM_BUILD_LOG, sizeof log - 1, log, NULL);
    return ivr_fail(err, "OpenCL: kernel build failed: %s\n%s", device_error_name(status), log);
}

static void device_print_build_log(const ivr_device *dev, cl_program program) {
    char log[8192] = "";
    clGetProgramBuildInfo(program, dev->device, CL_PROGRAM_BUILD_LOG, sizeof log - 1, log, NULL);
    if (log[strspn(log, " \t\r\n")])
        fprintf(stderr, "ivr: OpenCL build log:\n%s%s", log,
                log[strlen(log) - 1] == '\n' ? "" : "\n");
}

/* PoCL keeps each program in TOP/XX/REST/ (XX: the first letters of its
 * hash), with TOP from POCL_CACHE_DIR, else $XDG_CACHE_HOME/pocl/kcache,
 * else $HOME/.cache/pocl/kcache. */
static int device_pocl_cache_dir(char *dir, size_t size) {
    const char *env = getenv("POCL_KERNEL_CACHE");
    if (env && !strcmp(env, "0"))
        return -1;
    const char *top = getenv("POCL_CACHE_DIR"), *xdg = getenv("XDG_CACHE_HOME");
    const char *home = getenv("HOME");
    if (top && *top)
        snprintf(dir, size, "%s", top);
    else if (xdg && *xdg)
        snprintf(dir, size, "%s/pocl/kcache", xdg);
    else if (home && *home)
        snprintf(dir, size, "%s/.cache/pocl/kcache", home);
    else
        return -1;
    return 0;
}

static int device_count_entries(const char *dir, int depth) {
    DIR *d = opendir(dir);
    if (!d)
        return 0;
    int n = 0;
    char sub[4096];
    for (struct dirent *e; (e = readdir(d));) {
        if (e->d_name[0] == '.')
            continue;
        if (depth == 0) {
            n++;
            continue;
        }
        if ((size_t)snprintf(sub, sizeof sub, "%s/%s", dir, e->d_name) < sizeof sub)
            n += device_count_entries(sub, depth - 1);
    }
    closedir(d);
    return n;
}

int device_kernel_cache(const ivr_device *dev, char *dir, size_t size) {
    char platform[256] = "";
    clGetPlatformInfo(dev->platform, CL_PLATFORM_NAME, sizeof platform, platform, NULL);
    if (!strstr(platform, "Portable Computing Language") || device_pocl_cache_dir(dir, size))
        return -1;
    return device_count_entries(dir, 1);
}

int device_build(ivr_device *dev, const char *const *names, int count, const char *options,
                 cl_program *program, ivr_err *err) {
    const char *dir = getenv("IVR_KERNEL_DIR");
    const char *sources[16];
    char *owned[16] = {0};
    int rc = -1;
    if (count > 16)
        return ivr_fail(err, "device_build: too many sources");
    for (int i = 0; i < count; i++) {
        if (names[i][0] == '#') {
            sources[i] = names[i]; /* a preprocessor line, not a file */
        } else if (dir && *dir) {
            owned[i] = device_read_source_file(dir, names[i], err);
            sources[i] = owned[i];
        } else {
            sources[i] = device_embedded_source(names[i]);
            if (!sources[i])
                ivr_fail(err, "no embedded kernel named %s", names[i]);
        }
        if (!sources[i])
            goto done;
    }
    cl_int st;
    *program = clCreateProgramWithSource(dev->context, (cl_uint)count, sources, NULL, &st);
    if (device_check(st, "clCreateProgramWithSource", err))
        goto done;
    /* PoCL's compiler prints a bare "N warnings generated." to stderr on
     * every cold build; -w (a standard build option) keeps it quiet. */
    char all[512];
    snprintf(all, sizeof all, "%s%s", dev->build_log ? "" : "-w ", options ? options : "");
    st = clBuildProgram(*program, 1, &dev->device, all, NULL, NULL);
    if (st == CL_SUCCESS && dev->build_log && dev->build_report)
        device_print_build_log(dev, *program);
    if (st != CL_SUCCESS) {
        device_report_build_failure(dev, *program, st, err);
        clReleaseProgram(*program);
        *program = NULL;
        goto done;
    }
    rc = 0;
done:
    for (int i = 0; i < count; i++)
        free(owned[i]);
    return rc;
}
