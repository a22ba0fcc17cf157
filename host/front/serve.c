/* --serve (docs/design.md: Serving). libmicrohttpd answers each connection
 * on its own thread; a POST /frame waits in a one-place slot that the main
 * thread takes frames from. A new request supersedes one still queued
 * (latest wins: a dragging browser never builds a backlog), never the one
 * being rendered. The main thread broadcasts the frame, renders it with
 * every rank, encodes it and hands the bytes back to the waiting handler.
 * Only the main thread calls MPI. */
#define _GNU_SOURCE /* pthread_sigmask and friends with -std=c11 */
#include "front/serve.h"

#include <arpa/inet.h>
#include <cjson/cJSON.h>
#include <errno.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <microhttpd.h>
#include <mpi.h>
#include <png.h>
#include <pthread.h>
#include <signal.h>
#include <stdio.h> /* before jpeglib.h, which needs FILE */
#include <jpeglib.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <time.h>
#include <unistd.h>

#include "base/clock.h"
#include "front/serve_peers.h"
#include "run/stats.h"
#include "base/watchdog.h"

extern const char ivr_web_page[]; /* build/gen/web_embedded.c (tools/embed-web.sh) */

/* How long the main thread sleeps between looks at the signal flag, and the
 * other ranks between looks at the broadcast. */
#define SERVE_POLL_NS 100000000L
#define SERVE_BCAST_POLL_NS 200000L
/* Connections (serve_peers.h): at most SERVE_WAITING still sending their
 * request, within SERVE_RECEIVE_S of connecting or of the last answer; the
 * rest of SERVE_CONNECTIONS is room for requests that arrived whole. */
#define SERVE_CONNECTIONS 96
#define SERVE_WAITING 32
#define SERVE_RECEIVE_S 10.0
#define SERVE_SEND_S 60.0
#define SERVE_IDLE_S 30 /* libmicrohttpd's own timeout, which restarts on every byte */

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
} serve_job;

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

static volatile sig_atomic_t serve_signalled;

static void serve_on_signal(int sig) {
    (void)sig;
    serve_signalled = 1;
}

static void serve_sleep(long ns) {
    struct timespec t = {0, ns};
    nanosleep(&t, NULL);
}

/* ---- the token ---- */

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
static int serve_take_token(struct serve_server *s, const char *file, ivr_err *err) {
    const char *env = getenv("IVR_SERVE_TOKEN");
    if (file) {
        s->token_from = "--serve-token-file";
        return serve_read_token(file, s->token, err);
    }
    if (env && *env) {
        s->token_from = "$IVR_SERVE_TOKEN";
        return serve_token_parse(env, strlen(env), "IVR_SERVE_TOKEN", s->token, err);
    }
    return serve_make_token(s->token, err);
}

static int serve_token_ok(const struct serve_server *s, const char *given) {
    return serve_token_matches(s->token, given);
}

/* ---- encoding ---- */

typedef struct {
    unsigned char *data;
    size_t length, capacity;
    int failed;
} serve_buffer;

static void serve_png_write(png_structp png, png_bytep data, size_t n) {
    serve_buffer *b = png_get_io_ptr(png);
    if (b->failed)
        return;
    if (b->length + n > b->capacity) {
        size_t cap = b->capacity ? 2 * b->capacity : 65536;
        while (cap < b->length + n)
            cap *= 2;
        unsigned char *grown = realloc(b->data, cap);
        if (!grown) {
            b->failed = 1;
            return;
        }
        b->data = grown, b->capacity = cap;
    }
    memcpy(b->data + b->length, data, n);
    b->length += n;
}

static void serve_png_flush(png_structp png) {
    (void)png;
}

/* Fast compression: the image crosses a local link, time matters more. */
static int serve_encode_png(const unsigned char *rgb, int w, int h, serve_buffer *out) {
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
    png_infop info = png ? png_create_info_struct(png) : NULL;
    if (!info || setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, info ? &info : NULL);
        return -1;
    }
    png_set_write_fn(png, out, serve_png_write, serve_png_flush);
    png_set_IHDR(png, info, (png_uint_32)w, (png_uint_32)h, 8, PNG_COLOR_TYPE_RGB,
                 PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_set_compression_level(png, 1);
    png_set_filter(png, 0, PNG_FILTER_SUB);
    png_write_info(png, info);
    for (int y = 0; y < h; y++)
        png_write_row(png, rgb + (size_t)y * w * 3);
    png_write_end(png, NULL);
    png_destroy_write_struct(&png, &info);
    return out->failed ? -1 : 0;
}

