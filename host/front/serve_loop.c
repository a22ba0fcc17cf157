/* The frames of --serve (docs/design.md: Serving): rank 0's main thread
 * takes the job waiting in the one-place slot (a newer request superseded
 * any older one still queued, never the one being rendered), broadcasts
 * its frame, renders it with every rank through the driver's callbacks,
 * encodes it and hands the bytes back to the waiting handler; the other
 * ranks wait in the broadcast. Only this thread calls MPI. Of the server's
 * shared state (serve_internal.h) it moves, under the lock, queued to
 * running and each job to its end state, and clears cancel; it reads quit
 * and the signal flag. */
#include <microhttpd.h>
#include <mpi.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "base/clock.h"
#include "base/watchdog.h"
#include "front/serve_internal.h"

/* How long the main thread sleeps between looks at the signal flag, and the
 * other ranks between looks at the broadcast. */
#define SERVE_POLL_NS 100000000L
#define SERVE_BCAST_POLL_NS 200000L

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

/* The shown step's histogram as the page reads it: "time=K;bins=C,C,...";
 * empty where the frame has none (a single volume: GET /info has it). */
static void serve_histogram_header(char *out, size_t size, const serve_image *img) {
    out[0] = 0;
    if (!img->histogram)
        return;
    size_t n = (size_t)snprintf(out, size, "time=%d;bins=", img->time);
    for (int b = 0; b < SERVE_HISTOGRAM_BINS && n < size; b++)
        n += (size_t)snprintf(out + n, size - n, "%s%.0f", b ? "," : "", img->histogram[b]);
    if (n >= size)
        out[0] = 0; /* cannot happen with counts below 1e15; never a cut list */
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
    serve_histogram_header(job->histogram, sizeof job->histogram, img);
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

int serve_cancel_requested(struct serve_server *s) {
    if (!s)
        return 0;
    pthread_mutex_lock(&s->lock);
    int stop = s->cancel || s->quit || serve_signalled;
    pthread_mutex_unlock(&s->lock);
    return stop;
}
