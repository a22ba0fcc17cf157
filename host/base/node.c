/* Sharing a node's cores among its ranks (node.h). */
#include "base/node.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "base/cores.h"

int node_default_binding(void) {
    const char *bound = getenv("OMPI_MCA_orte_bound_at_launch");
    const char *mapping = getenv("OMPI_MCA_rmaps_base_mapping_policy");
    return bound && strcmp(bound, "1") == 0 && !getenv("OMPI_MCA_hwloc_base_binding_policy") &&
           !(mapping && strstr(mapping, "PE=")) && !getenv("OMPI_MCA_rmaps_base_cpus_per_rank") &&
           !getenv("OMPI_MCA_rmaps_base_cpus_per_proc");
}

int node_thread_count(int mine, int node_cores, int node_ranks) {
    int share = node_ranks > 0 ? node_cores / node_ranks : node_cores;
    int threads = share < mine ? share : mine;
    return threads > 0 ? threads : 1;
}

/* A lone rank that Open MPI bound to a core by its own default policy gets
 * the cores its launcher (mpirun or orted, its parent) may use instead,
 * which are the job's (Open MPI 4 picks that core from the whole node, even
 * outside mpirun's own affinity); a binding someone asked for stays. */
static void node_undo_default_binding(core_set *mine) {
    core_set launcher, cgroup;
    if (!node_default_binding() || core_set_of_process(getppid(), &launcher) != 0)
        return;
    if (core_set_of_cgroup(&cgroup) == 0)
        core_set_and(&launcher, &cgroup);
    if (core_set_count(&launcher) > 0 && core_set_bind(&launcher) == 0)
        *mine = launcher;
}

node_share node_share_cores(MPI_Comm comm) {
    node_share share = {1, 0, 1, ""};
    int rank;
    MPI_Comm node;
    MPI_Comm_rank(comm, &rank);
    MPI_Comm_split_type(comm, MPI_COMM_TYPE_SHARED, rank, MPI_INFO_NULL, &node);
    MPI_Comm_size(node, &share.node_ranks);
    MPI_Comm_rank(node, &share.rank_on_node);
    core_set mine, all;
    if (core_set_usable(&mine) != 0) { /* unknown: every online core */
        char list[32];
        snprintf(list, sizeof list, "0-%ld", sysconf(_SC_NPROCESSORS_ONLN) - 1);
        core_set_parse(list, &mine);
    }
    if (share.node_ranks == 1)
        node_undo_default_binding(&mine);
    /* The node's cores are those any of its ranks may use. */
    MPI_Allreduce(mine.bits, all.bits, (int)sizeof all.bits, MPI_BYTE, MPI_BOR, node);
    MPI_Comm_free(&node);
    int threads = node_thread_count(core_set_count(&mine), core_set_count(&all), share.node_ranks);
    core_set_format(&mine, share.cores, sizeof share.cores);
    char text[32];
    snprintf(text, sizeof text, "%d", threads);
    setenv("POCL_MAX_PTHREAD_COUNT", text, 0);
    share.threads = atoi(getenv("POCL_MAX_PTHREAD_COUNT"));
    return share;
}