static int serve_encode_jpeg(const unsigned char *rgb, int w, int h, int quality,
                             serve_buffer *out) {
    struct jpeg_compress_struct c;
    struct jpeg_error_mgr jerr;
    c.err = jpeg_std_error(&jerr);
    jpeg_create_compress(&c);
    unsigned long length = 0;
    jpeg_mem_dest(&c, &out->data, &length);
    c.image_width = (JDIMENSION)w, c.image_height = (JDIMENSION)h;
    c.input_components = 3, c.in_color_space = JCS_RGB;
    jpeg_set_defaults(&c);
    jpeg_set_quality(&c, quality, TRUE);
    c.dct_method = JDCT_IFAST;
    jpeg_start_compress(&c, TRUE);
    while (c.next_scanline < c.image_height) {
        JSAMPROW row = (JSAMPROW)(rgb + (size_t)c.next_scanline * w * 3);
        jpeg_write_scanlines(&c, &row, 1);
    }
    jpeg_finish_compress(&c);
    jpeg_destroy_compress(&c);
    out->length = length;
    return 0;
}

/* ---- GET /info ---- */

/* A cheap histogram for the page's editor: up to 32 evenly spaced z-planes
 * of the source file, read on rank 0 alone. */
static int serve_histogram(const ivr_volume_info *v, double lo, double hi, double *bins,
                           ivr_err *err) {
    memset(bins, 0, SERVE_HISTOGRAM_BINS * sizeof *bins);
    ivr_voxel_type t = voxel_memory_type(v->type);
    size_t plane = (size_t)v->dims[0] * v->dims[1];
    void *buf = malloc(plane * voxel_type_size(t));
    if (!buf)
        return ivr_fail(err, "--serve: out of memory for the histogram");
    int planes = v->dims[2] < 32 ? v->dims[2] : 32;
    double scale = hi > lo ? SERVE_HISTOGRAM_BINS / (hi - lo) : 0;
    for (int k = 0; k < planes; k++) {
        int z = (int)((long long)k * v->dims[2] / planes);
        ivr_box3i box = {{0, 0, z}, {v->dims[0], v->dims[1], z + 1}};
        if (volume_read_box(v, &box, buf, err)) {
            free(buf);
            return -1;
        }
        for (size_t i = 0; i < plane; i++) {
            double x = t == IVR_U8    ? ((unsigned char *)buf)[i]
                       : t == IVR_U16 ? ((uint16_t *)buf)[i]
                                      : ((float *)buf)[i];
            if (!(x >= lo && x <= hi))
                continue;
            int b = (int)((x - lo) * scale);
            bins[b < SERVE_HISTOGRAM_BINS ? b : SERVE_HISTOGRAM_BINS - 1] += 1;
        }
    }
    free(buf);
    return 0;
}

static cJSON *serve_points_json(const serve_frame *f) {
    cJSON *points = cJSON_CreateArray();
    for (int p = 0; p < f->points; p++)
        cJSON_AddItemToArray(points, cJSON_CreateDoubleArray(f->tf[p], 5));
    return points;
}

static cJSON *serve_frame_json(const serve_frame *f) {
    cJSON *o = cJSON_CreateObject();
    cJSON_AddNumberToObject(o, "azimuth", f->azimuth);
    cJSON_AddNumberToObject(o, "elevation", f->elevation);
    cJSON_AddNumberToObject(o, "zoom", f->zoom);
    if (f->has_center)
        cJSON_AddItemToObject(o, "center", cJSON_CreateDoubleArray(f->center, 3));
    else
        cJSON_AddNullToObject(o, "center");
    cJSON_AddNumberToObject(o, "width", f->width);
    cJSON_AddNumberToObject(o, "height", f->height);
    cJSON_AddNumberToObject(o, "step", f->step);
    cJSON_AddBoolToObject(o, "shade", f->shade);
    cJSON_AddBoolToObject(o, "tint", f->tint);
    const char *by[] = {"rank", "group", "member"};
    cJSON_AddStringToObject(o, "tint_by", by[f->tint_by >= 0 && f->tint_by < 3 ? f->tint_by : 0]);
    cJSON_AddNumberToObject(o, "time", f->time);
    cJSON_AddItemToObject(o, "points", serve_points_json(f));
    return o;
}

