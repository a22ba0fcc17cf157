/* The HTTP layer of --serve (docs/design.md: Serving): libmicrohttpd's
 * daemon and its callbacks, each connection on its own thread; the checks
 * the headers alone decide (framing, Host, Origin, token, type, size); the
 * routes and their answers' headers. A POST /frame is queued for the main
 * thread (serve_loop.c) and its handler waits for the outcome. Of the
 * server's shared state (serve_internal.h) it owns daemon, peers and port
 * (set in serve_listen), and under the lock puts jobs into queued (a newer
 * one supersedes it), asks the running one to stop (cancel, cancel_why),
 * sets quit, quit_answered and failure_answered; it reads token, bind,
 * info_json, initial, range_lo, range_hi and autos. No MPI. */
#define _GNU_SOURCE /* as libmicrohttpd's headers want with -std=c11 */
#include <arpa/inet.h>
#include <cjson/cJSON.h>
#include <errno.h>
#include <microhttpd.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "front/serve_internal.h"

extern const char ivr_web_page[]; /* build/gen/web_embedded.c (tools/embed-web.sh) */

/* Connections (serve_peers.h): at most SERVE_WAITING still sending their
 * request, within SERVE_RECEIVE_S of connecting or of the last answer; the
 * rest of SERVE_CONNECTIONS is room for requests that arrived whole. */
#define SERVE_CONNECTIONS 96
#define SERVE_WAITING 32
#define SERVE_RECEIVE_S 10.0
#define SERVE_SEND_S 60.0
#define SERVE_IDLE_S 30 /* libmicrohttpd's own timeout, which restarts on every byte */

/* Per connection: the body of the request being received. */
typedef struct {
    char *body;
    size_t length;
    int too_large, forbidden, is_quit;
    int is_failure;      /* the answer to a frame that failed on every rank: the last one */
    const char *refused; /* a 4xx decided from the headers alone, or NULL */
    int refused_status;
    int json; /* Content-Type application/json, or the X-Ivr-Token header: no form sends it */
} serve_conn;

/* Every answer's headers: its type, never cached, never sniffed as another
 * type, no Referer onwards. */
static void serve_common_headers(struct MHD_Response *r, const char *type) {
    MHD_add_response_header(r, MHD_HTTP_HEADER_CONTENT_TYPE, type);
    MHD_add_response_header(r, MHD_HTTP_HEADER_CACHE_CONTROL, "no-store");
    MHD_add_response_header(r, "X-Content-Type-Options", "nosniff");
    MHD_add_response_header(r, "Referrer-Policy", "no-referrer");
}

static enum MHD_Result serve_reply(struct MHD_Connection *c, int status, const char *type,
                                   const void *data, size_t length, enum MHD_ResponseMemoryMode m) {
    struct MHD_Response *r = MHD_create_response_from_buffer(length, (void *)data, m);
    if (!r)
        return MHD_NO;
    serve_common_headers(r, type);
    enum MHD_Result rc = MHD_queue_response(c, (unsigned)status, r);
    MHD_destroy_response(r);
    return rc;
}

static enum MHD_Result serve_text(struct MHD_Connection *c, int status, const char *text) {
    return serve_reply(c, status, "text/plain; charset=utf-8", text, strlen(text),
                       MHD_RESPMEM_MUST_COPY);
}

char *serve_error_json(const char *msg, const serve_refusal *why) {
    cJSON *o = cJSON_CreateObject();
    cJSON_AddStringToObject(o, "error", msg);
    if (why && why->limit) {
        cJSON_AddStringToObject(o, "limit", why->limit);
        cJSON *fit = cJSON_AddObjectToObject(o, "fit");
        if (why->width > 0) {
            cJSON_AddNumberToObject(fit, "width", why->width);
            cJSON_AddNumberToObject(fit, "height", why->height);
        }
        if (why->step > 0)
            cJSON_AddNumberToObject(fit, "step", why->step);
    }
    char *text = cJSON_PrintUnformatted(o);
    cJSON_Delete(o);
    return text;
}

static enum MHD_Result serve_error_response(struct MHD_Connection *c, int status, const char *msg,
                                            int closing) {
    char *text = serve_error_json(msg, NULL);
    struct MHD_Response *r =
        text ? MHD_create_response_from_buffer(strlen(text), text, MHD_RESPMEM_MUST_COPY) : NULL;
    cJSON_free(text);
    if (!r)
        return MHD_NO;
    serve_common_headers(r, "application/json");
    if (closing)
        MHD_add_response_header(r, MHD_HTTP_HEADER_CONNECTION, "close");
    enum MHD_Result rc = MHD_queue_response(c, (unsigned)status, r);
    MHD_destroy_response(r);
    return rc;
}

