/* Sharing a node's cores among its ranks (node.h). */
#define _GNU_SOURCE /* sched_getaffinity: how many cores mpirun gave this rank */
#include "base/node.h"

#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

/* The cores this process may run on, widened to the whole node when asked
 * (and allowed). */
static long node_bound_cores(long cores, int widen) {
    cpu_set_t mask;
    long bound = cores;
    if (sched_getaffinity(0, sizeof mask, &mask) == 0)
        bound = CPU_COUNT(&mask);
    if (widen && bound < cores && cores <= CPU_SETSIZE) {
        CPU_ZERO(&mask);
        for (long c = 0; c < cores; c++)
            CPU_SET(c, &mask);
        if (sched_setaffinity(0, sizeof mask, &mask) == 0)
            bound = cores;
    }
    return bound;
}

node_share node_share_cores(MPI_Comm comm) {
    node_share share = {1, 0, 1};
    int rank;
    MPI_Comm node;
    MPI_Comm_rank(comm, &rank);
    MPI_Comm_split_type(comm, MPI_COMM_TYPE_SHARED, rank, MPI_INFO_NULL, &node);
    MPI_Comm_size(node, &share.node_ranks);
    MPI_Comm_rank(node, &share.rank_on_node);
    MPI_Comm_free(&node);
    long cores = sysconf(_SC_NPROCESSORS_ONLN);
    long bound = node_bound_cores(cores, share.node_ranks == 1);
    long threads = cores / share.node_ranks > 0 ? cores / share.node_ranks : 1;
    threads = threads < bound ? threads : bound > 0 ? bound : 1;
    char text[32];
    snprintf(text, sizeof text, "%ld", threads);
    setenv("POCL_MAX_PTHREAD_COUNT", text, 0);
    share.threads = atoi(getenv("POCL_MAX_PTHREAD_COUNT"));
    return share;
}
