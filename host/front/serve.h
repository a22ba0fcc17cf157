/* Interactive exploration in the browser, `ivr VOLUME --serve [PORT]`
 * (docs/design.md: Serving). Rank 0 runs an HTTP server (libmicrohttpd, its
 * own threads) that serves one page embedded in the binary and turns each
 * POST /frame into a serve_frame; the main thread broadcasts it to every
 * rank, which then run the same collective frame as a batch frame, so a
 * served image equals the batch image of the same parameters bit for bit.
 * The other ranks wait in the broadcast. The front's public header: its
 * files (serve_internal.h lists them) know nothing of the pipeline, the
 * driver hands them callbacks. */
#ifndef IVR_SERVE_H
#define IVR_SERVE_H

#include <stddef.h>
#include <stdint.h>

#include "base/error.h"
#include "output/gather.h"
#include "input/tf.h"
#include "input/volume.h"

#define SERVE_MAX_POINTS 64  /* control points of a served transfer function */
#define SERVE_MAX_SIDE 8192  /* image width and height */
#define SERVE_MAX_BODY 65536 /* bytes of a request body */
#define SERVE_TOKEN_CHARS 32 /* hex characters of a random access token */
#define SERVE_TOKEN_MIN 16   /* characters of a given token (--serve-token-file) */
#define SERVE_TOKEN_MAX 128
#define SERVE_HISTOGRAM_BINS 128

/* 1 when GIVEN is exactly TOKEN, compared in constant time; 0 for NULL, any
 * other length or any differing character. */
int serve_token_matches(const char *token, const char *given);

/* One frame's parameters, broadcast from rank 0 as plain bytes: fixed size,
 * no pointers. A frame with quit set ends every rank's loop. */
typedef struct {
    int32_t quit;
    int32_t width, height;
    int32_t shade;      /* 1: gradient shading */
    int32_t tint;       /* 1: tint each pixel by the rank that delivered it (rank 0 only) */
    int32_t tint_by;    /* the tint's colour per SERVE_TINT_RANK, _GROUP or _MEMBER */
    int32_t points;     /* control points used, 1 .. SERVE_MAX_POINTS */
    int32_t time;       /* the time series' step shown, 0 .. steps - 1 (0: a single volume) */
    int32_t has_center; /* 1: center is the point looked at, as --center */
    double center[3];   /* world units; has_center 0: the volume's centre */
    double azimuth, elevation, zoom; /* the camera, as --view AZ,EL and --zoom F */
    double step;                     /* as --step: smallest voxel spacings */
    double tf[SERVE_MAX_POINTS][5];  /* value, r, g, b, a as a text transfer function */
} serve_frame;

/* What one frame cost: the slowest rank's seconds per stage (the gather
 * includes convert and rearrange) and the bytes all ranks sent. */
typedef struct {
    double render_s, composite_s, gather_s;
    uint64_t bytes_composite, bytes_gather;
} serve_timing;

/* A finished frame on rank 0: the W x H RGB8 image, rows top first, and
 * where each rank's pixels lie, for the tint (see serve_tint). */
typedef struct {
    unsigned char *rgb;
    int width, height;
    int ranks;
    const int *tiles; /* GATHER_HEADER_INTS a rank (gather.h): local ID, x0 y0 x1 y1 in its
                         compact image, ... */
    const ivr_pixel_lattice *lattice; /* per local ID */
    int members;                      /* ranks per group: rank q is member q % members of group
                                         q / members (host/plan/layout.h) */
    serve_timing timing;
    /* The frame's camera, for the page's pan: unit image right and up
     * vectors (world) and the half view height (world units, orthographic;
     * tan(fov/2) perspective), and the point looked at. */
    double right[3], up[3], half_height, center[3];
    /* A series: the shown step's histogram (SERVE_HISTOGRAM_BINS counts over
     * the first step's data range, as GET /info's), which the frame's
     * X-Ivr-Histogram header carries to the page; NULL otherwise. */
    const double *histogram;
    int time;
} serve_image;

/* Why a frame was refused before it started, beyond the message: the limit
 * it is over and what would fit (the page shows it). */
typedef struct {
    const char
        *limit; /* "mem-limit" or "serve-max-samples" (the flag); NULL: the parameters themselves */
    int width, height; /* the largest size of the same shape that fits at this step (0: none) */
    double step;       /* the smallest step that fits at this size (0: none, or not the cause) */
} serve_refusal;

typedef struct {
    void *user;
    /* Collective: every rank renders frame f; on rank 0 fills *image.
     * A failure (-1) is agreed by all ranks and ends the loop; a frame
     * stopped on serve_cancel_requested returns SERVE_CANCELLED on every
     * rank, and its request is answered 409 {"error": "cancelled"}. */
    int (*frame)(void *user, const serve_frame *f, serve_image *image, ivr_err *err);
    /* Rank 0, before a frame is broadcast: refuses parameters the layout
     * cannot take (an image smaller than the pixel strides) and frames over
     * the cost bounds (--mem-limit, --serve-max-samples), so that a bad or
     * too costly request fails alone instead of every rank. */
    int (*check)(void *user, const serve_frame *f, serve_refusal *why, ivr_err *err);
} serve_pipeline;

/* What GET /info tells the page. */
typedef struct {
    const ivr_volume_info *volume;
    double range_lo, range_hi, data_min, data_max;
    tf_auto_spec autos; /* the "auto" preset's (tf.h) */
    int ranks, groups, members;
    serve_frame initial; /* the command line's frame */
    const char *device;
    int steps;                       /* a time series' steps (the page's time slider), else 1 */
    const long *step_numbers;        /* each step's number, or NULL for a single volume */
    double max_samples;              /* --serve-max-samples */
    double mem_limit;                /* --mem-limit (0: none) */
    double diagonal;                 /* the volume's diagonal in finest voxel spacings */
    double world_lo[3], world_hi[3]; /* the volume's box in world units (the page's pan) */
} serve_info;

