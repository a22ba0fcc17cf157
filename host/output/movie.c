/* Frames piped to ffmpeg (movie.h). The encoder is started with
 * posix_spawnp (no shell, so no quoting), reads raw RGB on its standard
 * input and writes the container named by the extension. */
#include "output/movie.h"

#include <errno.h>
#include <signal.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

extern char **environ;

struct movie {
    pid_t pid;
    int fd; /* the encoder's standard input */
    int width, height;
    char path[4096], tmp[4200];
};

static const char *movie_encoder(void) {
    const char *e = getenv("IVR_FFMPEG");
    return e && *e ? e : "ffmpeg";
}

/* The encoder's path: as given when it holds a '/', else found on PATH. */
static int movie_find(const char *name, char *out, size_t len) {
    if (strchr(name, '/')) {
        snprintf(out, len, "%s", name);
        return access(out, X_OK);
    }
    const char *path = getenv("PATH");
    for (const char *p = path ? path : "/usr/bin:/bin"; *p;) {
        size_t n = strcspn(p, ":");
        snprintf(out, len, "%.*s/%s", (int)n, n ? p : ".", name);
        if (access(out, X_OK) == 0)
            return 0;
        p += n + (p[n] == ':');
    }
    return -1;
}

int movie_check_encoder(const char *path, ivr_err *err) {
    char found[4096];
    const char *name = movie_encoder();
    if (movie_find(name, found, sizeof found) == 0)
        return 0;
    if (getenv("IVR_FFMPEG") && *getenv("IVR_FFMPEG"))
        return ivr_fail(err, "-o %s: IVR_FFMPEG=%s cannot be run", path, name);
    return ivr_fail(err,
                    "-o %s: writing a movie needs ffmpeg, which is not installed (Debian: "
                    "apt-get install ffmpeg); or write PNG frames with -o NAME.png",
                    path);
}

static int movie_is_webm(const char *path) {
    size_t n = strlen(path);
    return n >= 5 && strcasecmp(path + n - 5, ".webm") == 0;
}

/* ffmpeg's arguments: raw RGB frames on stdin; even sizes (yuv420p needs
 * them) by padding one row or column of black. */
static void movie_args(const movie *m, double fps, char *size, size_t size_len, char *rate,
                       size_t rate_len, const char **argv) {
    snprintf(size, size_len, "%dx%d", m->width, m->height);
    snprintf(rate, rate_len, "%g", fps);
    int webm = movie_is_webm(m->path), n = 0;
    const char *head[] = {movie_encoder(),
                          "-hide_banner",
                          "-loglevel",
                          "error",
                          "-y",
                          "-f",
                          "rawvideo",
                          "-pixel_format",
                          "rgb24",
                          "-video_size",
                          size,
                          "-framerate",
                          rate,
                          "-i",
                          "pipe:0",
                          "-vf",
                          "pad=ceil(iw/2)*2:ceil(ih/2)*2",
                          "-pix_fmt",
                          "yuv420p",
                          "-c:v"};
    for (size_t i = 0; i < sizeof head / sizeof head[0]; i++)
        argv[n++] = head[i];
    argv[n++] = webm ? "libvpx-vp9" : "libx264";
    argv[n++] = "-crf";
    argv[n++] = webm ? "31" : "18";
    if (webm)
        argv[n++] = "-b:v", argv[n++] = "0";
    argv[n++] = "-f";
    argv[n++] = webm ? "webm" : "mp4";
    argv[n++] = m->tmp;
    argv[n] = NULL;
}

int movie_open(const char *path, int width, int height, double fps, movie **out, ivr_err *err) {
    *out = NULL;
    movie *m = calloc(1, sizeof *m);
    if (!m)
        return ivr_fail(err, "%s: out of memory for the movie", path);
    m->width = width, m->height = height, m->fd = -1;
    snprintf(m->path, sizeof m->path, "%s", path);
    snprintf(m->tmp, sizeof m->tmp, "%s.tmp.%ld", path, (long)getpid());
    char size[32], rate[32];
    const char *argv[40];
    movie_args(m, fps, size, sizeof size, rate, sizeof rate, argv);
    int pipe_fd[2];
    if (pipe(pipe_fd) != 0) {
        free(m);
        return ivr_fail(err, "%s: cannot make a pipe to ffmpeg (%s)", path, strerror(errno));
    }
    /* A write to an encoder that has died is an error to report, not a
     * signal that ends rank 0 without a word. */
    signal(SIGPIPE, SIG_IGN);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, pipe_fd[0], STDIN_FILENO);
    posix_spawn_file_actions_addclose(&fa, pipe_fd[0]);
    posix_spawn_file_actions_addclose(&fa, pipe_fd[1]);
    int rc = posix_spawnp(&m->pid, argv[0], &fa, NULL, (char *const *)argv, environ);
    posix_spawn_file_actions_destroy(&fa);
    close(pipe_fd[0]);
    if (rc != 0) {
        close(pipe_fd[1]);
        free(m);
        return ivr_fail(err, "%s: cannot start %s (%s)", path, argv[0], strerror(rc));
    }
    m->fd = pipe_fd[1];
    *out = m;
    return 0;
}

int movie_frame(movie *m, const uint8_t *rgb, ivr_err *err) {
    size_t left = (size_t)m->width * m->height * 3;
    while (left > 0) {
        ssize_t n = write(m->fd, rgb, left);
        if (n < 0 && errno == EINTR)
            continue;
        if (n <= 0)
            return ivr_fail(err, "%s: ffmpeg stopped taking frames (%s)", m->path,
                            n < 0 ? strerror(errno) : "no progress");
        rgb += n, left -= (size_t)n;
    }
    return 0;
}

int movie_close(movie *m, int keep, ivr_err *err) {
    if (!m)
        return 0;
    close(m->fd);
    int status = 0, rc = 0;
    while (waitpid(m->pid, &status, 0) < 0 && errno == EINTR)
        ;
    int ok = WIFEXITED(status) && WEXITSTATUS(status) == 0;
    if (keep && !ok)
        rc = ivr_fail(err, "%s: ffmpeg failed (%s %d); see its message above", m->path,
                      WIFEXITED(status) ? "exit status" : "signal",
                      WIFEXITED(status) ? WEXITSTATUS(status) : WTERMSIG(status));
    else if (keep && rename(m->tmp, m->path) != 0)
        rc = ivr_fail(err, "%s: cannot rename the movie into place (%s)", m->path, strerror(errno));
    if (!keep || rc)
        remove(m->tmp);
    free(m);
    return rc;
}
