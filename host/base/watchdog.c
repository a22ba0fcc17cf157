#include "base/watchdog.h"

#include <mpi.h>
#include <pthread.h>
#include <stdio.h>
#include <time.h>
#include <unistd.h>

/* When a stage has run past its limit, the lowest rank prints first and the
 * others wait STAGGER seconds more per rank (up to STAGGER_RANKS): the job
 * usually ends on the first abort, so one message is printed, but a rank
 * that cannot reach mpirun does not keep the others from aborting. If
 * MPI_Abort itself cannot finish (its daemon unreachable), the process
 * exits after ABORT_GRACE seconds anyway. */
#define STAGGER 3.0
#define STAGGER_RANKS 4
#define ABORT_GRACE 20

static struct {
    pthread_mutex_t lock;
    pthread_cond_t wake;
    pthread_t thread;
    int running, stopping;
    double limit;
    int rank;
    const char *stage;
    unsigned long generation; /* counts the stages, so that a stage named like the last is new */
    struct timespec deadline; /* the limit plus this rank's stagger */
} wd = {.lock = PTHREAD_MUTEX_INITIALIZER};

static struct timespec wd_after(double seconds) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    double whole = (double)(long)seconds;
    t.tv_sec += (time_t)whole;
    t.tv_nsec += (long)((seconds - whole) * 1e9);
    if (t.tv_nsec >= 1000000000L)
        t.tv_sec++, t.tv_nsec -= 1000000000L;
    return t;
}

static void *wd_grace(void *arg) {
    (void)arg;
    sleep(ABORT_GRACE);
    _exit(1);
}

static void wd_fire(const char *stage, double limit, int rank) {
    fprintf(stderr,
            "ivr: rank %d: stage '%s' exceeded %g s (a peer or the network stopped answering); "
            "aborting\n",
            rank, stage, limit);
    fflush(stderr);
    pthread_t grace;
    if (pthread_create(&grace, NULL, wd_grace, NULL) != 0)
        _exit(1);
    MPI_Abort(MPI_COMM_WORLD, 1);
    _exit(1);
}

static int wd_passed(const struct timespec *t) {
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    return now.tv_sec > t->tv_sec || (now.tv_sec == t->tv_sec && now.tv_nsec >= t->tv_nsec);
}

static void *wd_main(void *arg) {
    (void)arg;
    pthread_mutex_lock(&wd.lock);
    while (!wd.stopping) {
        if (!wd.stage) {
            pthread_cond_wait(&wd.wake, &wd.lock);
            continue;
        }
        unsigned long generation = wd.generation;
        pthread_cond_timedwait(&wd.wake, &wd.lock, &wd.deadline);
        if (wd.stopping || wd.generation != generation || !wd_passed(&wd.deadline))
            continue; /* a new stage, a stop, or woken early */
        const char *stage = wd.stage;
        double limit = wd.limit;
        int rank = wd.rank;
        pthread_mutex_unlock(&wd.lock);
        wd_fire(stage, limit, rank);
    }
    pthread_mutex_unlock(&wd.lock);
    return NULL;
}

int watchdog_start(double seconds, int rank) {
    if (!(seconds > 0) || wd.running)
        return 0;
    pthread_condattr_t attr;
    pthread_condattr_init(&attr);
    pthread_condattr_setclock(&attr, CLOCK_MONOTONIC);
    int rc = pthread_cond_init(&wd.wake, &attr);
    pthread_condattr_destroy(&attr);
    if (rc != 0)
        return -1;
    wd.limit = seconds, wd.rank = rank, wd.stage = NULL, wd.stopping = 0;
    if (pthread_create(&wd.thread, NULL, wd_main, NULL) != 0) {
        pthread_cond_destroy(&wd.wake);
        return -1;
    }
    wd.running = 1;
    return 0;
}

void watchdog_stage(const char *name) {
    if (!wd.running)
        return;
    pthread_mutex_lock(&wd.lock);
    int turn = wd.rank < STAGGER_RANKS ? wd.rank : STAGGER_RANKS;
    wd.stage = name;
    wd.generation++;
    wd.deadline = wd_after(wd.limit + STAGGER * turn);
    pthread_cond_signal(&wd.wake);
    pthread_mutex_unlock(&wd.lock);
}

void watchdog_stop(void) {
    if (!wd.running)
        return;
    pthread_mutex_lock(&wd.lock);
    wd.stopping = 1;
    pthread_cond_signal(&wd.wake);
    pthread_mutex_unlock(&wd.lock);
    pthread_join(wd.thread, NULL);
    pthread_cond_destroy(&wd.wake);
    wd.running = 0;
}
