/* ivr-roofline: what this machine allows a ray-casting sample and a load
 * (docs/benchmarks.md: Roofline). Each figure is a median of timed runs and
 * is printed only when its result matches the C reference (so a broken
 * kernel cannot report a fast time):
 *   gather     the 8-corner trilinear sample of a 64^3 uint8 brick (fits
 *              the cache) on the OpenCL device, 16-lane packets;
 *   composite  the same with the transfer function and front-to-back
 *              compositing: the best a sample can cost there;
 *   read, copy streaming bandwidth on one core (sum, memcpy) over 8 x the
 *              last-level cache;
 *   packet     a plain packet loop in C, one core, through a 256^3 volume:
 *              an RGBA8 table's nearest entry;
 *   packet-float the same loop with ivr's sample (the float table in pairs,
 *              linear between entries).
 * --check runs tiny cases against the reference and prints no timing. */
#include "roofline.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

typedef struct {
    int check, quick, runs;
    const char *kernels, *only;
} roof_options;

/* Largest differences from the reference each figure may show: the device
 * compiler may fuse multiply-adds elsewhere than the reference; the host
 * packet loop does not. */
static const double roof_limit[4] = {1e-4, 1e-4, 1e-6, 1e-6};
static const char *const roof_what[4] = {"gather", "composite", "packet", "packet-float"};

static int roof_usage(void) {
    fprintf(stderr, "usage: ivr-roofline [--check] [--quick] [--runs N] [--kernels FILE] "
                    "[--only gather,composite,read,copy,packet,packet-float]\n");
    return 2;
}

static int roof_parse(int argc, char **argv, roof_options *o) {
    *o = (roof_options){0, 0, 3, "tools/roofline/roofline.cl", NULL};
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--check"))
            o->check = 1;
        else if (!strcmp(argv[i], "--quick"))
            o->quick = 1;
        else if (!strcmp(argv[i], "--runs") && i + 1 < argc)
            o->runs = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--kernels") && i + 1 < argc)
            o->kernels = argv[++i];
        else if (!strcmp(argv[i], "--only") && i + 1 < argc)
            o->only = argv[++i];
        else
            return -1;
    }
    if (o->runs < 1 || o->runs > 64) {
        fprintf(stderr, "ivr-roofline: --runs must be 1 .. 64\n");
        return -1;
    }
    return 0;
}

static int roof_wanted(const roof_options *o, const char *name) {
    if (!o->only)
        return 1;
    size_t n = strlen(name);
    for (const char *p = o->only; (p = strstr(p, name)); p += n)
        if ((p == o->only || p[-1] == ',') && (p[n] == 0 || p[n] == ','))
            return 1;
    return 0;
}

static void roof_loadavg(void) {
    char text[64] = "unknown";
    FILE *f = fopen("/proc/loadavg", "r");
    if (f) {
        if (!fgets(text, sizeof text, f))
            strcpy(text, "unknown");
        fclose(f);
    }
    char *end = text;
    for (int spaces = 0; *end && *end != '\n'; end++)
        if (*end == ' ' && ++spaces == 3)
            break;
    *end = 0;
    printf("roofline load average: %s\n", text);
}

/* The CPU model (/proc/cpuinfo) and the vector ISA the packet loop was
 * built for, so that the figures name their machine even without make
 * bench's tools/cpu-isa.sh line. */
static void roof_cpu(void) {
    char line[256], model[200] = "unknown";
    FILE *f = fopen("/proc/cpuinfo", "r");
    while (f && fgets(line, sizeof line, f)) {
        char *colon = strchr(line, ':');
        if (!strncmp(line, "model name", 10) && colon) {
            snprintf(model, sizeof model, "%s", colon + 2);
            model[strcspn(model, "\n")] = 0;
            break;
        }
    }
    if (f)
        fclose(f);
    printf("roofline cpu: %s, %ld cores, vector ISA %s\n", model, sysconf(_SC_NPROCESSORS_ONLN),
           roof_packet_isa());
}

/* "roofline NAME: RATE UNIT (median of N: r1 r2 ...; what)" */
static void roof_print(const char *name, double amount, const double *seconds, int runs,
                       double scale, const char *unit, const char *what) {
    double rate[64];
    for (int i = 0; i < runs; i++)
        rate[i] = amount / seconds[i] / scale;
    printf("roofline %s: %.2f %s (median of %d:", name, roof_median(rate, runs), unit, runs);
    for (int i = 0; i < runs; i++)
        printf(" %.2f", rate[i]);
    printf("; %s)\n", what);
    fflush(stdout);
}