static cJSON *serve_presets_json(double lo, double hi, const tf_auto_spec *autos) {
    cJSON *presets = cJSON_CreateObject();
    static tf_function tf; /* large; built once at start */
    serve_frame f;
    for (const char *const *p = tf_preset_names(); *p; p++) {
        if (tf_preset_with(*p, lo, hi, autos, &tf, NULL) || tf.count > SERVE_MAX_POINTS)
            continue;
        f.points = tf.count;
        for (int i = 0; i < tf.count; i++) {
            f.tf[i][0] = tf.points[i].value;
            memcpy(&f.tf[i][1], tf.points[i].rgba, sizeof tf.points[i].rgba);
        }
        cJSON_AddItemToObject(presets, *p, serve_points_json(&f));
    }
    return presets;
}

static char *serve_info_json(const serve_info *info, const double *bins) {
    cJSON *o = cJSON_CreateObject();
    const ivr_volume_info *v = info->volume;
    cJSON_AddItemToObject(o, "dims", cJSON_CreateIntArray(v->dims, 3));
    cJSON_AddItemToObject(o, "spacing", cJSON_CreateDoubleArray(v->spacing, 3));
    cJSON_AddStringToObject(o, "type", voxel_type_name(v->type));
    double range[2] = {info->range_lo, info->range_hi}, data[2] = {info->data_min, info->data_max};
    cJSON_AddItemToObject(o, "range", cJSON_CreateDoubleArray(range, 2));
    cJSON_AddItemToObject(o, "data_range", cJSON_CreateDoubleArray(data, 2));
    cJSON_AddItemToObject(o, "histogram", cJSON_CreateDoubleArray(bins, SERVE_HISTOGRAM_BINS));
    cJSON_AddItemToObject(o, "presets",
                          serve_presets_json(info->range_lo, info->range_hi, &info->autos));
    cJSON_AddItemToObject(o, "initial", serve_frame_json(&info->initial));
    cJSON_AddNumberToObject(o, "ranks", info->ranks);
    cJSON_AddNumberToObject(o, "groups", info->groups);
    cJSON_AddNumberToObject(o, "members", info->members);
    cJSON *palette = cJSON_AddArrayToObject(o, "tint_palette");
    for (int k = 0; k < SERVE_TINT_COLOURS; k++) {
        unsigned char c[3];
        serve_tint_colour(k, c);
        int rgb[3] = {c[0], c[1], c[2]};
        cJSON_AddItemToArray(palette, cJSON_CreateIntArray(rgb, 3));
    }
    cJSON_AddStringToObject(o, "device", info->device ? info->device : "");
    cJSON_AddNumberToObject(o, "max_side", SERVE_MAX_SIDE);
    cJSON_AddNumberToObject(o, "max_points", SERVE_MAX_POINTS);
    cJSON *limits = cJSON_AddObjectToObject(o, "limits");
    cJSON_AddNumberToObject(limits, "max_samples", info->max_samples);
    cJSON_AddNumberToObject(limits, "mem_limit", info->mem_limit);
    cJSON_AddNumberToObject(limits, "diagonal", info->diagonal);
    cJSON *world = cJSON_AddObjectToObject(o, "world");
    cJSON_AddItemToObject(world, "lo", cJSON_CreateDoubleArray(info->world_lo, 3));
    cJSON_AddItemToObject(world, "hi", cJSON_CreateDoubleArray(info->world_hi, 3));
    cJSON_AddNumberToObject(o, "steps", info->steps > 0 ? info->steps : 1);
    cJSON *numbers = cJSON_AddArrayToObject(o, "step_numbers");
    for (int k = 0; info->step_numbers && k < info->steps; k++)
        cJSON_AddItemToArray(numbers, cJSON_CreateNumber((double)info->step_numbers[k]));
    char *text = cJSON_PrintUnformatted(o);
    cJSON_Delete(o);
    return text;
}

/* ---- HTTP ---- */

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

/* An error as the page reads it: {"error": message} and, for a frame over
 * a limit, which limit and what would fit. A new string (cJSON_free). */
