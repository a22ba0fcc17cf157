/* The harness the MPI check programs share (tests/mpi/NAME_check.c), as IceT's
 * tests share one: collective checks that every rank agrees on, one verdict
 * line per check from rank 0, a random stream that is the same on every
 * rank for the same seed, and the summary and exit status. Header-only:
 * each program is one translation unit. */
#ifndef IVR_MPI_CHECK_H
#define IVR_MPI_CHECK_H

#include <mpi.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>

#include "base/random.h"

static int rank_world, size_world;
static int checks, failures;

static void mpi_check_init(int *argc, char ***argv) {
    MPI_Init(argc, argv);
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_world);
    MPI_Comm_size(MPI_COMM_WORLD, &size_world);
}

/* Collective: passes if ok on every rank; rank 0 prints the verdict. */
static void check(int ok, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void check(int ok, const char *fmt, ...) {
    int all = 0;
    MPI_Allreduce(&ok, &all, 1, MPI_INT, MPI_LAND, MPI_COMM_WORLD);
    checks++;
    failures += !all;
    if (rank_world == 0) {
        va_list ap;
        va_start(ap, fmt);
        printf("%s ", all ? "ok  " : "FAIL");
        vprintf(fmt, ap);
        printf("\n");
        va_end(ap);
    }
}

/* The same stream on every rank for the same seed (random.h). */
static uint64_t rng_next(uint64_t *s) {
    return ivr_random_next(s);
}

/* Prints "NAME on N ranks: C checks, F failed" on rank 0, finalises MPI and
 * returns main's status. */
static int mpi_check_finish(const char *name) {
    if (rank_world == 0)
        printf("%s on %d ranks: %d checks, %d failed\n", name, size_world, checks, failures);
    MPI_Finalize();
    return failures ? 1 : 0;
}

#endif