/* Where rank 0 listens, and the token it wants. */
typedef struct {
    const char *bind;       /* IPv4 address */
    int port;               /* 0: a free one */
    const char *token_file; /* --serve-token-file, or NULL: $IVR_SERVE_TOKEN, or random */
} serve_address;

typedef struct serve_server serve_server;

/* Rank 0 alone, serial: a cheap histogram of volume v for the page's
 * editor, SERVE_HISTOGRAM_BINS counts of the values in [lo, hi] on up to 32
 * evenly spaced z-planes. */
int serve_histogram(const ivr_volume_info *v, double lo, double hi, double *bins, ivr_err *err);

/* Installs the SIGINT and SIGTERM handlers on every rank; on rank 0 also
 * makes the token, the histogram and the /info answer, starts listening and
 * prints the page's URL with its token (*server stays NULL elsewhere). Not
 * collective: the caller agrees on the outcome. */
int serve_start(int rank, const serve_address *where, const serve_info *info, serve_server **server,
                ivr_err *err);

/* Collective: frames until a quit (POST /quit, or SIGINT or SIGTERM on rank
 * 0) or a failed frame (already agreed by pipeline->frame). Returns 0 after
 * a quit, -1 after a failed frame, on every rank alike. */
int serve_loop(int rank, serve_server *server, const serve_pipeline *pipeline, ivr_err *err);

#define SERVE_CANCELLED 1

/* Rank 0's main thread, between pieces of a frame: 1 when a newer POST
 * /frame, a POST /cancel, a quit or a signal asked the running frame to
 * stop (docs/design.md: Serving); 0 otherwise and for NULL. */
int serve_cancel_requested(serve_server *server);

/* Answers the requests still waiting, stops listening, frees (NULL: no-op). */
void serve_stop(serve_server *server);

/* ---- pure parts, for the tests ---- */

/* Parses a POST /frame body: JSON with the fields azimuth, elevation, zoom,
 * center ([x, y, z] in world units, as --center, or null: the volume's
 * centre), width, height, shade, step, tint, time (a series' step, 0-based; the
 * driver refuses one past the last), either preset (a name) or points
 * ([[value, r, g, b, a], ...], ascending values) and optionally format
 * ("png" or "jpeg") and quality (1..100). Unknown fields, wrong types and
 * values out of range are refused with a message. Starts from *base (the
 * previous frame), so a body may give only some fields. */
typedef enum { SERVE_PNG = 0, SERVE_JPEG = 1 } serve_format;
typedef struct {
    serve_frame frame;
    serve_format format;
    int quality;
} serve_request;
int serve_parse_request(const char *body, size_t length, double range_lo, double range_hi,
                        const tf_auto_spec *autos, serve_request *req, ivr_err *err);

/* The transfer function of a frame's control points. */
void serve_frame_tf(const serve_frame *f, tf_function *tf);

/* The most samples frame f's rays can take over all ranks: width x height
 * x ceil(diagonal / step), diagonal in finest voxel spacings. */
double serve_frame_samples(const serve_frame *f, double diagonal);

/* Refuses a frame over the sample budget with a message naming the bound,
 * the budget and what would fit (*why: the largest size of the same shape
 * at this step, the smallest step at this size). */
int serve_check_samples(const serve_frame *f, double diagonal, double budget, serve_refusal *why,
                        ivr_err *err);

/* The largest size of shape width:height, scaled by at most 1, for which
 * fits(w, h, user) holds (a bisection over the scale; fits must grow
 * false with the size); 0 x 0 when none does. */
void serve_largest_fit(int width, int height, int (*fits)(int w, int h, void *user), void *user,
                       int *fit_w, int *fit_h);

/* The Host header names this server: the bound address or, for a loopback
 * or any-address bind, localhost or an IPv4 literal the bind allows, each
 * with this port (no port: 80). A missing Host is refused. */
int serve_host_ok(const char *host, const char *bind, int port);

/* An Origin header, when there is one, is the page's own: http:// and the
 * Host header already checked. */
int serve_origin_ok(const char *origin, const char *host);

/* A Content-Type of application/json (parameters allowed). */
int serve_json_type(const char *content_type);

/* The token in text (a file's first line, or an environment variable):
 * SERVE_TOKEN_MIN to SERVE_TOKEN_MAX of A-Z a-z 0-9 . _ ~ -, surrounding
 * white space dropped; into token (SERVE_TOKEN_MAX + 1 bytes). what names
 * the source in the message. */
int serve_token_parse(const char *text, size_t length, const char *what, char *token, ivr_err *err);

/* Tints image->rgb in place: each pixel is mixed half and half with the
 * colour of the rank whose tile delivered it (docs/design.md: Serving):
 * by = SERVE_TINT_RANK its rank's colour, _GROUP its group's, _MEMBER its
 * member's (local ID), so that with many ranks the pattern stays legible. */
enum { SERVE_TINT_RANK = 0, SERVE_TINT_GROUP = 1, SERVE_TINT_MEMBER = 2 };
void serve_tint(serve_image *image, int by);

/* Colour k of the tint's palette (it repeats after SERVE_TINT_COLOURS). */
#define SERVE_TINT_COLOURS 8
void serve_tint_colour(int k, unsigned char rgb[3]);

#endif
