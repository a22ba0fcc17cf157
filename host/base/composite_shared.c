/* Partial images read in place across the ranks of a node (see the header).
 * Opening another process's /proc/PID/fd/N needs the same permission as the
 * single-copy transfers Open MPI's shared-memory transport makes (ptrace
 * read access, normally given between one user's processes); where it is
 * refused, compositing sends messages as it does between nodes. The token
 * at the start of each file makes sure that the file mapped is the one the
 * peer made, not another process's with the same numbers. */
#define _GNU_SOURCE
#include "base/composite_shared.h"

#include <fcntl.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>
#ifdef __linux__
#include <linux/futex.h>
#include <sys/syscall.h>
#else
#include <sched.h>
#endif

/* Space before the data: the token, and the data aligned to a cache line. */
#define SHARED_HEAD 64

void *composite_shared_file_create(size_t bytes, int *fd_out, uint64_t *token) {
    *fd_out = -1;
#ifdef __linux__
    const size_t total = SHARED_HEAD + bytes;
    int fd = memfd_create("ivr-shared", MFD_CLOEXEC);
    if (fd < 0)
        return NULL;
    void *base = MAP_FAILED;
    if (ftruncate(fd, (off_t)total) == 0)
        base = mmap(NULL, total, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    if (base == MAP_FAILED) {
        close(fd);
        return NULL;
    }
    struct timespec now;
    clock_gettime(CLOCK_REALTIME, &now);
    *token = ((uint64_t)getpid() << 32) ^ (uint64_t)now.tv_nsec ^ ((uint64_t)now.tv_sec << 20) ^
             (uint64_t)(uintptr_t)base;
    memcpy(base, token, sizeof *token);
    *fd_out = fd;
    return (unsigned char *)base + SHARED_HEAD;
#else
    (void)bytes, (void)token;
    return NULL;
#endif
}

void *composite_shared_file_map(long long pid, long long fd, uint64_t token, size_t bytes,
                                int writable) {
    char path[64];
    snprintf(path, sizeof path, "/proc/%lld/fd/%lld", pid, fd);
    const int f = open(path, (writable ? O_RDWR : O_RDONLY) | O_CLOEXEC);
    if (f < 0)
        return NULL;
    struct stat st;
    void *p = MAP_FAILED;
    const size_t total = SHARED_HEAD + bytes;
    if (fstat(f, &st) == 0 && (size_t)st.st_size >= total)
        p = mmap(NULL, total, writable ? PROT_READ | PROT_WRITE : PROT_READ, MAP_SHARED, f, 0);
    close(f);
    if (p == MAP_FAILED)
        return NULL;
    uint64_t found = 0;
    memcpy(&found, p, sizeof found);
    if (found != token) {
        munmap(p, total);
        return NULL;
    }
    return (unsigned char *)p + SHARED_HEAD;
}

void composite_shared_file_unmap(const void *data, size_t bytes) {
    if (data)
        munmap((void *)((const unsigned char *)data - SHARED_HEAD), SHARED_HEAD + bytes);
}

void composite_shared_create(composite_shared *sh, size_t bytes) {
    memset(sh, 0, sizeof *sh);
    sh->image = composite_shared_file_create(bytes, &sh->fd, &sh->token);
    sh->bytes = sh->image ? bytes : 0;
}

static void shared_unmap_peers(composite_shared *sh) {
    for (int q = 0; sh->peer && q < sh->size; q++)
        if (sh->peer[q] != sh->image)
            composite_shared_file_unmap(sh->peer[q], sh->bytes);
    free(sh->peer);
    sh->peer = NULL;
}

/* Whether every rank of comm runs on this rank's node. */
static int shared_one_node(MPI_Comm comm, int size) {
    MPI_Comm node;
    int n = 0;
    if (MPI_Comm_split_type(comm, MPI_COMM_TYPE_SHARED, 0, MPI_INFO_NULL, &node) != MPI_SUCCESS)
        return 0;
    MPI_Comm_size(node, &n);
    MPI_Comm_free(&node);
    return n == size;
}

int composite_shared_attach(composite_shared *sh, MPI_Comm comm) {
    if (sh->attached)
        return sh->attached == 1;
    int size = 0, rank = 0;
    MPI_Comm_size(comm, &size);
    MPI_Comm_rank(comm, &rank);
    const int able = sh->image != NULL && shared_one_node(comm, size);
    long long mine[5] = {(long long)getpid(), sh->fd, (long long)sh->token, (long long)sh->bytes,
                         able};
    long long *all = malloc(5 * (size_t)size * sizeof *all);
    sh->peer = calloc((size_t)size, sizeof *sh->peer);
    sh->size = size;
    int ok = all && sh->peer, every = 0;
    MPI_Allreduce(&ok, &every, 1, MPI_INT, MPI_MIN, comm); /* every rank has room */
    if (!every || MPI_Allgather(mine, 5, MPI_LONG_LONG, all, 5, MPI_LONG_LONG, comm) != MPI_SUCCESS)
        ok = 0;
    for (int q = 0; ok && q < size; q++)
        ok = all[5 * q + 4] == 1 && all[5 * q + 3] == (long long)sh->bytes;
    for (int q = 0; ok && q < size; q++)
        if (q != rank)
            ok = (sh->peer[q] = composite_shared_file_map(
                      all[5 * q], all[5 * q + 1], (uint64_t)all[5 * q + 2], sh->bytes, 0)) != NULL;
    free(all);
    MPI_Allreduce(&ok, &every, 1, MPI_INT, MPI_MIN, comm);
    if (!every) {
        shared_unmap_peers(sh);
        sh->attached = -1;
        return 0;
    }
    sh->peer[rank] = sh->image;
    sh->attached = 1;
    return 1;
}

void composite_shared_free(composite_shared *sh) {
    shared_unmap_peers(sh);
    composite_shared_file_unmap(sh->image, sh->bytes);
    if (sh->fd >= 0)
        close(sh->fd);
    memset(sh, 0, sizeof *sh);
    sh->fd = -1;
}

/* Whether a sequence number has reached `value` (differences below 2^31). */
static int shared_reached(uint32_t now, uint32_t value) {
    return (int32_t)(now - value) >= 0;
}

void composite_shared_wait(const _Atomic uint32_t *word, uint32_t value) {
    for (int spin = 0; spin < 64; spin++)
        if (shared_reached(atomic_load_explicit(word, memory_order_acquire), value))
            return;
    for (;;) {
        const uint32_t now = atomic_load_explicit(word, memory_order_acquire);
        if (shared_reached(now, value))
            return;
#ifdef __linux__
        /* Sleeps unless the word changed meanwhile; the timeout only guards
         * against a lost wake-up. Shared (not private): the raiser maps the
         * same file elsewhere. */
        const struct timespec limit = {0, 50 * 1000 * 1000};
        syscall(SYS_futex, (const uint32_t *)word, FUTEX_WAIT, now, &limit, NULL, 0);
#else
        sched_yield(); /* no futex: yield, as MPI would */
#endif
    }
}

void composite_shared_raise(_Atomic uint32_t *word, uint32_t value) {
    atomic_store_explicit(word, value, memory_order_release);
#ifdef __linux__
    syscall(SYS_futex, (uint32_t *)word, FUTEX_WAKE, INT_MAX, NULL, NULL, 0);
#endif
}

size_t composite_shared_file_bytes(size_t bytes) {
    return SHARED_HEAD + bytes;
}
