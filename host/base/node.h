/* The node a rank runs on: which ranks share its cores, and how many PoCL
 * threads this rank takes of them (docs/design.md: Performance). */
#ifndef IVR_NODE_H
#define IVR_NODE_H

#include <mpi.h>

#define NODE_CORES_TEXT 64 /* a cpu list; a longer one ends in "..." */

typedef struct {
    int node_ranks;              /* ranks on this rank's node (MPI_COMM_TYPE_SHARED) */
    int rank_on_node;            /* this rank among them */
    int threads;                 /* POCL_MAX_PTHREAD_COUNT as set or found */
    char cores[NODE_CORES_TEXT]; /* the cores this rank runs on, a cpu list ("0-3") */
} node_share;

/* Collective over comm; call before the OpenCL platform is first queried.
 * A rank runs on exactly the cores it is bound to (its affinity, within its
 * cgroup's cpuset: srun --cpu-bind, mpirun --bind-to, PE=, taskset) and
 * takes min(those cores, the node's cores / ranks on the node) PoCL
 * threads, at least one, unless the user set POCL_MAX_PTHREAD_COUNT; the
 * node's cores are those any of its ranks may use. One exception: a rank
 * alone on its node that Open MPI bound to a core by its default policy
 * (no binding asked for) is given the cores of its launcher. */
node_share node_share_cores(MPI_Comm comm);

/* 1 when Open MPI bound this process at launch by its default policy:
 * no --bind-to, no PE=, no cpus-per-rank (read from the environment
 * mpirun gives its ranks). */
int node_default_binding(void);

/* PoCL threads for a rank that may use mine cores, on a node whose ranks
 * may use node_cores together: min(mine, node_cores / node_ranks), >= 1. */
int node_thread_count(int mine, int node_cores, int node_ranks);

#endif
