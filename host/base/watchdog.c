#include "base/watchdog.h"

#include <mpi.h>
#include <pthread.h>
#include <stdio.h>
#include <string.h>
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
#define MAX_STAGES 32 /* distinct stage names remembered (the driver has about 15) */

/* How often each stage ran and its slowest run, for the adaptive limit. */
typedef struct {
    const char *name;
    int runs;
    double slowest;
} wd_history;

static struct {
    pthread_mutex_t lock;
    pthread_cond_t wake;
    pthread_t thread;
    int running, stopping;
    double limit;   /* the limit given */
    int adaptive;   /* it adapts (watchdog.h) */
    double current; /* this stage's limit */
    int adapted;    /* ... came from its history */
    int rank;
    const char *stage;
    double began; /* when it began, monotonic seconds */
    wd_history history[MAX_STAGES];
    int stages;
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

static double wd_seconds(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

double watchdog_limit(double seconds, int adaptive, int runs, double slowest) {
    if (!adaptive || runs < WATCHDOG_RUNS)
        return seconds;
    double learned = WATCHDOG_FACTOR * slowest;
    learned = learned > WATCHDOG_FLOOR ? learned : WATCHDOG_FLOOR;
    return learned < seconds ? learned : seconds;
}

/* The history of stage name (a new entry when there is room), or NULL. */
static wd_history *wd_history_of(const char *name) {
    for (int i = 0; i < wd.stages; i++)
        if (strcmp(wd.history[i].name, name) == 0)
            return &wd.history[i];
    if (wd.stages == MAX_STAGES)
        return NULL;
    wd.history[wd.stages] = (wd_history){name, 0, 0};
    return &wd.history[wd.stages++];
}

static void *wd_grace(void *arg) {
    (void)arg;
    sleep(ABORT_GRACE);
    _exit(1);
}

static void wd_fire(const char *stage, double limit, int adapted, int rank) {
    fprintf(stderr,
            "ivr: rank %d: stage '%s' exceeded %g s (%sa peer or the network stopped answering); "
            "aborting\n",
            rank, stage, limit, adapted ? "the adaptive limit; " : "");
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
        double limit = wd.current;
        int adapted = wd.adapted, rank = wd.rank;
        pthread_mutex_unlock(&wd.lock);
        wd_fire(stage, limit, adapted, rank);
    }
    pthread_mutex_unlock(&wd.lock);
    return NULL;
}

int watchdog_start(double seconds, int adaptive, int rank) {
    if (!(seconds > 0) || wd.running)
        return 0;
    pthread_condattr_t attr;
    pthread_condattr_init(&attr);
    pthread_condattr_setclock(&attr, CLOCK_MONOTONIC);
    int rc = pthread_cond_init(&wd.wake, &attr);
    pthread_condattr_destroy(&attr);
    if (rc != 0)
        return -1;
    wd.limit = seconds, wd.adaptive = adaptive, wd.rank = rank, wd.stage = NULL, wd.stopping = 0;
    wd.stages = 0;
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
    double now = wd_seconds();
    wd_history *done = wd.stage ? wd_history_of(wd.stage) : NULL;
    if (done) {
        done->runs++;
        if (now - wd.began > done->slowest)
            done->slowest = now - wd.began;
    }
    wd_history *next = wd_history_of(name);
    wd.current = next ? watchdog_limit(wd.limit, wd.adaptive, next->runs, next->slowest) : wd.limit;
    wd.adapted = wd.current != wd.limit;
    int turn = wd.rank < STAGGER_RANKS ? wd.rank : STAGGER_RANKS;
    wd.stage = name;
    wd.began = now;
    wd.generation++;
    wd.deadline = wd_after(wd.current + STAGGER * turn);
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
