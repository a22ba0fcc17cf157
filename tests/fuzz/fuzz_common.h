/* Shared by the libFuzzer targets (tests/fuzz/fuzz_*.c, built by
 * tests/fuzz.mk): a private scratch folder for parsers that take a path,
 * NUL-terminated copies for parsers that take text, and invariant checks
 * that abort (a crash libFuzzer reports) when a parser breaks its contract
 * (a failure must leave a message). Header-only (static). */
#ifndef IVR_FUZZ_COMMON_H
#define IVR_FUZZ_COMMON_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "base/error.h"

/* Aborts with the failed condition: libFuzzer saves the input as a crash. */
#define FUZZ_CHECK(cond)                                                                           \
    do {                                                                                           \
        if (!(cond)) {                                                                             \
            fprintf(stderr, "%s:%d: fuzz invariant failed: %s\n", __FILE__, __LINE__, #cond);      \
            abort();                                                                               \
        }                                                                                          \
    } while (0)

/* A failed parse returns -1 with a non-empty, NUL-terminated message. */
static inline void fuzz_check_failure(int rc, const ivr_err *err) {
    FUZZ_CHECK(rc == -1);
    FUZZ_CHECK(memchr(err->msg, '\0', sizeof err->msg) != NULL);
    FUZZ_CHECK(err->msg[0] != '\0');
}

static char fuzz_dir_path[256];
static char fuzz_files[4][320];

static void fuzz_cleanup(void) {
    for (size_t i = 0; i < sizeof fuzz_files / sizeof fuzz_files[0]; i++) {
        if (fuzz_files[i][0]) {
            unlink(fuzz_files[i]);
        }
    }
    if (fuzz_dir_path[0]) {
        rmdir(fuzz_dir_path);
    }
}

/* BASE/ivr-fuzz-PID, one folder per process so that parallel jobs never
 * share files. BASE is $IVR_FUZZ_TMP (tests/fuzz.mk points it at a folder it
 * removes afterwards: a crash skips the atexit cleanup), else /dev/shm
 * (tmpfs: no disk traffic), else $TMPDIR or /tmp. */
static inline const char *fuzz_dir(void) {
    if (!fuzz_dir_path[0]) {
        struct stat st;
        const char *env = getenv("IVR_FUZZ_TMP");
        const char *base = env && *env                                         ? env
                           : stat("/dev/shm", &st) == 0 && S_ISDIR(st.st_mode) ? "/dev/shm"
                           : getenv("TMPDIR")                                  ? getenv("TMPDIR")
                                                                               : "/tmp";
        snprintf(fuzz_dir_path, sizeof fuzz_dir_path, "%s/ivr-fuzz-%ld", base, (long)getpid());
        if (mkdir(fuzz_dir_path, 0700) != 0 && stat(fuzz_dir_path, &st) != 0) {
            perror(fuzz_dir_path);
            abort();
        }
        atexit(fuzz_cleanup);
    }
    return fuzz_dir_path;
}

/* Writes data to fuzz_dir()/name (slot picks one of a few remembered names,
 * removed at exit) and returns the path. */
static inline const char *fuzz_write_file(int slot, const char *name, const void *data,
                                          size_t size) {
    char *path = fuzz_files[slot];
    snprintf(path, sizeof fuzz_files[0], "%s/%s", fuzz_dir(), name);
    FILE *f = fopen(path, "wb");
    if (!f || (size && fwrite(data, 1, size, f) != size) || fclose(f) != 0) {
        perror(path);
        abort();
    }
    return path;
}

/* A NUL-terminated copy (text parsers stop at the first NUL, as tf_load
 * refuses files that hold one). */
static inline char *fuzz_cstr(const uint8_t *data, size_t size) {
    char *s = malloc(size + 1);
    if (!s) {
        abort();
    }
    memcpy(s, data, size);
    s[size] = '\0';
    return s;
}

#endif
