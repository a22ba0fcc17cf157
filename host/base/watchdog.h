/* The stage watchdog (--stage-timeout): MPI waits forever on a peer that
 * stopped answering without dying (a hung process, a cable pulled, TCP
 * still retrying). The driver names each stage as it begins; a stage that
 * runs past the limit makes this rank print one message naming it and call
 * MPI_Abort, which ends the job. A background thread keeps the time; with a
 * limit of 0 there is no thread and every call does nothing. */
#ifndef IVR_WATCHDOG_H
#define IVR_WATCHDOG_H

/* Starts the watchdog with a limit of seconds per stage (0: off). rank
 * only labels the message. Returns 0, or -1 when the thread cannot start
 * (the run then goes on unguarded). */
int watchdog_start(double seconds, int rank);

/* Stage name begins now (a string literal: it is kept, not copied); the
 * previous stage ends. */
void watchdog_stage(const char *name);

/* Stops and joins the thread. */
void watchdog_stop(void);

#endif