static enum MHD_Result serve_error(struct MHD_Connection *c, int status, const char *msg) {
    return serve_error_response(c, status, msg, 0);
}

/* An error after which the connection closes: a request whose framing is
 * in doubt (two Content-Lengths) must not be followed by another. */
static enum MHD_Result serve_error_closing(struct MHD_Connection *c, int status, const char *msg) {
    return serve_error_response(c, status, msg, 1);
}

/* The page may run only its own inline script and talk only to this server. */
static enum MHD_Result serve_page(struct MHD_Connection *c) {
    struct MHD_Response *r = MHD_create_response_from_buffer(
        strlen(ivr_web_page), (void *)ivr_web_page, MHD_RESPMEM_PERSISTENT);
    if (!r)
        return MHD_NO;
    serve_common_headers(r, "text/html; charset=utf-8");
    /* No other page may frame it (clickjacking the controls or /quit). */
    MHD_add_response_header(r, "Content-Security-Policy",
                            "default-src 'none'; script-src 'unsafe-inline'; style-src "
                            "'unsafe-inline'; img-src blob: data:; connect-src 'self'; "
                            "frame-ancestors 'none'; base-uri 'none'; form-action 'none'");
    MHD_add_response_header(r, "X-Frame-Options", "DENY");
    enum MHD_Result rc = MHD_queue_response(c, MHD_HTTP_OK, r);
    MHD_destroy_response(r);
    return rc;
}

/* A frame stopped before it was composited (docs/design.md: Serving):
 * 409, as a superseded one, but {"error": "cancelled", "reason": ...}, so
 * that the page does not ask for it again. */
static enum MHD_Result serve_cancelled(struct MHD_Connection *c, const char *why) {
    cJSON *o = cJSON_CreateObject();
    cJSON_AddStringToObject(o, "error", "cancelled");
    cJSON_AddStringToObject(o, "reason", why ? why : "cancelled");
    char *text = cJSON_PrintUnformatted(o);
    cJSON_Delete(o);
    enum MHD_Result rc = text ? serve_reply(c, MHD_HTTP_CONFLICT, "application/json", text,
                                            strlen(text), MHD_RESPMEM_MUST_COPY)
                              : MHD_NO;
    cJSON_free(text);
    return rc;
}

/* POST /cancel: the frame being rendered stops at its next piece boundary
 * (a small frame, rendered in one piece, finishes); one still queued is
 * dropped. {"cancelled": whether there was a frame to stop}. */
static enum MHD_Result serve_cancel_request(struct serve_server *s, struct MHD_Connection *c) {
    pthread_mutex_lock(&s->lock);
    int any = s->running != NULL || s->queued != NULL;
    if (s->running && !s->cancel)
        s->cancel = 1, s->cancel_why = "POST /cancel";
    if (s->queued) {
        s->queued->state = JOB_CANCELLED;
        s->queued->cancel_why = "POST /cancel";
        s->queued = NULL;
        pthread_cond_broadcast(&s->done);
    }
    pthread_mutex_unlock(&s->lock);
    const char *text = any ? "{\"cancelled\":true}" : "{\"cancelled\":false}";
    return serve_reply(c, MHD_HTTP_OK, "application/json", text, strlen(text),
                       MHD_RESPMEM_PERSISTENT);
}