/* The result of figure `which` against the reference; 0 when within its limit. */
static int roof_verify(const roof_rays *r, const uint8_t *vol, const void *table, int which,
                       const float *got, int stride, int report) {
    double e = roof_ref_error(r, vol, table, which, got, stride);
    int ok = e <= roof_limit[which];
    if (!ok)
        fprintf(stderr,
                "ivr-roofline: %s: the result differs from the C reference by %g (limit %g): "
                "no figure\n",
                roof_what[which], e, roof_limit[which]);
    else if (report)
        printf("check %s: ok (largest difference %.3g, limit %g, %d x %d rays x %d steps)\n",
               roof_what[which], e, roof_limit[which], r->nu, r->nv, r->steps);
    return ok ? 0 : -1;
}

/* gather (which 0) or composite (1) on the device. */
static int roof_device(roof_cl *cl, const roof_options *o, int which) {
    int side = o->check ? 8 : o->quick ? 16 : 64, rays = o->check ? 8 : o->quick ? 32 : 1024;
    roof_rays r = roof_rays_make(side, rays, rays);
    uint8_t *vol = roof_volume_make(r.dims);
    float table[8 * 256], *out = malloc((size_t)rays * rays * 4 * sizeof(float));
    roof_table_make(table);
    double seconds[64];
    char err[4600];
    int rc = -1;
    if (!vol || !out)
        fprintf(stderr, "ivr-roofline: out of memory\n");
    else if (roof_cl_run(cl, &r, vol, which ? table : NULL, out, o->runs, seconds, err, sizeof err))
        fprintf(stderr, "ivr-roofline: %s\n", err);
    else
        rc = roof_verify(&r, vol, table, which, out, o->check ? 1 : 97, o->check);
    if (rc == 0 && !o->check) {
        char what[160];
        snprintf(what, sizeof what, "%d^3 uint8 brick, %dx%d rays x %d steps, %u device threads",
                 side, rays, rays, r.steps, roof_cl_units(cl));
        roof_print(roof_what[which], roof_rays_samples(&r), seconds, o->runs, 1e6, "M samples/s",
                   what);
    }
    free(out);
    free(vol);
    return rc;
}

/* A host packet loop, one core: which 2 (the RGBA8 table) or 3 (ivr's
 * float table). */
static int roof_packet(const roof_options *o, int which) {
    int side = o->check ? 8 : o->quick ? 32 : 256, rays = o->check ? 8 : o->quick ? 32 : 512;
    roof_rays r = roof_rays_make(side, rays, rays);
    uint8_t *vol = roof_volume_make(r.dims);
    uint32_t table8[256];
    float table[8 * 256], *out = malloc((size_t)rays * rays * 4 * sizeof(float));
    roof_table8_make(table8);
    roof_table_make(table);
    if (!vol || !out) {
        fprintf(stderr, "ivr-roofline: out of memory\n");
        free(vol);
        free(out);
        return -1;
    }
    double seconds[64];
    for (int i = 0; i < o->runs; i++) {
        double t0 = roof_now();
        if (which == 3)
            roof_packet_float_run(&r, vol, table, out);
        else
            roof_packet_run(&r, vol, table8, out);
        seconds[i] = roof_now() - t0;
    }
    const void *ref = which == 3 ? (const void *)table : (const void *)table8;
    int rc = roof_verify(&r, vol, ref, which, out, o->check ? 1 : 97, o->check);
    if (rc == 0 && !o->check) {
        char what[160];
        snprintf(what, sizeof what, "%d^3 uint8 volume, %dx%d rays x %d steps, %s, one core", side,
                 rays, rays, r.steps, roof_packet_isa());
        roof_print(roof_what[which], roof_rays_samples(&r), seconds, o->runs, 1e6, "M samples/s",
                   what);
    }
    free(out);
    free(vol);
    return rc;
}

/* The largest cache the kernel lists for CPU 0 (sysconf's figure is not
 * the cache's size on every VM), 0 if none. */
