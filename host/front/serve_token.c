/* The access token of --serve (docs/design.md: Serving): where it comes
 * from (--serve-token-file, $IVR_SERVE_TOKEN, or made at random) and its
 * check, kept apart from the server so that a unit test can try the check
 * on its own. Of the server's shared state (serve_internal.h) it fills
 * token and token_from, once, in serve_start. */
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "front/serve_internal.h"

/* Compares in constant time over the whole token, so the answer's timing
 * tells nothing of how many leading characters were right (only whether the
 * length is). */
int serve_token_matches(const char *token, const char *given) {
    size_t n = strlen(token);
    if (!given || strlen(given) != n)
        return 0;
    unsigned char diff = 0;
    for (size_t i = 0; i < n; i++)
        diff |= (unsigned char)(given[i] ^ token[i]);
    return diff == 0;
}

static int serve_make_token(char *token, ivr_err *err) {
    unsigned char bytes[SERVE_TOKEN_CHARS / 2];
    int fd = open("/dev/urandom", O_RDONLY | O_CLOEXEC);
    ssize_t got = fd >= 0 ? read(fd, bytes, sizeof bytes) : -1;
    if (fd >= 0)
        close(fd);
    if (got != (ssize_t)sizeof bytes)
        return ivr_fail(err, "--serve: cannot read /dev/urandom for the access token");
    for (size_t i = 0; i < sizeof bytes; i++)
        snprintf(token + 2 * i, 3, "%02x", bytes[i]);
    return 0;
}

/* --serve-token-file FILE: its first line, from a file only its owner can
 * read (like ssh's keys: a token others can read is no secret). */
static int serve_read_token(const char *path, char *token, ivr_err *err) {
    int fd = open(path, O_RDONLY | O_CLOEXEC);
    struct stat st;
    if (fd < 0 || fstat(fd, &st)) {
        int e = errno;
        if (fd >= 0)
            close(fd);
        return ivr_fail(err, "--serve-token-file %s: %s", path, strerror(e));
    }
    if (!S_ISREG(st.st_mode) || (st.st_mode & 077)) {
        close(fd);
        return S_ISREG(st.st_mode)
                   ? ivr_fail(err,
                              "--serve-token-file %s: others may read it (mode %04o): chmod "
                              "600 %s",
                              path, (unsigned)(st.st_mode & 07777), path)
                   : ivr_fail(err, "--serve-token-file %s: not a regular file", path);
    }
    char text[SERVE_TOKEN_MAX + 64];
    ssize_t n = read(fd, text, sizeof text);
    close(fd);
    if (n < 0)
        return ivr_fail(err, "--serve-token-file %s: %s", path, strerror(errno));
    char what[300];
    snprintf(what, sizeof what, "--serve-token-file %s", path);
    return serve_token_parse(text, (size_t)n, what, token, err);
}

/* The token: --serve-token-file, else $IVR_SERVE_TOKEN, else a random one. */
int serve_take_token(const char *file, char *token, const char **from, ivr_err *err) {
    const char *env = getenv("IVR_SERVE_TOKEN");
    *from = NULL;
    if (file) {
        *from = "--serve-token-file";
        return serve_read_token(file, token, err);
    }
    if (env && *env) {
        *from = "$IVR_SERVE_TOKEN";
        return serve_token_parse(env, strlen(env), "IVR_SERVE_TOKEN", token, err);
    }
    return serve_make_token(token, err);
}