/* Queues the job for the main thread and waits for its outcome. */
static enum MHD_Result serve_frame_request(struct serve_server *s, struct MHD_Connection *c,
                                           serve_conn *conn) {
    serve_job job = {0};
    job.req.frame = s->initial;
    job.req.frame.quit = 0;
    job.req.format = SERVE_PNG;
    job.req.quality = 85;
    ivr_err err = {0};
    if (serve_parse_request(conn->body ? conn->body : "", conn->length, s->range_lo, s->range_hi,
                            &s->autos, &job.req, &err))
        return serve_error(c, MHD_HTTP_BAD_REQUEST, err.msg);
    pthread_mutex_lock(&s->lock);
    if (s->stopping || s->quit) {
        pthread_mutex_unlock(&s->lock);
        return serve_error(c, MHD_HTTP_SERVICE_UNAVAILABLE, "the server is stopping");
    }
    if (s->queued)
        s->queued->state = JOB_SUPERSEDED;
    if (s->running && !s->cancel)
        s->cancel = 1, s->cancel_why = "a newer frame";
    s->queued = &job;
    job.state = JOB_QUEUED;
    pthread_cond_signal(&s->wake);
    pthread_cond_broadcast(&s->done);
    while (job.state == JOB_QUEUED || job.state == JOB_RUNNING)
        pthread_cond_wait(&s->done, &s->lock);
    pthread_mutex_unlock(&s->lock);
    if (job.state == JOB_SUPERSEDED)
        return serve_error(c, MHD_HTTP_CONFLICT, "superseded by a newer frame");
    if (job.state == JOB_CANCELLED)
        return serve_cancelled(c, job.cancel_why);
    if (job.state == JOB_STOPPED)
        return serve_error(c, MHD_HTTP_SERVICE_UNAVAILABLE, "the server is stopping");
    conn->is_failure = job.status == MHD_HTTP_INTERNAL_SERVER_ERROR;
    if (job.status != MHD_HTTP_OK) {
        enum MHD_Result rc = job.body ? serve_reply(c, job.status, job.type, job.body, job.length,
                                                    MHD_RESPMEM_MUST_COPY)
                                      : MHD_NO; /* out of memory: drop the connection */
        cJSON_free(job.body);
        return rc;
    }
    struct MHD_Response *r =
        MHD_create_response_from_buffer(job.length, job.body, MHD_RESPMEM_MUST_FREE);
    if (!r) {
        free(job.body);
        return MHD_NO;
    }
    serve_common_headers(r, job.type);
    MHD_add_response_header(r, "X-Ivr-Timing", job.timing);
    MHD_add_response_header(r, "X-Ivr-Camera", job.camera);
    if (job.histogram[0])
        MHD_add_response_header(r, "X-Ivr-Histogram", job.histogram);
    enum MHD_Result rc = MHD_queue_response(c, MHD_HTTP_OK, r);
    MHD_destroy_response(r);
    return rc;
}

static enum MHD_Result serve_quit_request(struct serve_server *s, struct MHD_Connection *c,
                                          serve_conn *conn) {
    pthread_mutex_lock(&s->lock);
    s->quit = 1;
    pthread_cond_signal(&s->wake);
    pthread_mutex_unlock(&s->lock);
    conn->is_quit = 1;
    struct MHD_Response *r = MHD_create_response_from_buffer(4, "bye\n", MHD_RESPMEM_PERSISTENT);
    if (!r)
        return MHD_NO;
    serve_common_headers(r, "text/plain; charset=utf-8");
    MHD_add_response_header(r, MHD_HTTP_HEADER_CONNECTION, "close");
    enum MHD_Result rc = MHD_queue_response(c, MHD_HTTP_OK, r);
    MHD_destroy_response(r);
    return rc;
}

/* Only these exact paths exist: nothing is ever read from disk, so no path
 * can reach outside them. */
static enum MHD_Result serve_route(struct serve_server *s, struct MHD_Connection *c,
                                   const char *url, const char *method, serve_conn *conn) {
    int get = !strcmp(method, MHD_HTTP_METHOD_GET), post = !strcmp(method, MHD_HTTP_METHOD_POST);
    if (conn->refused)
        return serve_error_closing(c, conn->refused_status, conn->refused);
    /* The page holds no data: it loads without the token (a reload after
     * it moved the token out of the address bar), and then asks for it. */
    int page = !strcmp(url, "/") && get;
    if (conn->forbidden && !page)
        return serve_error(c, MHD_HTTP_FORBIDDEN, "forbidden: give the token printed at start");
    if (conn->too_large)
        return serve_error(c, MHD_HTTP_CONTENT_TOO_LARGE, "the body is larger than 64 KiB");
    const char *paths[] = {"/", "/info", "/alive", "/frame", "/quit", "/cancel"};
    int path = -1;
    for (int i = 0; i < 6; i++)
        if (!strcmp(url, paths[i]))
            path = i;
    if (path < 0)
        return serve_error(c, MHD_HTTP_NOT_FOUND, "not found");
    if ((path <= 2 && !get) || (path >= 3 && !post))
        return serve_error(c, MHD_HTTP_METHOD_NOT_ALLOWED, "method not allowed");
    if (post && !conn->json) /* what a cross-site form could send */
        return serve_error(c, MHD_HTTP_UNSUPPORTED_MEDIA_TYPE,
                           "POST needs Content-Type: application/json or the X-Ivr-Token header");
    if (path == 0)
        return serve_page(c);
    if (path == 1)
        return serve_reply(c, MHD_HTTP_OK, "application/json", s->info_json, strlen(s->info_json),
                           MHD_RESPMEM_PERSISTENT);
    if (path == 2)
        return serve_text(c, MHD_HTTP_OK, "ivr\n");
    if (path == 3)
        return serve_frame_request(s, c, conn);
    if (path == 5)
        return serve_cancel_request(s, c);
    return serve_quit_request(s, c, conn);
}

