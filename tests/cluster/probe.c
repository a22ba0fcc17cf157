/* What a rank sees on the emulated cluster: "rank R of N on HOST: S ranks on
 * this node" from MPI_Get_processor_name and an MPI_COMM_TYPE_SHARED split,
 * one line per rank in rank order. With "bandwidth MB", rank 0 and the last
 * rank exchange MB megabytes each way and rank 0 prints the rate. */
#include <mpi.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int main(int argc, char **argv) {
    MPI_Init(&argc, &argv);
    int rank, ranks, node_ranks, len;
    char host[MPI_MAX_PROCESSOR_NAME];
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    MPI_Comm_size(MPI_COMM_WORLD, &ranks);
    MPI_Get_processor_name(host, &len);
    MPI_Comm node;
    MPI_Comm_split_type(MPI_COMM_WORLD, MPI_COMM_TYPE_SHARED, rank, MPI_INFO_NULL, &node);
    MPI_Comm_size(node, &node_ranks);
    MPI_Comm_free(&node);
    for (int r = 0; r < ranks; r++) {
        if (r == rank)
            printf("rank %d of %d on %s: %d ranks on this node\n", rank, ranks, host, node_ranks);
        fflush(stdout);
        MPI_Barrier(MPI_COMM_WORLD);
    }
    if (argc == 3 && !strcmp(argv[1], "bandwidth") && ranks > 1) {
        long mb = atol(argv[2]);
        int chunk = 4 << 20, peer = rank == 0 ? ranks - 1 : 0;
        char *buf = calloc(1, (size_t)chunk);
        if (!buf)
            MPI_Abort(MPI_COMM_WORLD, 1);
        MPI_Barrier(MPI_COMM_WORLD);
        double t = MPI_Wtime();
        for (long i = 0; i < mb / 4 && (rank == 0 || rank == ranks - 1); i++) {
            if (rank == 0) {
                MPI_Send(buf, chunk, MPI_CHAR, peer, 0, MPI_COMM_WORLD);
                MPI_Recv(buf, chunk, MPI_CHAR, peer, 0, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
            } else {
                MPI_Recv(buf, chunk, MPI_CHAR, peer, 0, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
                MPI_Send(buf, chunk, MPI_CHAR, peer, 0, MPI_COMM_WORLD);
            }
        }
        t = MPI_Wtime() - t;
        if (rank == 0)
            printf(
                "bandwidth rank 0 <-> rank %d: %.0f MB/s, both ways (%ld MB each way in %.2f s)\n",
                peer, 2.0 * (double)(mb / 4 * 4) / t, mb / 4 * 4, t);
        free(buf);
    }
    MPI_Finalize();
    return 0;
}
