/* --serve (docs/design.md: Serving): the server's lifetime. serve_start
 * installs the stop signals on every rank and, on rank 0, makes the one
 * serve_server (serve_internal.h) with its token, its /info document and
 * its daemon; serve_stop answers the requests still waiting and frees it.
 * Of the shared state it owns the signal flag, the lock and its
 * conditions, and sets initial, range_lo, range_hi, autos and bind once;
 * stopping under the lock. */
#include <cjson/cJSON.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "front/serve_internal.h"

volatile sig_atomic_t serve_signalled;

static void serve_on_signal(int sig) {
    (void)sig;
    serve_signalled = 1;
}

static void serve_signals(void) {
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = serve_on_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);
}

void serve_sleep(long ns) {
    struct timespec t = {0, ns};
    nanosleep(&t, NULL);
}

int serve_start(int rank, const serve_address *where, const serve_info *info,
                struct serve_server **out, ivr_err *err) {
    *out = NULL;
    serve_signals();
    if (rank != 0)
        return 0;
    struct serve_server *s = calloc(1, sizeof *s);
    if (!s)
        return ivr_fail(err, "--serve: out of memory");
    pthread_mutex_init(&s->lock, NULL);
    pthread_cond_init(&s->wake, NULL);
    pthread_cond_init(&s->done, NULL);
    s->initial = info->initial;
    s->range_lo = info->range_lo, s->range_hi = info->range_hi, s->autos = info->autos;
    snprintf(s->bind, sizeof s->bind, "%s", where->bind);
    *out = s;
    if (serve_take_token(where->token_file, s->token, &s->token_from, err) ||
        serve_info_document(info, &s->info_json, err) || serve_listen(s, where, err))
        return -1;
    /* The token is printed once, as the URL to open, and only when it was
     * made here: a given one stays out of the job's log. */
    if (s->token_from)
        printf("ivr: serving on http://%s:%d/?token=TOKEN (TOKEN: the token of %s)\n", where->bind,
               s->port, s->token_from);
    else
        printf("ivr: serving on http://%s:%d/?token=%s\n", where->bind, s->port, s->token);
    printf("ivr: open that URL in a browser; Ctrl-C (or POST /quit) stops every rank\n");
    fflush(stdout);
    return 0;
}

void serve_stop(struct serve_server *s) {
    if (!s)
        return;
    pthread_mutex_lock(&s->lock);
    s->stopping = 1;
    if (s->queued)
        s->queued->state = JOB_STOPPED;
    s->queued = NULL;
    pthread_cond_broadcast(&s->done);
    pthread_mutex_unlock(&s->lock);
    serve_unlisten(s);
    pthread_mutex_destroy(&s->lock);
    pthread_cond_destroy(&s->wake);
    pthread_cond_destroy(&s->done);
    cJSON_free(s->info_json);
    free(s);
}