/* How often the headers that decide a request's framing and origin occur. */
typedef struct {
    int content_length, transfer_encoding, host, origin;
} serve_header_counts;

static enum MHD_Result serve_count_header(void *cls, enum MHD_ValueKind kind, const char *key,
                                          const char *value) {
    (void)kind, (void)value;
    serve_header_counts *n = cls;
    n->content_length += !strcasecmp(key, "Content-Length");
    n->transfer_encoding += !strcasecmp(key, "Transfer-Encoding");
    n->host += !strcasecmp(key, "Host");
    n->origin += !strcasecmp(key, "Origin");
    return MHD_YES;
}

static void serve_refuse_headers(serve_conn *conn, int status, const char *msg) {
    if (!conn->refused)
        conn->refused = msg, conn->refused_status = status;
}

/* What the headers alone decide (docs/design.md: Serving): a request whose
 * framing is ambiguous, one for another host name (DNS rebinding) or from
 * another page's script, one without the token. */
static void serve_check_headers(struct serve_server *s, struct MHD_Connection *c,
                                serve_conn *conn) {
    serve_header_counts n = {0};
    MHD_get_connection_values(c, MHD_HEADER_KIND, serve_count_header, &n);
    if (n.content_length > 1 || n.host > 1 || n.origin > 1)
        serve_refuse_headers(conn, MHD_HTTP_BAD_REQUEST,
                             "a Content-Length, Host or Origin header given twice");
    if (n.content_length && n.transfer_encoding)
        serve_refuse_headers(conn, MHD_HTTP_BAD_REQUEST,
                             "both Content-Length and Transfer-Encoding");
    const char *host = MHD_lookup_connection_value(c, MHD_HEADER_KIND, "Host");
    const char *origin = MHD_lookup_connection_value(c, MHD_HEADER_KIND, "Origin");
    if (!serve_host_ok(host, s->bind, s->port))
        serve_refuse_headers(conn, MHD_HTTP_FORBIDDEN,
                             "forbidden: the Host header must name this server (its address "
                             "or localhost, with its port)");
    else if (!serve_origin_ok(origin, host))
        serve_refuse_headers(conn, MHD_HTTP_FORBIDDEN,
                             "forbidden: a request from another page (Origin is not this "
                             "server's)");
    const char *token = MHD_lookup_connection_value(c, MHD_GET_ARGUMENT_KIND, "token");
    const char *header = MHD_lookup_connection_value(c, MHD_HEADER_KIND, "X-Ivr-Token");
    conn->forbidden = !serve_token_matches(s->token, token ? token : header);
    const char *type = MHD_lookup_connection_value(c, MHD_HEADER_KIND, "Content-Type");
    conn->json = serve_json_type(type) || header != NULL;
    const char *cl = MHD_lookup_connection_value(c, MHD_HEADER_KIND, "Content-Length");
    conn->too_large = cl && strtoull(cl, NULL, 10) > SERVE_MAX_BODY;
}

/* This connection's deadlines (serve_peers.h), or NULL. */
static serve_peer *serve_peer_of(struct MHD_Connection *c) {
    const union MHD_ConnectionInfo *ci =
        MHD_get_connection_info(c, MHD_CONNECTION_INFO_SOCKET_CONTEXT);
    return ci ? ci->socket_context : NULL;
}

static enum MHD_Result serve_handle(void *cls, struct MHD_Connection *c, const char *url,
                                    const char *method, const char *version,
                                    const char *upload_data, size_t *upload_data_size,
                                    void **con_cls) {
    (void)version;
    struct serve_server *s = cls;
    serve_conn *conn = *con_cls;
    if (!conn) { /* headers only, so far */
        conn = calloc(1, sizeof *conn);
        if (!conn)
            return MHD_NO;
        *con_cls = conn;
        serve_check_headers(s, c, conn);
        return MHD_YES;
    }
    if (*upload_data_size) { /* a piece of the body: kept only while it is wanted */
        size_t n = *upload_data_size;
        *upload_data_size = 0;
        if (conn->forbidden || conn->too_large || conn->refused)
            return MHD_YES;
        if (conn->length + n > SERVE_MAX_BODY) {
            conn->too_large = 1;
            return MHD_YES;
        }
        char *grown = realloc(conn->body, conn->length + n + 1);
        if (!grown)
            return MHD_NO;
        memcpy(grown + conn->length, upload_data, n);
        conn->body = grown, conn->length += n;
        conn->body[conn->length] = 0;
        return MHD_YES;
    }
    serve_peer *peer = serve_peer_of(c);
    serve_peers_received(s->peers, peer); /* no deadline while the frame is made */
    enum MHD_Result rc = serve_route(s, c, url, method, conn);
    serve_peers_sending(s->peers, peer);
    return rc;
}

