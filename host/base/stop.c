/* Ending a run on a signal (stop.h). */
#include "base/stop.h"

#include <signal.h>
#include <stdio.h>
#include <string.h>

static volatile sig_atomic_t stop_signal;

static struct {
    int frames, first, movie;
    int done; /* frames complete in order from first */
    char last[4096];
} progress = {1, 0, 0, 0, ""};

static void stop_on_signal(int sig) {
    if (!stop_signal)
        stop_signal = sig;
}

static int stop_installed;

void stop_install(void) {
    stop_installed = 1;
    stop_reinstall();
}

void stop_reinstall(void) {
    if (!stop_installed)
        return;
    static const int sigs[] = {SIGTERM, SIGINT, SIGUSR1, SIGXCPU};
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = stop_on_signal;
    sa.sa_flags = SA_RESTART;
    sigemptyset(&sa.sa_mask);
    for (size_t i = 0; i < sizeof sigs / sizeof sigs[0]; i++) {
        struct sigaction now;
        if (sigaction(sigs[i], NULL, &now) != 0 || now.sa_handler != stop_on_signal)
            sigaction(sigs[i], &sa, NULL);
    }
}

int stop_caught(void) {
    return stop_signal;
}

void stop_frames(int frames, int first, int movie) {
    progress.frames = frames, progress.first = first, progress.movie = movie;
    progress.done = 0, progress.last[0] = '\0';
}

void stop_frame_done(const char *path) {
    progress.done++;
    snprintf(progress.last, sizeof progress.last, "%s", path);
}

static const char *stop_name(int sig) {
    switch (sig) {
    case SIGTERM:
        return "SIGTERM";
    case SIGINT:
        return "SIGINT";
    case SIGUSR1:
        return "SIGUSR1";
    case SIGXCPU:
        return "SIGXCPU";
    default:
        return "a signal";
    }
}

void stop_describe(int sig, char *text, size_t size) {
    const char *name = stop_name(sig);
    int next = progress.first + progress.done;
    if (progress.movie)
        snprintf(text, size, "stopped by %s: the movie was not written", name);
    else if (progress.frames <= 1)
        snprintf(text, size, "stopped by %s: %s", name,
                 progress.done ? "the image was written" : "no image was written");
    else if (next >= progress.frames)
        snprintf(text, size, "stopped by %s after the last frame (%s): every frame is complete",
                 name, progress.last);
    else if (progress.done == 0)
        snprintf(text, size,
                 "stopped by %s before frame %d of %d was complete; continue with --first-frame %d",
                 name, next, progress.frames, next);
    else
        snprintf(text, size,
                 "stopped by %s: frames %d to %d of %d are complete (the last: %s); continue "
                 "with --first-frame %d",
                 name, progress.first, next - 1, progress.frames, progress.last, next);
}
