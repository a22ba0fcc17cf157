/* The stage watchdog (--stage-timeout): MPI waits forever on a peer that
 * stopped answering without dying (a hung process, a cable pulled, TCP
 * still retrying). The driver names each stage as it begins; a stage that
 * runs past the limit makes this rank print one message naming it and call
 * MPI_Abort, which ends the job. A background thread keeps the time; with a
 * limit of 0 there is no thread and every call does nothing. */
#ifndef IVR_WATCHDOG_H
#define IVR_WATCHDOG_H

/* The limit adapts (docs/cluster.md: When a node fails): once a stage has run
 * WATCHDOG_RUNS times, later runs of it get max(WATCHDOG_FLOOR,
 * WATCHDOG_FACTOR x its slowest earlier run), never more than the limit
 * given; the first runs keep that limit. So a silent peer during 0.1 s
 * frames is noticed in about 30 s instead of 300. */
#define WATCHDOG_RUNS 3
#define WATCHDOG_FLOOR 30.0
#define WATCHDOG_FACTOR 20.0

/* Starts the watchdog with a limit of seconds per stage (0: off), adapting
 * as above when adaptive is non-zero (the default limit; a --stage-timeout
 * the user gave is kept for every run). rank only labels the message.
 * Returns 0, or -1 when the thread cannot start (the run then goes on
 * unguarded). */
int watchdog_start(double seconds, int adaptive, int rank);

/* The limit for a stage's next run: seconds given, whether it adapts, how
 * many times the stage ran before and the slowest of those runs. */
double watchdog_limit(double seconds, int adaptive, int runs, double slowest);

/* Stage name begins now (a string literal: it is kept, not copied); the
 * previous stage ends. */
void watchdog_stage(const char *name);

/* Stops and joins the thread. */
void watchdog_stop(void);

#endif
