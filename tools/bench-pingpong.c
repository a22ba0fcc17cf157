/* Point-to-point ping-pong between ranks 0 and 1 (docs/paper.md: A cost
 * model of one frame): the per-message latency alpha and per-byte cost beta
 * that tools/ivr-costmodel's compositing and gathering terms are built of.
 * For each message size, --reps round trips after five warm-ups; prints CSV
 * rows "bytes,median,min": the median and the least one-way seconds (half a
 * round trip) over the repetitions. On a shared machine the least is the
 * transport's own cost, the median adds the waits for the partner to be
 * scheduled. Only ranks 0 and 1 take part.
 *
 *   mpirun -np 2 ivr-bench-pingpong [--reps R] BYTES... */
#include <mpi.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int pingpong_cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* The median one-way seconds of reps round trips of n bytes; t[0] is then
 * the least. */
static double pingpong_time(int rank, char *buf, long n, int reps, double *t) {
    for (int r = -5; r < reps; r++) { /* five warm-ups */
        MPI_Barrier(MPI_COMM_WORLD);
        const double t0 = MPI_Wtime();
        if (rank == 0) {
            MPI_Send(buf, (int)n, MPI_BYTE, 1, 0, MPI_COMM_WORLD);
            MPI_Recv(buf, (int)n, MPI_BYTE, 1, 0, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
        } else if (rank == 1) {
            MPI_Recv(buf, (int)n, MPI_BYTE, 0, 0, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
            MPI_Send(buf, (int)n, MPI_BYTE, 0, 0, MPI_COMM_WORLD);
        }
        if (r >= 0)
            t[r] = 0.5 * (MPI_Wtime() - t0);
    }
    qsort(t, reps, sizeof *t, pingpong_cmp);
    return reps % 2 ? t[reps / 2] : 0.5 * (t[reps / 2 - 1] + t[reps / 2]);
}

int main(int argc, char **argv) {
    MPI_Init(&argc, &argv);
    int rank, ranks, reps = 21, first = 1, rc = 0;
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    MPI_Comm_size(MPI_COMM_WORLD, &ranks);
    if (argc > 2 && !strcmp(argv[1], "--reps")) {
        reps = atoi(argv[2]);
        first = 3;
    }
    long most = 0;
    for (int a = first; a < argc; a++) {
        char *end;
        long n = strtol(argv[a], &end, 10);
        if (*end || n < 0 || n > (1L << 30)) {
            if (rank == 0)
                fprintf(stderr, "bench-pingpong: '%s' is not a byte count in [0, 2^30]\n", argv[a]);
            rc = 1;
        }
        most = n > most ? n : most;
    }
    if (ranks < 2 || reps < 1 || first >= argc) {
        if (rank == 0)
            fprintf(stderr, "usage: mpirun -np 2 ivr-bench-pingpong [--reps R>=1] BYTES...\n");
        rc = 1;
    }
    char *buf = rc ? NULL : calloc(1, (size_t)most + 1);
    double *t = rc ? NULL : malloc(sizeof *t * (size_t)reps);
    if (!rc && (!buf || !t)) {
        fprintf(stderr, "bench-pingpong: out of memory\n");
        rc = 1;
    }
    for (int a = first; !rc && a < argc; a++) {
        const long n = strtol(argv[a], NULL, 10);
        const double s = pingpong_time(rank, buf, n, reps, t);
        if (rank == 0)
            printf("%ld,%.9f,%.9f\n", n, s, t[0]);
    }
    free(buf);
    free(t);
    MPI_Finalize();
    return rc;
}
