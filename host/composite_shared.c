/* Partial images read in place across the ranks of a node (see the header).
 * Opening another process's /proc/PID/fd/N needs the same permission as the
 * single-copy transfers Open MPI's shared-memory transport makes (ptrace
 * read access, normally given between one user's processes); where it is
 * refused, compositing sends messages as it does between nodes. The token
 * at the start of each file makes sure that the file mapped is the one the
 * peer made, not another process's with the same numbers. */
#define _GNU_SOURCE
#include "composite_shared.h"

#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

/* Space before the image: the token, and the image aligned to a cache line. */
#define SHARED_HEAD 64

static size_t shared_file_bytes(size_t image_bytes) {
    return SHARED_HEAD + image_bytes;
}

void composite_shared_create(composite_shared *sh, size_t bytes) {
    memset(sh, 0, sizeof *sh);
    sh->fd = -1;
#ifdef __linux__
    const size_t total = shared_file_bytes(bytes);
    int fd = memfd_create("ivr-partial-image", MFD_CLOEXEC);
    if (fd < 0)
        return;
    void *base = MAP_FAILED;
    if (ftruncate(fd, (off_t)total) == 0)
        base = mmap(NULL, total, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    if (base == MAP_FAILED) {
        close(fd);
        return;
    }
    struct timespec now;
    clock_gettime(CLOCK_REALTIME, &now);
    sh->token = ((uint64_t)getpid() << 32) ^ (uint64_t)now.tv_nsec ^ ((uint64_t)now.tv_sec << 20) ^
                (uint64_t)(uintptr_t)base;
    memcpy(base, &sh->token, sizeof sh->token);
    sh->fd = fd;
    sh->bytes = bytes;
    sh->image = (float *)((unsigned char *)base + SHARED_HEAD);
#else
    (void)bytes;
#endif
}

/* Maps rank q's file from what it announced (pid, fd, token, bytes). */
static const float *shared_map_peer(const long long *peer, size_t bytes) {
    char path[64];
    snprintf(path, sizeof path, "/proc/%lld/fd/%lld", peer[0], peer[1]);
    const int fd = open(path, O_RDONLY | O_CLOEXEC);
    if (fd < 0)
        return NULL;
    struct stat st;
    void *p = MAP_FAILED;
    const size_t total = shared_file_bytes(bytes);
    if (fstat(fd, &st) == 0 && (size_t)st.st_size >= total)
        p = mmap(NULL, total, PROT_READ, MAP_SHARED, fd, 0);
    close(fd);
    if (p == MAP_FAILED)
        return NULL;
    uint64_t token = 0;
    memcpy(&token, p, sizeof token);
    if (token != (uint64_t)peer[2]) {
        munmap(p, total);
        return NULL;
    }
    return (const float *)((const unsigned char *)p + SHARED_HEAD);
}

/* Unmaps the other ranks' images. */
static void shared_unmap_peers(composite_shared *sh) {
    for (int q = 0; sh->peer && q < sh->size; q++)
        if (sh->peer[q] && sh->peer[q] != sh->image)
            munmap((void *)((const unsigned char *)sh->peer[q] - SHARED_HEAD),
                   shared_file_bytes(sh->bytes));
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
    int ok = all && sh->peer;
    if (MPI_Allgather(mine, 5, MPI_LONG_LONG, ok ? all : mine, 5, MPI_LONG_LONG, comm) !=
        MPI_SUCCESS)
        ok = 0;
    for (int q = 0; ok && q < size; q++)
        ok = all[5 * q + 4] == 1 && all[5 * q + 3] == (long long)sh->bytes;
    for (int q = 0; ok && q < size; q++)
        if (q != rank)
            ok = (sh->peer[q] = shared_map_peer(all + 5 * q, sh->bytes)) != NULL;
    free(all);
    int every = 0;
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
    if (sh->image)
        munmap((unsigned char *)sh->image - SHARED_HEAD, shared_file_bytes(sh->bytes));
    if (sh->fd >= 0)
        close(sh->fd);
    memset(sh, 0, sizeof *sh);
    sh->fd = -1;
}
