/* What the files of --serve share (docs/design.md: Serving), private to
 * host/front/. One server lives on rank 0: libmicrohttpd's handler threads
 * (serve_http.c) put POST /frame jobs into a one-place slot, the main
 * thread (serve_loop.c) takes them, has every rank render them and hands
 * the encoded bytes (serve_encode.c) back; serve.c makes and frees the
 * server, serve_token.c its token, serve_info.c its GET /info document.
 * Each file's header says which of serve_server's fields it owns. */
#ifndef IVR_SERVE_INTERNAL_H
#define IVR_SERVE_INTERNAL_H

#include <pthread.h>
#include <signal.h>
#include <stddef.h>

#include "front/serve.h"
#include "front/serve_peers.h"

struct MHD_Daemon;

/* Where a POST /frame job is: the handler waits while QUEUED or RUNNING. */
typedef enum {
    JOB_QUEUED,
    JOB_RUNNING,
    JOB_DONE,
    JOB_SUPERSEDED,
    JOB_STOPPED,
    JOB_CANCELLED
} job_state;

/* One POST /frame, on its handler thread's stack while it waits. */
typedef struct {
    serve_request req;
    job_state state;
    int status; /* HTTP status of a finished job */
    unsigned char *body;
    size_t length;
    const char *type;
    const char *cancel_why; /* a cancelled job: what stopped it */
    char timing[320];
    char camera[256]; /* X-Ivr-Camera: the frame's camera, for the page's pan */
    /* X-Ivr-Histogram: "time=K;bins=C,C,..." for a series' frame, else "" */
    char histogram[32 + 16 * SERVE_HISTOGRAM_BINS];
} serve_job;

/* The one server. Set once in serve_start, read-only after: token,
 * token_from (serve_token.c), info_json (serve_info.c), initial, range_lo,
 * range_hi, autos, bind; daemon, peers and port (serve_http.c's
 * serve_listen). Under lock: queued (handlers put, the loop takes),
 * running, cancel and cancel_why (the loop sets and clears them, handlers
 * ask to cancel), quit (POST /quit), stopping (serve_stop), quit_answered
 * and failure_answered (the handlers, when the answer left). */
struct serve_server {
    pthread_mutex_t lock;
    pthread_cond_t wake; /* the main thread: a job or a quit arrived */
    pthread_cond_t done; /* the handlers: a job changed state */
    serve_job *queued;
    serve_job *running; /* the job the ranks render, or NULL */
    /* A newer frame or POST /cancel asked the running one to stop; the
     * ranks look at the next piece boundary of a chunked frame. */
    int cancel;
    const char *cancel_why;
    int quit, stopping, quit_answered;
    int failure_answered; /* the failed frame's answer left (before the server stops) */
    char token[SERVE_TOKEN_MAX + 1];
    const char *token_from; /* where a given token came from, or NULL: made here */
    char *info_json;
    serve_frame initial;
    double range_lo, range_hi;
    tf_auto_spec autos;
    struct MHD_Daemon *daemon;
    serve_peers *peers;
    char bind[64]; /* the address Host must name (serve_host_ok) */
    int port;
};

/* SIGINT or SIGTERM arrived (serve.c's handler sets it; the loop and the
 * cancel check read it). */
extern volatile sig_atomic_t serve_signalled;

/* Sleeps ns nanoseconds (< 1 s). */
void serve_sleep(long ns);

/* serve_token.c: the token, from --serve-token-file FILE (NULL: none), else
 * $IVR_SERVE_TOKEN, else made from /dev/urandom; *from names a given
 * token's source, NULL for a made one. token: SERVE_TOKEN_MAX + 1 bytes. */
int serve_take_token(const char *file, char *token, const char **from, ivr_err *err);

/* serve_encode.c: an image encoded into a growing buffer (free data). */
typedef struct {
    unsigned char *data;
    size_t length, capacity;
    int failed;
} serve_buffer;
int serve_encode_png(const unsigned char *rgb, int w, int h, serve_buffer *out);
int serve_encode_jpeg(const unsigned char *rgb, int w, int h, int quality, serve_buffer *out);

/* serve_info.c: the GET /info document of info, with a histogram of the
 * data read on rank 0 alone; *json a new string (cJSON_free). */
int serve_info_document(const serve_info *info, char **json, ivr_err *err);

/* serve_http.c: starts libmicrohttpd on where (sets daemon, peers, port);
 * serve_unlisten closes every connection and stops it (either may be
 * unset). */
int serve_listen(struct serve_server *s, const serve_address *where, ivr_err *err);
void serve_unlisten(struct serve_server *s);

/* serve_http.c: an error as the page reads it: {"error": message} and, for a
 * frame over a limit, which limit and what would fit. A new string
 * (cJSON_free). */
char *serve_error_json(const char *msg, const serve_refusal *why);

#endif