static size_t roof_llc_bytes(void) {
    size_t best = 0;
    for (int i = 0; i < 8; i++) {
        char path[96], text[32] = "";
        snprintf(path, sizeof path, "/sys/devices/system/cpu/cpu0/cache/index%d/size", i);
        FILE *f = fopen(path, "r");
        if (!f)
            continue;
        char *end = fgets(text, sizeof text, f) ? text : NULL;
        fclose(f);
        size_t v = end ? strtoull(text, &end, 10) : 0;
        v *= end && *end == 'K' ? 1024 : end && *end == 'M' ? 1024 * 1024 : 1;
        best = v > best ? v : best;
    }
    return best;
}

/* 8 x the last-level cache, at least 64 MiB: no pass finds its data cached. */
static size_t roof_stream_bytes(const roof_options *o) {
    if (o->check || o->quick)
        return (size_t)1 << 20;
    size_t bytes = 8 * roof_llc_bytes();
    return bytes < ((size_t)64 << 20) ? (size_t)64 << 20 : bytes;
}

static int roof_memory(const roof_options *o) {
    size_t bytes = roof_stream_bytes(o), n = bytes / 8;
    uint64_t *a = malloc(bytes), *b = malloc(bytes);
    int rc = -1, runs = o->runs > 5 ? o->runs : 5;
    if (!a || !b) {
        fprintf(stderr, "ivr-roofline: out of memory for two buffers of %zu bytes\n", bytes);
        goto done;
    }
    for (size_t i = 0; i < n; i++) /* touched once, so no pass takes page faults */
        a[i] = i, b[i] = 0;
    double seconds[64];
    uint64_t want = (uint64_t)n * (n - 1) / 2;
    for (int i = 0; i < runs; i++) {
        double t0 = roof_now();
        uint64_t s = roof_mem_sum(a, n);
        seconds[i] = roof_now() - t0;
        if (s != want) {
            fprintf(stderr, "ivr-roofline: read: sum %llu, want %llu: no figure\n",
                    (unsigned long long)s, (unsigned long long)want);
            goto done;
        }
    }
    char what[96];
    snprintf(what, sizeof what, "sum of %zu MiB, one core", bytes >> 20);
    if (o->check)
        printf("check read: ok (the sum of 0 .. %zu)\n", n - 1);
    else if (roof_wanted(o, "read"))
        roof_print("read", (double)bytes, seconds, runs, 1e9, "GB/s", what);
    for (int i = 0; i < runs; i++) {
        a[i] = (uint64_t)i * 977u; /* each copy differs from the last */
        double t0 = roof_now();
        roof_mem_copy(b, a, bytes);
        seconds[i] = roof_now() - t0;
        if (memcmp(a, b, bytes)) {
            fprintf(stderr, "ivr-roofline: copy: the copy differs: no figure\n");
            goto done;
        }
    }
    snprintf(what, sizeof what, "memcpy of %zu MiB, one core", bytes >> 20);
    if (o->check)
        printf("check copy: ok (%zu bytes)\n", bytes);
    else if (roof_wanted(o, "copy"))
        roof_print("copy", (double)bytes, seconds, runs, 1e9, "GB/s", what);
    rc = 0;
done:
    free(a);
    free(b);
    return rc;
}

int main(int argc, char **argv) {
    roof_options o;
    if (roof_parse(argc, argv, &o))
        return roof_usage();
    int bad = 0;
    if (!o.check) {
        roof_cpu();
        roof_loadavg();
    }
    if (roof_wanted(&o, "gather") || roof_wanted(&o, "composite")) {
        char err[4600];
        roof_cl *cl = roof_cl_open(o.kernels, err, sizeof err);
        if (!cl) {
            fprintf(stderr, "ivr-roofline: %s\n", err);
            return 1;
        }
        printf("roofline device: %s, %u compute units\n", roof_cl_name(cl), roof_cl_units(cl));
        for (int which = 0; which < 2; which++)
            if (roof_wanted(&o, roof_what[which]))
                bad |= roof_device(cl, &o, which) != 0;
        roof_cl_close(cl);
    }
    if (roof_wanted(&o, "read") || roof_wanted(&o, "copy"))
        bad |= roof_memory(&o) != 0;
    for (int which = 2; which < 4; which++)
        if (roof_wanted(&o, roof_what[which]))
            bad |= roof_packet(&o, which) != 0;
    if (!o.check)
        roof_loadavg();
    return bad ? 1 : 0;
}