/* A connection opens or closes: its deadlines. */
static void serve_connection(void *cls, struct MHD_Connection *c, void **socket_context,
                             enum MHD_ConnectionNotificationCode code) {
    struct serve_server *s = cls;
    if (code == MHD_CONNECTION_NOTIFY_STARTED) {
        const union MHD_ConnectionInfo *ci =
            MHD_get_connection_info(c, MHD_CONNECTION_INFO_CONNECTION_FD);
        *socket_context = ci ? serve_peers_open(s->peers, ci->connect_fd) : NULL;
    } else {
        serve_peers_close(s->peers, *socket_context);
        *socket_context = NULL;
    }
}

/* A request line arrived (before its headers): a request began. */
static void *serve_request_began(void *cls, const char *uri, struct MHD_Connection *c) {
    struct serve_server *s = cls;
    (void)uri;
    serve_peers_began(s->peers, serve_peer_of(c));
    return NULL; /* the handler's *con_cls starts NULL */
}

static void serve_completed(void *cls, struct MHD_Connection *c, void **con_cls,
                            enum MHD_RequestTerminationCode code) {
    (void)code;
    struct serve_server *s = cls;
    serve_conn *conn = *con_cls;
    serve_peers_answered(s->peers, serve_peer_of(c)); /* the next request's deadline starts */
    if (!conn)
        return;
    if (conn->is_failure) {
        pthread_mutex_lock(&s->lock);
        s->failure_answered = 1;
        pthread_mutex_unlock(&s->lock);
    }
    if (conn->is_quit) {
        pthread_mutex_lock(&s->lock);
        s->quit_answered = 1;
        pthread_mutex_unlock(&s->lock);
    }
    free(conn->body);
    free(conn);
    *con_cls = NULL;
}

int serve_listen(struct serve_server *s, const serve_address *where, ivr_err *err) {
    struct sockaddr_in addr;
    memset(&addr, 0, sizeof addr);
    addr.sin_family = AF_INET;
    addr.sin_port = htons((uint16_t)where->port);
    if (inet_pton(AF_INET, where->bind, &addr.sin_addr) != 1)
        return ivr_fail(err, "--serve-bind: '%s' is not an IPv4 address", where->bind);
    s->peers = serve_peers_start(SERVE_WAITING, SERVE_RECEIVE_S, SERVE_SEND_S);
    if (!s->peers)
        return ivr_fail(err, "--serve: cannot start the connection deadlines' thread");
    s->daemon = MHD_start_daemon(
        MHD_USE_INTERNAL_POLLING_THREAD | MHD_USE_THREAD_PER_CONNECTION | MHD_USE_POLL,
        (uint16_t)where->port, NULL, NULL, serve_handle, s, MHD_OPTION_SOCK_ADDR,
        (struct sockaddr *)&addr, MHD_OPTION_CONNECTION_LIMIT, (unsigned)SERVE_CONNECTIONS,
        MHD_OPTION_CONNECTION_TIMEOUT, (unsigned)SERVE_IDLE_S, MHD_OPTION_NOTIFY_COMPLETED,
        serve_completed, s, MHD_OPTION_NOTIFY_CONNECTION, serve_connection, s,
        MHD_OPTION_URI_LOG_CALLBACK, serve_request_began, s, MHD_OPTION_END);
    if (!s->daemon)
        return ivr_fail(err, "--serve: cannot listen on %s port %d (%s)", where->bind, where->port,
                        errno ? strerror(errno) : "in use?");
    const union MHD_DaemonInfo *di = MHD_get_daemon_info(s->daemon, MHD_DAEMON_INFO_BIND_PORT);
    s->port = di ? di->port : where->port;
    return 0;
}

void serve_unlisten(struct serve_server *s) {
    if (s->daemon)
        MHD_stop_daemon(s->daemon); /* closes every connection: their peers go */
    serve_peers_stop(s->peers);
}
