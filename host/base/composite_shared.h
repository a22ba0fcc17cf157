/* Partial images that the ranks of one node read in place from each other
 * (docs/design.md: Compositing). Each rank's image lives in an anonymous
 * memory file of its own (memfd); the first compositing round over them
 * maps every rank's file read-only into every other rank through
 * /proc/PID/fd, once, if all of them share a node and the kernel allows it.
 * Nothing is named in a file system, so nothing outlives the processes,
 * and releasing is local: no collective call. A base layer: compositing
 * reads its partners' partial images through it, gather rank 0's screen. */
#ifndef IVR_COMPOSITE_SHARED_H
#define IVR_COMPOSITE_SHARED_H

#include <mpi.h>
#include <stdatomic.h>
#include <stddef.h>
#include <stdint.h>

typedef struct {
    float *image;       /* this rank's image (NULL: no memory file could be made) */
    size_t bytes;       /* of the image */
    int fd;             /* the memory file, -1 if none */
    uint64_t token;     /* written at its start, to recognise it once mapped */
    const float **peer; /* every rank's image, read-only; NULL until attached */
    int size;           /* ranks in peer */
    int attached; /* 1: peer is valid; -1: tried, not possible (messages only); 0: not tried */
} composite_shared;

/* The memory files themselves. Create: `bytes` of memory in a new file (after a head holding
 * *token); NULL where impossible. Map: another process's file (its pid, its fd, the token it
 * announced), read-only or writable; NULL if it cannot be opened or is not that file. Unmap: what
 * either returned. */
void *composite_shared_file_create(size_t bytes, int *fd, uint64_t *token);
void *composite_shared_file_map(long long pid, long long fd, uint64_t token, size_t bytes,
                                int writable);
void composite_shared_file_unmap(const void *data, size_t bytes);
/* The bytes a memory file of `bytes` takes: its head and the data (memory
 * model, host/run/memory.h). */
size_t composite_shared_file_bytes(size_t bytes);

/* Makes this rank's image in a memory file of `bytes` (local). Where that is
 * impossible, image stays NULL and the caller uses memory of its own. */
void composite_shared_create(composite_shared *sh, size_t bytes);

/* Collective over comm (whose every rank calls it with the same size): maps
 * every rank's image read-only. Returns 1 when every rank reads every other
 * one, else 0 on every rank (ranks on several nodes, a kernel that refuses).
 * Done once; later calls return the first answer. */
int composite_shared_attach(composite_shared *sh, MPI_Comm comm);

/* Unmaps and closes everything; local. */
void composite_shared_free(composite_shared *sh);

/* A counter in shared memory that one rank raises and others wait on,
 * asleep in the kernel (futex) rather than spinning: with more ranks than
 * cores, spinning waiters took the CPU from the ranks they waited for.
 * Wait returns once *word >= value (a sequence that only grows, modulo
 * 2^32); raise stores value with release order and wakes the waiters. */
void composite_shared_wait(const _Atomic uint32_t *word, uint32_t value);
void composite_shared_raise(_Atomic uint32_t *word, uint32_t value);

#endif
