/* Deadlines for the connections of --serve (serve_peers.h; docs/design.md:
 * Serving). */
#define _GNU_SOURCE /* pthread_condattr_setclock with -std=c11 */
#include "front/serve_peers.h"

#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/socket.h>
#include <time.h>

#include "base/clock.h"

#define PEERS_SWEEP_NS 250000000L /* how often the deadlines are looked at */
#define PEERS_LOG_S 5.0           /* the most often a line about closed connections is printed */

typedef enum { PEER_WAITING, PEER_WORKING, PEER_SENDING } peer_phase;

struct serve_peer {
    serve_peer *prev, *next;
    int fd;
    peer_phase phase;
    double since; /* when the phase's deadline started */
    int fresh;    /* no request of it has been answered yet */
    int began;    /* the request line of the awaited request arrived */
    int closing;  /* shut down, waiting for libmicrohttpd to close it */
};

struct serve_peers {
    pthread_mutex_t lock;
    pthread_cond_t wake;
    pthread_t thread;
    int stop;
    serve_peer *head;
    int waiting, waiting_max;
    double receive_s, send_s;
    long late, evicted, slow_send; /* closed so far, by cause */
    long logged;                   /* late + evicted + slow_send when last said */
    double logged_at;
};

static void peers_unlink(serve_peers *ps, serve_peer *p) {
    if (p->prev)
        p->prev->next = p->next;
    else
        ps->head = p->next;
    if (p->next)
        p->next->prev = p->prev;
    p->prev = p->next = NULL;
}

static void peers_set_phase(serve_peers *ps, serve_peer *p, peer_phase phase) {
    ps->waiting += (phase == PEER_WAITING) - (p->phase == PEER_WAITING);
    p->phase = phase;
    p->since = ivr_now();
}

/* Ends the connection: libmicrohttpd's thread sees end of file. */
static void peers_shut(serve_peers *ps, serve_peer *p) {
    p->closing = 1;
    if (p->phase == PEER_WAITING)
        ps->waiting--;
    p->phase = PEER_WORKING; /* no longer waiting, no further deadline */
    shutdown(p->fd, SHUT_RDWR);
}

static void peers_sweep(serve_peers *ps, double now) {
    for (serve_peer *p = ps->head; p; p = p->next) {
        if (p->closing)
            continue;
        if (p->phase == PEER_WAITING && now - p->since > ps->receive_s) {
            ps->late += p->fresh || p->began; /* an idle keep-alive closes without a word */
            peers_shut(ps, p);
        } else if (p->phase == PEER_SENDING && now - p->since > ps->send_s) {
            ps->slow_send++;
            peers_shut(ps, p);
        }
    }
}

static void peers_log(serve_peers *ps, double now) {
    long total = ps->late + ps->evicted + ps->slow_send;
    if (total == ps->logged || now - ps->logged_at < PEERS_LOG_S)
        return;
    fprintf(stderr,
            "ivr: serve: closed %ld connection%s so far: %ld that sent no complete request "
            "within %.0f s, %ld the oldest of %d still sending their request (to make room), "
            "%ld whose answer was not read within %.0f s; requests that arrive whole still get "
            "in\n",
            total, total == 1 ? "" : "s", ps->late, ps->receive_s, ps->evicted, ps->waiting_max,
            ps->slow_send, ps->send_s);
    fflush(stderr);
    ps->logged = total;
    ps->logged_at = now;
}

static void *peers_main(void *arg) {
    serve_peers *ps = arg;
    pthread_mutex_lock(&ps->lock);
    while (!ps->stop) {
        struct timespec until;
        clock_gettime(CLOCK_MONOTONIC, &until);
        until.tv_nsec += PEERS_SWEEP_NS;
        if (until.tv_nsec >= 1000000000L)
            until.tv_sec++, until.tv_nsec -= 1000000000L;
        pthread_cond_timedwait(&ps->wake, &ps->lock, &until);
        double now = ivr_now();
        peers_sweep(ps, now);
        peers_log(ps, now);
    }
    pthread_mutex_unlock(&ps->lock);
    return NULL;
}

