/* The node a rank runs on: which ranks share its cores, and how many PoCL
 * threads this rank takes of them (docs/design.md: Performance). */
#ifndef IVR_NODE_H
#define IVR_NODE_H

#include <mpi.h>

typedef struct {
    int node_ranks;   /* ranks on this rank's node (MPI_COMM_TYPE_SHARED) */
    int rank_on_node; /* this rank among them */
    int threads;      /* POCL_MAX_PTHREAD_COUNT as set or found */
} node_share;

/* Collective over comm; call before the OpenCL platform is first queried.
 * Each rank gets cores / ranks-on-node PoCL threads, never more than the
 * cores mpirun bound it to, unless the user set POCL_MAX_PTHREAD_COUNT.
 * Open MPI binds a lone rank to one core by default; a lone rank on a node
 * is widened to all of them, since its PoCL threads are meant to use
 * every core. */
node_share node_share_cores(MPI_Comm comm);

#endif