static char *serve_error_json(const char *msg, const serve_refusal *why) {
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

int serve_cancel_requested(struct serve_server *s) {
    if (!s)
        return 0;
    pthread_mutex_lock(&s->lock);
    int stop = s->cancel || s->quit || serve_signalled;
    pthread_mutex_unlock(&s->lock);
    return stop;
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
    conn->forbidden = !serve_token_ok(s, token ? token : header);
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

/* ---- start and stop ---- */

static void serve_signals(void) {
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = serve_on_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);
}

static int serve_listen(struct serve_server *s, const serve_address *where, ivr_err *err) {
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

int serve_start(int rank, const serve_address *where, const serve_info *info,
                struct serve_server **out, ivr_err *err) {
    *out = NULL;
    serve_signals();
    if (rank != 0)
        return 0;
    struct serve_server *s = calloc(1, sizeof *s);
    double *bins = calloc(SERVE_HISTOGRAM_BINS, sizeof *bins);
    if (!s || !bins) {
        free(s), free(bins);
        return ivr_fail(err, "--serve: out of memory");
    }
    pthread_mutex_init(&s->lock, NULL);
    pthread_cond_init(&s->wake, NULL);
    pthread_cond_init(&s->done, NULL);
    s->initial = info->initial;
    s->range_lo = info->range_lo, s->range_hi = info->range_hi, s->autos = info->autos;
    snprintf(s->bind, sizeof s->bind, "%s", where->bind);
    *out = s;
    int rc = serve_take_token(s, where->token_file, err) ||
             serve_histogram(info->volume, info->data_min, info->data_max, bins, err);
    if (rc == 0 && !(s->info_json = serve_info_json(info, bins)))
        rc = ivr_fail(err, "--serve: out of memory");
    free(bins);
    if (rc == 0 && serve_listen(s, where, err))
        rc = -1;
    if (rc)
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
    if (s->daemon)
        MHD_stop_daemon(s->daemon); /* closes every connection: their peers go */
    serve_peers_stop(s->peers);
    pthread_mutex_destroy(&s->lock);
    pthread_cond_destroy(&s->wake);
    pthread_cond_destroy(&s->done);
    cJSON_free(s->info_json);
    free(s);
}

/* ---- the loop ---- */

/* Rank 0's main thread: the next job, or NULL on a quit. */
static serve_job *serve_next_job(struct serve_server *s) {
    pthread_mutex_lock(&s->lock);
    while (!s->queued && !s->quit && !serve_signalled) {
        watchdog_stage("serve: waiting for the browser");
        struct timespec until;
        clock_gettime(CLOCK_REALTIME, &until);
        until.tv_nsec += SERVE_POLL_NS;
        if (until.tv_nsec >= 1000000000L)
            until.tv_sec++, until.tv_nsec -= 1000000000L;
        pthread_cond_timedwait(&s->wake, &s->lock, &until);
    }
    serve_job *job = s->quit || serve_signalled ? NULL : s->queued;
    if (job) {
        job->state = JOB_RUNNING;
        s->queued = NULL;
        s->running = job;
        s->cancel = 0, s->cancel_why = NULL;
    }
    pthread_mutex_unlock(&s->lock);
    return job;
}

static void serve_finish(struct serve_server *s, serve_job *job) {
    pthread_mutex_lock(&s->lock);
    job->state = JOB_DONE;
    s->running = NULL;
    pthread_cond_broadcast(&s->done);
    pthread_mutex_unlock(&s->lock);
}

/* A frame the ranks stopped between pieces: the handler answers it. */
static void serve_cancel_job(struct serve_server *s, serve_job *job) {
    pthread_mutex_lock(&s->lock);
    job->state = JOB_CANCELLED;
    job->cancel_why = s->cancel_why ? s->cancel_why
                      : s->quit     ? "the server is stopping"
                                    : "a signal";
    s->running = NULL;
    s->cancel = 0;
    pthread_cond_broadcast(&s->done);
    pthread_mutex_unlock(&s->lock);
}

/* A frame that fails or is refused before it starts: its JSON error. */
static void serve_refuse(struct serve_server *s, serve_job *job, int status, const char *msg,
                         const serve_refusal *why) {
    job->status = status;
    job->body = (unsigned char *)serve_error_json(msg, why);
    job->length = job->body ? strlen((char *)job->body) : 0;
    job->type = "application/json";
    serve_finish(s, job);
}

/* Ranks other than 0 wait here; the non-blocking broadcast and a short
 * sleep keep an idle rank off the CPU. */
static void serve_receive(serve_frame *f) {
    MPI_Request req;
    MPI_Ibcast(f, sizeof *f, MPI_BYTE, 0, MPI_COMM_WORLD, &req);
    int done = 0;
    for (long polls = 0; !done; polls++) {
        MPI_Test(&req, &done, MPI_STATUS_IGNORE);
        if (!done)
            serve_sleep(SERVE_BCAST_POLL_NS);
        if (polls % 4096 == 0)
            watchdog_stage("serve: waiting for rank 0");
    }
}

static void serve_send(serve_frame *f) {
    MPI_Request req;
    MPI_Ibcast(f, sizeof *f, MPI_BYTE, 0, MPI_COMM_WORLD, &req);
    MPI_Wait(&req, MPI_STATUS_IGNORE);
}

/* Encodes the finished frame into the job, with what it cost. */
static void serve_deliver(serve_job *job, serve_image *img, double t_start) {
    watchdog_stage("serve: encode");
    if (job->req.frame.tint)
        serve_tint(img, job->req.frame.tint_by);
    double t0 = ivr_now();
    serve_buffer buf = {0};
    int jpeg = job->req.format == SERVE_JPEG;
    int rc = jpeg ? serve_encode_jpeg(img->rgb, img->width, img->height, job->req.quality, &buf)
                  : serve_encode_png(img->rgb, img->width, img->height, &buf);
    double encode = ivr_now() - t0;
    if (rc) {
        free(buf.data);
        job->status = MHD_HTTP_INTERNAL_SERVER_ERROR;
        job->body = (unsigned char *)serve_error_json("cannot encode the image", NULL);
        job->length = job->body ? strlen((char *)job->body) : 0;
        job->type = "application/json";
        return;
    }
    job->status = MHD_HTTP_OK;
    job->body = buf.data, job->length = buf.length;
    job->type = jpeg ? "image/jpeg" : "image/png";
    const serve_timing *t = &img->timing;
    snprintf(job->timing, sizeof job->timing,
             "render=%.6f;composite=%.6f;gather=%.6f;encode=%.6f;server=%.6f;bytes=%zu;"
             "composite_bytes=%llu;gather_bytes=%llu;width=%d;height=%d",
             t->render_s, t->composite_s, t->gather_s, encode, ivr_now() - t_start, buf.length,
             (unsigned long long)t->bytes_composite, (unsigned long long)t->bytes_gather,
             img->width, img->height);
    snprintf(job->camera, sizeof job->camera,
             "right=%.9g,%.9g,%.9g;up=%.9g,%.9g,%.9g;half_height=%.9g;center=%.9g,%.9g,%.9g",
             img->right[0], img->right[1], img->right[2], img->up[0], img->up[1], img->up[2],
             img->half_height, img->center[0], img->center[1], img->center[2]);
}

/* Waits (bounded: 1 s) for an answer that ends the loop, to POST /quit or
 * to a frame that failed on every rank, to leave before the server closes
 * its connections. */
static void serve_flush(struct serve_server *s, const int *answered_flag, int wanted) {
    for (int i = 0; i < 20; i++) {
        pthread_mutex_lock(&s->lock);
        int answered = *answered_flag || !wanted;
        pthread_mutex_unlock(&s->lock);
        if (answered)
            return;
        serve_sleep(50000000L);
    }
}

static int serve_loop_root(struct serve_server *s, const serve_pipeline *p, ivr_err *err) {
    for (;;) {
        serve_job *job = serve_next_job(s);
        serve_frame f = {.quit = 1};
        if (job) {
            double t_start = ivr_now();
            serve_refusal why = {0};
            if (p->check(p->user, &job->req.frame, &why, err)) {
                /* Over a limit: 422, the request was well formed. */
                serve_refuse(s, job,
                             why.limit ? MHD_HTTP_UNPROCESSABLE_CONTENT : MHD_HTTP_BAD_REQUEST,
                             err->msg, &why);
                continue;
            }
            f = job->req.frame;
            serve_send(&f);
            serve_image img = {0};
            int rc = p->frame(p->user, &f, &img, err);
            if (rc < 0) {
                /* Another rank's failure leaves rank 0's own message empty:
                 * ivr_agree printed that rank's on stderr. */
                serve_refuse(s, job, MHD_HTTP_INTERNAL_SERVER_ERROR,
                             err->msg[0] ? err->msg
                                         : "the frame failed on another rank: every rank "
                                           "stops (the message is on rank 0's stderr)",
                             NULL);
                serve_flush(s, &s->failure_answered, 1);
                return -1;
            }
            if (rc == SERVE_CANCELLED) {
                serve_cancel_job(s, job);
                continue;
            }
            serve_deliver(job, &img, t_start);
            serve_finish(s, job);
            continue;
        }
        if (serve_signalled)
            printf("ivr: interrupted: stopping every rank\n");
        fflush(stdout);
        serve_send(&f);
        serve_flush(s, &s->quit_answered, s->quit);
        return 0;
    }
}

int serve_loop(int rank, struct serve_server *s, const serve_pipeline *p, ivr_err *err) {
    if (rank == 0)
        return serve_loop_root(s, p, err);
    for (;;) {
        serve_frame f;
        serve_receive(&f);
        if (f.quit)
            return 0;
        serve_image img;
        if (p->frame(p->user, &f, &img, err) < 0)
            return -1;
    }
}
