/* Ending a run on a signal (docs/design.md: Pipeline; docs/cluster.md: Stopping a
 * run): SIGTERM, SIGINT, SIGUSR1 and SIGXCPU (what schedulers send on
 * scancel and before a time limit) only set a flag here. Every rank looks
 * at it at each agreement (ivr_agree, host/driver/run.c), so all ranks stop at the
 * same point between stages: a frame being written is finished first, no
 * temporary file is left, the frames already written stay. Rank 0 then
 * prints one message naming the last complete frame of a batch or series
 * and the --first-frame that continues it; ivr exits with 128 + the
 * signal's number. --serve handles SIGINT and SIGTERM itself (serve.h). */
#ifndef IVR_STOP_H
#define IVR_STOP_H

#include <stdio.h>

/* Installs the handlers (SA_RESTART: MPI and file writes go on). */
void stop_install(void);

/* After stop_install, installs them again where a library replaced them:
 * LLVM, which PoCL compiles the kernels with, takes SIGUSR1 and SIGXCPU
 * and swallows them. ivr_agree calls it; without stop_install (--serve)
 * it does nothing. */
void stop_reinstall(void);

/* The signal caught so far, or 0. */
int stop_caught(void);

/* What a stop message says of the frames: frames F in all, the run starting
 * at frame first; movie: they go to one movie file (nothing to resume). */
void stop_frames(int frames, int first, int movie);

/* Rank 0: the next frame (in order from first) was written completely to
 * path. */
void stop_frame_done(const char *path);

/* The one message: "stopped by SIGTERM: ...". */
void stop_describe(int sig, char *text, size_t size);

#endif
