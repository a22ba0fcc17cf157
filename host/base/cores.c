/* Sets of CPU cores (cores.h). */
#define _GNU_SOURCE /* sched_getaffinity, cpu_set_t */
#include "base/cores.h"

#include <ctype.h>
#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static void core_set_add(core_set *set, long core) {
    set->bits[core / 64] |= (uint64_t)1 << (core % 64);
}

static int core_set_has(const core_set *set, long core) {
    return (set->bits[core / 64] >> (core % 64)) & 1;
}

int core_set_count(const core_set *set) {
    int n = 0;
    for (size_t w = 0; w < CORES_MAX / 64; w++)
        n += __builtin_popcountll(set->bits[w]);
    return n;
}

void core_set_and(core_set *set, const core_set *other) {
    for (size_t w = 0; w < CORES_MAX / 64; w++)
        set->bits[w] &= other->bits[w];
}

/* One core number at *p; -1 when there is none or it is out of range. */
static long core_set_number(const char **p) {
    if (!isdigit((unsigned char)**p))
        return -1;
    char *end;
    long n = strtol(*p, &end, 10);
    *p = end;
    return n < CORES_MAX ? n : -1;
}

int core_set_parse(const char *list, core_set *set) {
    memset(set, 0, sizeof *set);
    const char *p = list;
    while (*p && !isspace((unsigned char)*p)) {
        long lo = core_set_number(&p), hi = lo;
        if (*p == '-')
            p++, hi = core_set_number(&p);
        if (lo < 0 || hi < lo)
            return -1;
        for (long c = lo; c <= hi; c++)
            core_set_add(set, c);
        if (*p == ',' && p[1] && !isspace((unsigned char)p[1]))
            p++;
        else if (*p && !isspace((unsigned char)*p))
            return -1;
    }
    while (isspace((unsigned char)*p))
        p++;
    return *p ? -1 : 0;
}

void core_set_format(const core_set *set, char *text, size_t size) {
    size_t used = 0;
    if (size > 0)
        text[0] = '\0';
    for (long c = 0; c < CORES_MAX; c++) {
        if (!core_set_has(set, c))
            continue;
        long hi = c;
        while (hi + 1 < CORES_MAX && core_set_has(set, hi + 1))
            hi++;
        char run[32];
        int n = hi > c ? snprintf(run, sizeof run, "%s%ld-%ld", used ? "," : "", c, hi)
                       : snprintf(run, sizeof run, "%s%ld", used ? "," : "", c);
        if (used + (size_t)n + 4 > size) { /* room for this run, "..." and the end */
            if (used + 4 <= size)
                memcpy(text + used, "...", 4);
            return;
        }
        memcpy(text + used, run, (size_t)n + 1);
        used += (size_t)n;
        c = hi;
    }
}

int core_set_of_process(pid_t pid, core_set *set) {
    cpu_set_t mask;
    if (sched_getaffinity(pid, sizeof mask, &mask) != 0)
        return -1;
    memset(set, 0, sizeof *set);
    for (long c = 0; c < CORES_MAX && c < CPU_SETSIZE; c++)
        if (CPU_ISSET(c, &mask))
            core_set_add(set, c);
    return 0;
}

int core_set_bind(const core_set *set) {
    cpu_set_t mask;
    CPU_ZERO(&mask);
    for (long c = 0; c < CORES_MAX && c < CPU_SETSIZE; c++)
        if (core_set_has(set, c))
            CPU_SET(c, &mask);
    return sched_setaffinity(0, sizeof mask, &mask) == 0 ? 0 : -1;
}

/* The first line of path as a cpu list. */
static int core_set_read(const char *path, core_set *set) {
    FILE *f = fopen(path, "r");
    if (!f)
        return -1;
    char line[8192];
    int ok = fgets(line, sizeof line, f) != NULL && core_set_parse(line, set) == 0;
    fclose(f);
    return ok ? 0 : -1;
}

/* The cgroup path of this process for controller ("cpuset" in v1, "" for
 * the v2 hierarchy) from /proc/self/cgroup, into path. */
static int core_set_cgroup_path(const char *controller, char *path, size_t size) {
    FILE *f = fopen("/proc/self/cgroup", "r");
    if (!f)
        return -1;
    char line[4096];
    int found = -1;
    while (found != 0 && fgets(line, sizeof line, f)) {
        char *list = strchr(line, ':'), *where = list ? strchr(list + 1, ':') : NULL;
        if (!where)
            continue;
        *where++ = '\0';
        list++;
        int match = *controller ? strstr(list, controller) != NULL && strcmp(line, "0") != 0
                                : strcmp(line, "0") == 0 && *list == '\0';
        where[strcspn(where, "\n")] = '\0';
        if (match && strlen(where) < size)
            snprintf(path, size, "%s", where), found = 0;
    }
    fclose(f);
    return found;
}

/* file in the folder root + path or the nearest of its parents that has it
 * (in v2 a cgroup without the cpuset controller has no cpuset files). */
static int core_set_read_up(const char *root, char *path, const char *file, core_set *set) {
    for (;;) {
        char name[4096 + 256];
        snprintf(name, sizeof name, "%s%s/%s", root, path, file);
        if (core_set_read(name, set) == 0)
            return 0;
        char *slash = strrchr(path, '/');
        if (!slash || (slash == path && path[1] == '\0'))
            return -1;
        slash == path ? (void)(path[1] = '\0') : (void)(*slash = '\0');
    }
}

int core_set_of_cgroup(core_set *set) {
    char path[4096];
    if (core_set_cgroup_path("cpuset", path, sizeof path) == 0 &&
        core_set_read_up("/sys/fs/cgroup/cpuset", path, "cpuset.effective_cpus", set) == 0)
        return 0;
    if (core_set_cgroup_path("", path, sizeof path) == 0 &&
        core_set_read_up("/sys/fs/cgroup", path, "cpuset.cpus.effective", set) == 0)
        return 0;
    return -1;
}

int core_set_usable(core_set *set) {
    if (core_set_of_process(0, set) != 0)
        return -1;
    core_set cgroup;
    if (core_set_of_cgroup(&cgroup) == 0) {
        core_set_and(&cgroup, set);
        if (core_set_count(&cgroup) > 0) /* never none: the affinity is the truth */
            *set = cgroup;
    }
    return 0;
}
