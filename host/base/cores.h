/* Sets of CPU cores: the cores a process may run on (its affinity, within
 * its cgroup's cpuset), read, intersected, counted and written as Linux
 * cpu lists ("0-3,8"). host/base/node.c decides with them how many PoCL threads
 * a rank takes (docs/design.md: Performance). */
#ifndef IVR_CORES_H
#define IVR_CORES_H

#include <stddef.h>
#include <stdint.h>
#include <sys/types.h>

#define CORES_MAX 1024 /* cores beyond this are not seen (glibc's CPU_SETSIZE) */

typedef struct {
    uint64_t bits[CORES_MAX / 64];
} core_set;

int core_set_count(const core_set *set);

/* set &= other. */
void core_set_and(core_set *set, const core_set *other);

/* Parses a Linux cpu list ("0-3,8,10-11", white space at the end allowed,
 * empty allowed). Returns 0, or -1 for anything else or a core >= CORES_MAX. */
int core_set_parse(const char *list, core_set *set);

/* Writes set as a cpu list into text (size bytes); a list that does not
 * fit ends in "...". An empty set is "". */
void core_set_format(const core_set *set, char *text, size_t size);

/* The affinity of process pid (0: this one). Returns 0, or -1. */
int core_set_of_process(pid_t pid, core_set *set);

/* Binds this process (every thread created afterwards) to set. 0 or -1. */
int core_set_bind(const core_set *set);

/* The effective cpuset of this process's cgroup (v1 or v2, mounted at
 * /sys/fs/cgroup). Returns 0, or -1 where there is none to read. */
int core_set_of_cgroup(core_set *set);

/* The cores this process may run on: its affinity, within its cgroup's
 * cpuset where that can be read. Returns 0, or -1. */
int core_set_usable(core_set *set);

#endif