serve_peers *serve_peers_start(int waiting_max, double receive_s, double send_s) {
    serve_peers *ps = calloc(1, sizeof *ps);
    if (!ps)
        return NULL;
    ps->waiting_max = waiting_max, ps->receive_s = receive_s, ps->send_s = send_s;
    ps->logged_at = -1e30;
    pthread_condattr_t attr;
    pthread_condattr_init(&attr);
    pthread_condattr_setclock(&attr, CLOCK_MONOTONIC);
    pthread_mutex_init(&ps->lock, NULL);
    pthread_cond_init(&ps->wake, &attr);
    pthread_condattr_destroy(&attr);
    if (pthread_create(&ps->thread, NULL, peers_main, ps)) {
        pthread_mutex_destroy(&ps->lock);
        pthread_cond_destroy(&ps->wake);
        free(ps);
        return NULL;
    }
    return ps;
}

void serve_peers_stop(serve_peers *ps) {
    if (!ps)
        return;
    pthread_mutex_lock(&ps->lock);
    ps->stop = 1;
    pthread_cond_signal(&ps->wake);
    pthread_mutex_unlock(&ps->lock);
    pthread_join(ps->thread, NULL);
    peers_log(ps, ivr_now() + 2 * PEERS_LOG_S); /* what the last few seconds closed */
    while (ps->head) {
        serve_peer *p = ps->head;
        peers_unlink(ps, p);
        free(p);
    }
    pthread_mutex_destroy(&ps->lock);
    pthread_cond_destroy(&ps->wake);
    free(ps);
}

/* The waiting connection that has waited longest. */
static serve_peer *peers_oldest_waiting(serve_peers *ps) {
    serve_peer *oldest = NULL;
    for (serve_peer *p = ps->head; p; p = p->next)
        if (!p->closing && p->phase == PEER_WAITING && (!oldest || p->since < oldest->since))
            oldest = p;
    return oldest;
}

serve_peer *serve_peers_open(serve_peers *ps, int fd) {
    serve_peer *p = calloc(1, sizeof *p);
    if (!p)
        return NULL;
    p->fd = fd, p->fresh = 1, p->phase = PEER_WORKING;
    pthread_mutex_lock(&ps->lock);
    if (ps->waiting >= ps->waiting_max) {
        serve_peer *oldest = peers_oldest_waiting(ps);
        if (oldest) {
            ps->evicted++;
            peers_shut(ps, oldest);
        }
    }
    peers_set_phase(ps, p, PEER_WAITING);
    p->next = ps->head;
    if (ps->head)
        ps->head->prev = p;
    ps->head = p;
    pthread_mutex_unlock(&ps->lock);
    return p;
}

void serve_peers_close(serve_peers *ps, serve_peer *p) {
    if (!p)
        return;
    pthread_mutex_lock(&ps->lock);
    if (p->phase == PEER_WAITING)
        ps->waiting--;
    peers_unlink(ps, p);
    pthread_mutex_unlock(&ps->lock);
    free(p);
}

void serve_peers_began(serve_peers *ps, serve_peer *p) {
    if (!p)
        return;
    pthread_mutex_lock(&ps->lock);
    p->began = 1;
    pthread_mutex_unlock(&ps->lock);
}

/* A phase change, unless the connection is already being closed. */
static void peers_move(serve_peers *ps, serve_peer *p, peer_phase phase) {
    if (!p)
        return;
    pthread_mutex_lock(&ps->lock);
    if (!p->closing)
        peers_set_phase(ps, p, phase);
    pthread_mutex_unlock(&ps->lock);
}

void serve_peers_received(serve_peers *ps, serve_peer *p) {
    peers_move(ps, p, PEER_WORKING);
}

void serve_peers_sending(serve_peers *ps, serve_peer *p) {
    peers_move(ps, p, PEER_SENDING);
}

void serve_peers_answered(serve_peers *ps, serve_peer *p) {
    if (!p)
        return;
    pthread_mutex_lock(&ps->lock);
    p->fresh = 0, p->began = 0;
    pthread_mutex_unlock(&ps->lock);
    peers_move(ps, p, PEER_WAITING);
}
