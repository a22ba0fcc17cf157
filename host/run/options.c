/* The command line: one table of flags (option_table) drives both parsing and
 * --help, so the two cannot disagree. Each entry names its parser and the
 * field and bounds it fills; the checks after parsing refuse combinations
 * that would otherwise be ignored silently. */
#include "run/options.h"

#include "base/textfile.h"

#include <arpa/inet.h>
#include <ctype.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>

#include "input/advice.h"
#include "plan/filter.h"
#include "render/gradient.h"
#include "input/tf.h"

/* An --args file is a few lines of flags; anything larger is the wrong file. */
#define OPTIONS_ARGS_MAX_BYTES 65536
#define OPTIONS_HELP_COLUMN 28
/* --serve without a PORT. */
#define OPTIONS_SERVE_PORT 8642
/* --serve-max-samples: a served frame's bound on samples over all ranks
 * (width x height x diagonal / step, host/front/serve.h): at most about 40 s at
 * the 1e8 samples/s of 2 ranks of PoCL on 2 cores (docs/browser.md, Exploring in the
 * browser), well inside the default --stage-timeout. */
#define OPTIONS_SERVE_MAX_SAMPLES 4e9

void options_defaults(ivr_options *opt) {
    memset(opt, 0, sizeof *opt);
    opt->output = "ivr.png";
    opt->width = 512;
    opt->height = 512;
    opt->camera.zoom = 1.0;
    opt->camera.fov_deg = 30.0;
    opt->shade = 1;
    opt->ambient = 0.1;
    opt->diffuse = 0.7;
    opt->specular = 0.2;
    opt->specular_power = 10.0;
    opt->ert = 0.99;
    opt->step = 0.5;
    opt->skip_empty = 1;
    opt->volume_interleave = 1;
    opt->filter = FILTER_OPACITY;
    opt->use_bbox = 1;
    opt->frames = 1;
    opt->prefetch = 1;
    opt->fps = 25;
    opt->stage_timeout = 300;
    opt->serve_port = OPTIONS_SERVE_PORT;
    opt->serve_bind = "127.0.0.1";
    opt->serve_max_samples = OPTIONS_SERVE_MAX_SAMPLES;
}

/* ---- memory the strings of the options may point into ---- */

typedef struct options_block {
    struct options_block *next;
    char bytes[];
} options_block;

static void *options_keep(ivr_options *o, size_t size, ivr_err *err) {
    options_block *b = malloc(sizeof *b + size);
    if (!b) {
        ivr_fail(err, "out of memory for the options");
        return NULL;
    }
    b->next = o->owned;
    o->owned = b;
    return b->bytes;
}

void options_free(ivr_options *opt) {
    for (options_block *b = opt->owned, *next; b; b = next) {
        next = b->next;
        free(b);
    }
    opt->owned = NULL;
}

/* ---- value parsers (the messages are part of the interface: tests) ---- */

static int parse_double(const char *flag, const char *text, double *out, ivr_err *err) {
    char *end;
    errno = 0;
    double v = strtod(text, &end);
    if (end == text || *end || errno || !isfinite(v))
        return ivr_fail(err, "%s: '%s' is not a number", flag, text);
    *out = v;
    return 0;
}

static int parse_int(const char *flag, const char *text, int *out, ivr_err *err) {
    char *end;
    errno = 0;
    long v = strtol(text, &end, 10);
    if (end == text || *end || errno || v < -1000000000L || v > 1000000000L)
        return ivr_fail(err, "%s: '%s' is not an integer", flag, text);
    *out = (int)v;
    return 0;
}

/* "X,Y,Z" (count numbers separated by commas). */
static int parse_list(const char *flag, const char *text, double *out, int count, ivr_err *err) {
    char buf[256];
    if (snprintf(buf, sizeof buf, "%s", text) >= (int)sizeof buf)
        return ivr_fail(err, "%s: '%.32s...' is too long for %d numbers", flag, text, count);
    char *p = buf;
    for (int i = 0; i < count; i++) {
        char *comma = strchr(p, ',');
        if ((comma == NULL) != (i == count - 1))
            return ivr_fail(err, "%s: '%s' is not %d comma-separated numbers", flag, text, count);
        if (comma)
            *comma = 0;
        if (parse_double(flag, p, &out[i], err))
            return ivr_fail(err, "%s: '%s' is not %d comma-separated numbers", flag, text, count);
        p = comma ? comma + 1 : p;
    }
    return 0;
}

static int check_range(const char *flag, double v, double lo, double hi, int lo_open,
                       ivr_err *err) {
    if (v < lo || v > hi || (lo_open && v == lo))
        return ivr_fail(err, "%s: %g is outside %s%g, %g]", flag, v, lo_open ? "(" : "[", lo, hi);
    return 0;
}

/* ---- the table ---- */

typedef struct option_spec option_spec;

/* What a parser may need besides the value: the options, the table entries
 * seen so far (for the checks after parsing) and the --args file the value
 * came from (NULL: argv). */
typedef struct {
    ivr_options *opt;
    unsigned char *seen;
    const char *args_file;
    int library; /* options_parse_library: no volume needed, no program flags */
} parse_ctx;

/* Parses `value` of the flag spelt `flag` (as the user typed it). */
typedef int (*option_parser)(const option_spec *s, const char *flag, const char *value,
                             parse_ctx *ctx, ivr_err *err);

struct option_spec {
    options_flag flag;
    option_parser parse;
    size_t field;         /* offsetof(ivr_options, ...) of the value */
    double lo, hi;        /* bounds of a number (lo < hi), or none (lo == hi) */
    int lo_open;          /* lo itself is outside */
    int count;            /* numbers of a list */
    const char *words[3]; /* a switch's two or three words ... */
    int values[3];        /* ... and the values they set; a plain flag sets values[0] */
    size_t mark;          /* an int field set to mark_value once parsed; 0: none */
    int mark_value;
    int show_default; /* --help appends the default of the number (list) */
    int input_path;   /* a file path that an --args file's folder resolves */
    /* The value may be left out (the parser then gets NULL); a next word is
     * taken as the value only when it is a number, so `--serve VOLUME` does
     * not take the volume for a port. */
    int optional_value;
    void (*help_tail)(FILE *out);
};

/* Offset 0 is the volume, a string, so 0 is free to mean "no mark". */
_Static_assert(offsetof(ivr_options, volume) == 0, "mark 0 means none");

#define FIELD(o, s, type) ((type *)((char *)(o) + (s)->field))

static int mark_parsed(const option_spec *s, ivr_options *o) {
    if (s->mark)
        *(int *)((char *)o + s->mark) = s->mark_value;
    return 0;
}

static int opt_plain(const option_spec *s, const char *flag, const char *value, parse_ctx *ctx,
                     ivr_err *err) {
    (void)flag, (void)value, (void)err;
    *FIELD(ctx->opt, s, int) = s->values[0];
    return 0;
}

static int opt_string(const option_spec *s, const char *flag, const char *value, parse_ctx *ctx,
                      ivr_err *err) {
    (void)flag, (void)err;
    *FIELD(ctx->opt, s, const char *) = value;
    return 0;
}

static int opt_double(const option_spec *s, const char *flag, const char *value, parse_ctx *ctx,
                      ivr_err *err) {
    double *v = FIELD(ctx->opt, s, double);
    if (parse_double(flag, value, v, err) ||
        (s->lo < s->hi && check_range(flag, *v, s->lo, s->hi, s->lo_open, err)))
        return -1;
    return mark_parsed(s, ctx->opt);
}

static int opt_int(const option_spec *s, const char *flag, const char *value, parse_ctx *ctx,
                   ivr_err *err) {
    int *v = FIELD(ctx->opt, s, int);
    if (parse_int(flag, value, v, err) || check_range(flag, *v, s->lo, s->hi, s->lo_open, err))
        return -1;
    return mark_parsed(s, ctx->opt);
}

static int opt_list(const option_spec *s, const char *flag, const char *value, parse_ctx *ctx,
                    ivr_err *err) {
    double *v = FIELD(ctx->opt, s, double);
    if (parse_list(flag, value, v, s->count, err))
        return -1;
    for (int i = 0; i < s->count && s->lo < s->hi; i++)
        if (check_range(flag, v[i], s->lo, s->hi, s->lo_open, err))
            return -1;
    return mark_parsed(s, ctx->opt);
}

static int opt_switch(const option_spec *s, const char *flag, const char *value, parse_ctx *ctx,
                      ivr_err *err) {
    for (int i = 0; i < 3 && s->words[i]; i++)
        if (strcmp(value, s->words[i]) == 0) {
            *FIELD(ctx->opt, s, int) = s->values[i];
            return 0;
        }
    if (s->words[2])
        return ivr_fail(err, "%s: '%s' is none of %s, %s and %s", flag, value, s->words[0],
                        s->words[1], s->words[2]);
    return ivr_fail(err, "%s: '%s' is neither %s nor %s", flag, value, s->words[0], s->words[1]);
}

/* --filter: the names of filter.h. */
static int opt_filter(const option_spec *s, const char *flag, const char *value, parse_ctx *ctx,
                      ivr_err *err) {
    static const int kinds[] = {FILTER_OPACITY, FILTER_LSQ, FILTER_TENT, FILTER_NONE};
    for (int k = 0; k < 4; k++)
        if (strcmp(value, filter_name(kinds[k])) == 0) {
            *FIELD(ctx->opt, s, int) = kinds[k];
            return 0;
        }
    return ivr_fail(err, "%s: '%s' is not opacity, lsq, tent or none", flag, value);
}

/* --composite: the names in composite_strategy order (composite.h). */
static int opt_composite(const option_spec *s, const char *flag, const char *value, parse_ctx *ctx,
                         ivr_err *err) {
    static const char *const names[] = {"auto", "bswap", "radix-k", "direct-send"};
    for (int k = 0; k < 4; k++)
        if (strcmp(value, names[k]) == 0) {
            *FIELD(ctx->opt, s, int) = k;
            return 0;
        }
    return ivr_fail(err, "%s: '%s' is not auto, bswap, radix-k or direct-send", flag, value);
}

static int opt_size(const option_spec *s, const char *flag, const char *text, parse_ctx *ctx,
                    ivr_err *err) {
    (void)s, (void)flag;
    char *end;
    long a = strtol(text, &end, 10);
    if (end == text || (*end != 'x' && *end != 'X'))
        return ivr_fail(err, "--size: '%s' is not WIDTHxHEIGHT", text);
    const char *p = end + 1;
    long b = strtol(p, &end, 10);
    if (end == p || *end)
        return ivr_fail(err, "--size: '%s' is not WIDTHxHEIGHT", text);
    if (a < 1 || b < 1 || a > 32768 || b > 32768)
        return ivr_fail(err, "--size: %s is outside 1x1 .. 32768x32768", text);
    ctx->opt->width = (int)a;
    ctx->opt->height = (int)b;
    return 0;
}

static int opt_view(const option_spec *s, const char *flag, const char *value, parse_ctx *ctx,
                    ivr_err *err) {
    (void)s;
    camera_request *c = &ctx->opt->camera;
    double ae[2];
    c->view_name[0] = '\0';
    if (isalpha((unsigned char)value[0])) {
        if (camera_named_view(value, &ae[0], &ae[1]) != 0)
            return ivr_fail(err, "%s: '%s' is not AZ,EL nor a view name (%s)", flag, value,
                            camera_view_names());
        snprintf(c->view_name, sizeof c->view_name, "%s", value);
    } else if (parse_list(flag, value, ae, 2, err)) {
        return -1;
    }
    c->azimuth = ae[0], c->elevation = ae[1], c->has_view = 1;
    return 0;
}

static int opt_range(const option_spec *s, const char *flag, const char *value, parse_ctx *ctx,
                     ivr_err *err) {
    (void)s, (void)flag;
    return range_parse(value, &ctx->opt->range, err);
}

static int opt_fill(const option_spec *s, const char *flag, const char *value, parse_ctx *ctx,
                    ivr_err *err) {
    (void)s, (void)flag;
    return range_parse_fill(value, &ctx->opt->range, err);
}

/* BYTES with an optional K, M, G or T suffix (powers of 1024). */
static int opt_bytes(const option_spec *s, const char *flag, const char *text, parse_ctx *ctx,
                     ivr_err *err) {
    char *end;
    errno = 0;
    double v = strtod(text, &end);
    const char *units = "KMGT";
    const char *u = *end ? strchr(units, *end) : NULL;
    if (end == text || errno || !isfinite(v) || v <= 0 || (*end && (!u || end[1])))
        return ivr_fail(err, "%s: '%s' is not a positive size (e.g. 512M, 4G)", flag, text);
    for (const char *k = units; u && k <= u; k++)
        v *= 1024;
    *FIELD(ctx->opt, s, double) = v;
    return 0;
}

static int opt_args(const option_spec *s, const char *flag, const char *value, parse_ctx *ctx,
                    ivr_err *err);

/* --steps FIRST:LAST[:STRIDE]; the pattern it expands is checked with the
 * volume (host/front/series.c). */
static int opt_steps(const option_spec *s, const char *flag, const char *value, parse_ctx *ctx,
                     ivr_err *err) {
    (void)s;
    ctx->opt->steps_text = value;
    return step_range_parse(flag, value, &ctx->opt->steps, err);
}

/* --serve [PORT]: PORT 0 lets the system pick a free port. */
static int opt_serve(const option_spec *s, const char *flag, const char *value, parse_ctx *ctx,
                     ivr_err *err) {
    (void)s;
    ctx->opt->serve = 1;
    if (!value)
        return 0;
    int port;
    if (parse_int(flag, value, &port, err) || check_range(flag, port, 0, 65535, 0, err))
        return -1;
    ctx->opt->serve_port = port;
    return 0;
}

static int opt_serve_bind(const option_spec *s, const char *flag, const char *value, parse_ctx *ctx,
                          ivr_err *err) {
    (void)s;
    struct in_addr addr;
    if (inet_pton(AF_INET, value, &addr) != 1)
        return ivr_fail(err, "%s: '%s' is not an IPv4 address (e.g. 127.0.0.1)", flag, value);
    ctx->opt->serve_bind = value;
    return 0;
}

/* "presets: auto, grey, ..." under the flag's text, wrapped at 80 columns. */
static void help_presets(FILE *out) {
    int used = fprintf(out, "%*spresets:", OPTIONS_HELP_COLUMN, "");
    for (const char *const *p = tf_preset_names(); *p; p++) {
        int width = (int)strlen(*p) + (p[1] ? 2 : 1);
        if (used + width > 80)
            used = fprintf(out, "\n%*s", OPTIONS_HELP_COLUMN + 8, "") - 1;
        used += fprintf(out, " %s%s", *p, p[1] ? "," : "");
    }
    fputc('\n', out);
}

#define OFF(member) offsetof(ivr_options, member)
#define PLAIN(member, value) .parse = opt_plain, .field = OFF(member), .values = {value}

static const option_spec option_table[] = {
    {{"--output", "-o", "FILE.png",
      "image to write (default ivr.png; NAME without an\n"
      "extension writes NAME.png; PNG, or a movie .mp4 or\n"
      ".webm through ffmpeg)"},
     .parse = opt_string,
     .field = OFF(output)},
    {{"--size", NULL, "WxH", "image size, 1..32768 each side (default 512x512)"},
     .parse = opt_size},
    {{"--tf", NULL, "FILE|PRESET",
      "transfer function: text file, ParaView .json or a\n"
      "preset (default auto: from the value histogram)"},
     .parse = opt_string,
     .field = OFF(tf),
     .input_path = 1,
     .help_tail = help_presets},
    {{"--range", NULL, "auto|full|LO,HI",
      "values the presets stretch over (auto: the\n"
      "0.5..99.5 percentiles; 8-bit data 0..255)"},
     .parse = opt_range},
    {{"--fill", NULL, "VALUE",
      "voxels equal to VALUE are missing, as NaN always\n"
      "is: transparent, outside the range and filters"},
     .parse = opt_fill},
    {{"--spacing", NULL, "X,Y,Z",
      "voxel spacing in world units, over the volume's\n"
      "header (for data without geometry)"},
     .parse = opt_list,
     .field = OFF(request.spacing),
     .count = 3,
     .lo = 0,
     .hi = 1e30,
     .lo_open = 1,
     .mark = OFF(request.has_spacing),
     .mark_value = 1},
    {{"--origin", NULL, "X,Y,Z", "world position of voxel (0,0,0), over the header"},
     .parse = opt_list,
     .field = OFF(request.origin),
     .count = 3,
     .mark = OFF(request.has_origin),
     .mark_value = 1},
    {{"--volume", NULL, "K",
      "a 4-D HDF5 dataset: render volume K of its first\n"
      "(slowest) axis, 0-based"},
     .parse = opt_int,
     .field = OFF(request.volume),
     .lo = 0,
     .hi = 1e9,
     .mark = OFF(request.has_volume),
     .mark_value = 1},
    {{"--read", NULL, "auto|collective|independent",
      "how the ranks read the file: collective MPI-IO\n"
      "(for many nodes on a parallel file system), or\n"
      "each its own view; auto (default): independent on\n"
      "one node, collective across nodes"},
     .parse = opt_switch,
     .field = OFF(request.read_mode),
     .words = {"auto", "collective", "independent"},
     .values = {0, 1, 2}}, /* ivr_read_mode of volume.h */
    {{"--view", NULL, "AZ,EL|NAME",
      "orbit the default camera (degrees), or for RAS/LPS\n"
      "volumes anterior, posterior, left, right, superior\n"
      "or inferior (radiological); not with --eye"},
     .parse = opt_view},
    {{"--eye", NULL, "X,Y,Z", "explicit eye position (world units)"},
     .parse = opt_list,
     .field = OFF(camera.eye),
     .count = 3,
     .mark = OFF(camera.has_eye),
     .mark_value = 1},
    {{"--center", NULL, "X,Y,Z", "point looked at (default the volume centre)"},
     .parse = opt_list,
     .field = OFF(camera.center),
     .count = 3,
     .mark = OFF(camera.has_center),
     .mark_value = 1},
    {{"--up", NULL, "X,Y,Z", "up vector, not along the view (default +y)"},
     .parse = opt_list,
     .field = OFF(camera.up),
     .count = 3,
     .mark = OFF(camera.has_up),
     .mark_value = 1},
    {{"--ortho-scale", NULL, "H", "orthographic, half view height in world units"},
     .parse = opt_double,
     .field = OFF(camera.ortho_scale),
     .lo = 0,
     .hi = 1e30,
     .lo_open = 1,
     .mark = OFF(camera.perspective),
     .mark_value = 0},
    {{"--fov", NULL, "DEG", "perspective, vertical field of view in degrees"},
     .parse = opt_double,
     .field = OFF(camera.fov_deg),
     .lo = 0,
     .hi = 179,
     .lo_open = 1,
     .mark = OFF(camera.perspective),
     .mark_value = 1},
    /* Bounded below too: ortho-scale / zoom must stay finite. */
    {{"--zoom", NULL, "F", "magnify by F"},
     .parse = opt_double,
     .field = OFF(camera.zoom),
     .lo = 1e-6,
     .hi = 1e6,
     .show_default = 1},
    {{"--renderer", NULL, "raycast|slices", "ray casting (default) or object-aligned slices"},
     .parse = opt_switch,
     .field = OFF(renderer),
     .words = {"raycast", "slices"},
     .values = {0, 1}}, /* RENDER_RAYCAST, RENDER_SLICES of render.h */
    {{"--classification", NULL, "post|preintegrated",
      "classify each sample (default), or each segment\n"
      "between samples from a pre-integration table"},
     .parse = opt_switch,
     .field = OFF(classification),
     .words = {"post", "preintegrated"},
     .values = {0, 1}}, /* RENDER_POST, RENDER_PREINTEGRATED of render.h */
    {{"--shade", NULL, NULL, "gradient Blinn-Phong shading (the default)"}, PLAIN(shade, 1)},
    {{"--no-shade", NULL, NULL, "no shading"}, PLAIN(shade, 0)},
    {{"--gradients", NULL, "sampled|packed",
      "shading gradients: differenced samples (default),\n"
      "or a packed buffer of 4 bytes per 8-bit voxel"},
     .parse = opt_switch,
     .field = OFF(gradients),
     .words = {"sampled", "packed"},
     .values = {GRADIENT_SAMPLED, GRADIENT_PACKED}},
    {{"--ambient", NULL, "A", "ambient coefficient"},
     .parse = opt_double,
     .field = OFF(ambient),
     .lo = 0,
     .hi = 10,
     .show_default = 1},
    {{"--diffuse", NULL, "D", "diffuse coefficient"},
     .parse = opt_double,
     .field = OFF(diffuse),
     .lo = 0,
     .hi = 10,
     .show_default = 1},
    {{"--specular", NULL, "S", "specular coefficient"},
     .parse = opt_double,
     .field = OFF(specular),
     .lo = 0,
     .hi = 10,
     .show_default = 1},
    {{"--specular-power", NULL, "P", "specular exponent"},
     .parse = opt_double,
     .field = OFF(specular_power),
     .lo = 0,
     .hi = 1000,
     .show_default = 1},
    {{"--step", NULL, "S", "sample step in smallest voxel spacings"},
     .parse = opt_double,
     .field = OFF(step),
     .lo = 0,
     .hi = 1000,
     .lo_open = 1,
     .show_default = 1},
    {{"--opacity-unit", NULL, "U",
      "distance at which TF opacity holds (world units;\n"
      "default the smallest spacing)"},
     .parse = opt_double,
     .field = OFF(opacity_unit),
     .lo = 0,
     .hi = 1e30,
     .lo_open = 1},
    {{"--ert", NULL, "T", "early termination opacity, 1 = off"},
     .parse = opt_double,
     .field = OFF(ert),
     .lo = 0,
     .hi = 1,
     .lo_open = 1,
     .show_default = 1},
    {{"--no-skip", NULL, NULL, "turn empty-space skipping off"}, PLAIN(skip_empty, 0)},
    {{"--bg", NULL, "R,G,B", "background colour in [0,1]"},
     .parse = opt_list,
     .field = OFF(bg),
     .count = 3,
     .lo = 0,
     .hi = 1,
     .show_default = 1},
    {{"--interleave", "-i", "I", "interleaving factor, 2^I ranks per group"},
     .parse = opt_int,
     .field = OFF(interleave),
     .lo = 0,
     .hi = 30,
     .show_default = 1},
    {{"--volume-interleave", NULL, "on|off", "interleave the volume inside groups (on)"},
     .parse = opt_switch,
     .field = OFF(volume_interleave),
     .words = {"on", "off"},
     .values = {1, 0}},
    {{"--filter", NULL, "opacity|lsq|tent|none",
      "member-lattice filter before subsampling (opacity)"},
     .parse = opt_filter,
     .field = OFF(filter)},
    {{"--composite", NULL, "auto|bswap|radix-k|direct-send",
      "compositing strategy (auto; bswap needs a power-\n"
      "of-two number of groups)"},
     .parse = opt_composite,
     .field = OFF(composite)},
    {{"--no-bbox", NULL, NULL, "send whole pieces (halves in binary swap)"}, PLAIN(use_bbox, 0)},
    {{"--frames", NULL, "F",
      "render F frames, data loaded once (default 1; a\n"
      "series: a multiple of its steps, default one a\n"
      "step)"},
     .parse = opt_int,
     .field = OFF(frames),
     .lo = 1,
     .hi = 100000,
     .mark = OFF(frames_set),
     .mark_value = 1},
    {{"--orbit", NULL, "DEG",
      "orbit DEG degrees in all over the frames (needs\n"
      "--frames 2 or more)"},
     .parse = opt_double,
     .field = OFF(orbit)},
    {{"--first-frame", NULL, "K",
      "start at frame K (0-based) of --frames or a\n"
      "series, as a stopped run's message says: the\n"
      "frames before it are not rendered again"},
     .parse = opt_int,
     .field = OFF(first_frame),
     .lo = 0,
     .hi = 99999},
    {{"--steps", NULL, "FIRST:LAST[:STRIDE]",
      "a time series: VOLUME is a pattern such as\n"
      "run_%04d.nrrd, rendered for these steps (a VOLUME\n"
      "ending .txt lists volumes: these lines of it)"},
     .parse = opt_steps},
    {{"--prefetch", NULL, "on|off",
      "load a series' next step while this one renders\n"
      "(on; off: one step in memory at a time)"},
     .parse = opt_switch,
     .field = OFF(prefetch),
     .words = {"on", "off"},
     .values = {1, 0}},
    {{"--fps", NULL, "F", "frame rate of an -o .mp4 or .webm movie"},
     .parse = opt_double,
     .field = OFF(fps),
     .lo = 0,
     .hi = 1000,
     .lo_open = 1,
     .show_default = 1},
    {{"--serve", NULL, "[PORT]",
      "explore in the browser: serve a page on PORT\n"
      "(default 8642; 0 picks a free one) instead of\n"
      "writing images; prints the URL with its token"},
     .parse = opt_serve,
     .optional_value = 1},
    {{"--serve-bind", NULL, "ADDR", "address --serve listens on (default 127.0.0.1)"},
     .parse = opt_serve_bind},
    {{"--serve-max-samples", NULL, "N",
      "refuse a served frame whose rays could take\n"
      "more than N samples (width x height x\n"
      "diagonal/step, over all ranks)"},
     .parse = opt_double,
     .field = OFF(serve_max_samples),
     .lo = 1,
     .hi = 1e18,
     .show_default = 1},
    {{"--serve-token-file", NULL, "FILE",
      "the access token (16 to 128 of A-Z a-z 0-9 . _ ~ -)\n"
      "from FILE, which only its owner may read; else\n"
      "$IVR_SERVE_TOKEN, else a random one"},
     .parse = opt_string,
     .field = OFF(serve_token_file)},
    {{"--device", NULL, "cpu|gpu|INDEX", "OpenCL device (default the first)"},
     .parse = opt_string,
     .field = OFF(device)},
    {{"--list-devices", NULL, NULL, "list the OpenCL devices"}, PLAIN(list_devices, 1)},
    {{"--mem-limit", NULL, "BYTES",
      "refuse a run whose memory per rank (the model)\n"
      "would exceed BYTES (K/M/G/T)"},
     .parse = opt_bytes,
     .field = OFF(mem_limit)},
    {{"--stage-timeout", NULL, "SECONDS",
      "abort when a stage runs longer (a peer or the\n"
      "network stopped answering); 0 = never. Unset, a\n"
      "stage run 3 times gets max(30, 20 x its slowest)\n"
      "next"},
     .parse = opt_double,
     .field = OFF(stage_timeout),
     .lo = 0,
     .hi = 1e7,
     .show_default = 1,
     .mark = OFF(stage_timeout_set),
     .mark_value = 1},
    {{"--stats", NULL, "FILE.json", "write per-stage statistics"},
     .parse = opt_string,
     .field = OFF(stats)},
    {{"--verbose", "-v", NULL, "print the statistics and the kernel build log"}, PLAIN(verbose, 1)},
    {{"--args", NULL, "FILE",
      "more flags from FILE, e.g. datasets/NAME.args\n"
      "(split at white space, '#' lines skipped; relative\n"
      "--tf paths are taken from FILE's folder)"},
     .parse = opt_args},
    {{"--help", "-h", NULL, "print this help"}, PLAIN(help, 1)},
    {{"--version", NULL, NULL, "print the version"}, PLAIN(version, 1)},
};
#define OPTION_COUNT ((int)(sizeof option_table / sizeof option_table[0]))

const options_flag *options_flag_at(int i) {
    return i >= 0 && i < OPTION_COUNT ? &option_table[i].flag : NULL;
}

/* The entry named by its long name or alias (exactly), or NULL. */
static const option_spec *option_find(const char *name, size_t len) {
    for (int i = 0; i < OPTION_COUNT; i++) {
        const options_flag *f = &option_table[i].flag;
        if ((strlen(f->name) == len && !strncmp(f->name, name, len)) ||
            (f->alias && strlen(f->alias) == len && !strncmp(f->alias, name, len)))
            return &option_table[i];
    }
    return NULL;
}

static int option_index(const option_spec *s) {
    return (int)(s - option_table);
}

static int option_seen(const parse_ctx *ctx, const char *name) {
    const option_spec *s = option_find(name, strlen(name));
    return s && ctx->seen[option_index(s)];
}

/* ---- the words of argv or an --args file ---- */

/* A relative path in an --args file is meant relative to that file, so that
 * `ivr VOLUME --args datasets/NAME.args` works from any folder. Preset names
 * stay names (tf_load tries them first too). */
static const char *resolve_input(const option_spec *s, const char *value, parse_ctx *ctx,
                                 ivr_err *err) {
    if (!ctx->args_file || !s->input_path || value[0] == '/')
        return value;
    for (const char *const *p = tf_preset_names(); *p; p++)
        if (!strcmp(*p, value))
            return value;
    const char *slash = strrchr(ctx->args_file, '/');
    if (!slash)
        return value;
    int dir = (int)(slash - ctx->args_file) + 1;
    size_t size = (size_t)dir + strlen(value) + 1;
    char *path = options_keep(ctx->opt, size, err);
    if (path)
        snprintf(path, size, "%.*s%s", dir, ctx->args_file, value);
    return path;
}

static int is_number_word(const char *word) {
    if (!*word)
        return 0;
    for (const char *p = word; *p; p++)
        if (!isdigit((unsigned char)*p))
            return 0;
    return 1;
}

/* A word that names a flag (`--size`, `--size=…`, `-o`), so that a flag
 * whose value was left out says so instead of parsing the next flag as its
 * value; negative numbers (`-30,10`) are values. */
static int next_is_option(const char *word) {
    if (word[0] != '-' || !word[1] || isdigit((unsigned char)word[1]) || word[1] == '.')
        return 0;
    const char *equals = strchr(word, '=');
    return option_find(word, equals ? (size_t)(equals - word) : strlen(word)) != NULL;
}

/* One flag at words[*i]: `--name=value`, `--name value` or a plain flag. */
static int parse_flag(int n, char **words, int *i, parse_ctx *ctx, ivr_err *err) {
    const char *word = words[*i];
    const char *equals = strncmp(word, "--", 2) == 0 ? strchr(word, '=') : NULL;
    size_t len = equals ? (size_t)(equals - word) : strlen(word);
    char flag[64];
    const option_spec *s = len < sizeof flag ? option_find(word, len) : NULL;
    if (!s)
        return ivr_fail(err, "unknown option '%.*s' (see --help)", (int)len, word);
    snprintf(flag, sizeof flag, "%.*s", (int)len, word);
    const char *value = NULL;
    if (!s->flag.metavar) {
        if (equals)
            return ivr_fail(err, "%s takes no value", flag);
    } else if (equals && equals[1]) {
        value = equals + 1;
    } else if (s->optional_value && !equals && (*i + 1 >= n || !is_number_word(words[*i + 1]))) {
        value = NULL;
    } else if (equals || *i + 1 >= n || next_is_option(words[*i + 1])) {
        return ivr_fail(err, "%s needs a value", flag);
    } else {
        value = words[++*i];
    }
    if (value && !(value = resolve_input(s, value, ctx, err)))
        return -1;
    ctx->seen[option_index(s)] = 1;
    return s->parse(s, flag, value, ctx, err);
}

static int parse_words(int n, char **words, parse_ctx *ctx, ivr_err *err) {
    for (int i = 0; i < n; i++) {
        const char *a = words[i];
        if (a[0] == '-' && a[1]) {
            if (parse_flag(n, words, &i, ctx, err))
                return -1;
        } else if (ctx->args_file) {
            return ivr_fail(err, "'%s' is not a flag (give the volume on the command line)", a);
        } else if (ctx->opt->volume) {
            return ivr_fail(err, "unexpected argument '%s' (one volume only)", a);
        } else {
            ctx->opt->volume = a;
        }
    }
    return 0;
}

/* Reads a whole regular file (no FIFO or device that could block) into
 * memory the options own. */
static char *read_args_file(const char *path, ivr_options *o, ivr_err *err) {
    char *read = NULL;
    size_t length = 0;
    int error_number;
    textfile_status st = textfile_read(path, OPTIONS_ARGS_MAX_BYTES, &read, &length, &error_number);
    if (st == TEXTFILE_OPEN)
        ivr_fail(err, "cannot open '%s': %s", path, strerror(error_number));
    else if (st == TEXTFILE_NOT_REGULAR)
        ivr_fail(err, "'%s' is not a regular file", path);
    else if (st == TEXTFILE_TOO_LARGE)
        ivr_fail(err, "'%s' is larger than %d bytes: not a list of flags", path,
                 OPTIONS_ARGS_MAX_BYTES);
    else if (st == TEXTFILE_BINARY)
        ivr_fail(err, "'%s' holds binary data: not a list of flags", path);
    else if (st != TEXTFILE_OK)
        ivr_fail(err, "cannot read '%s': %s", path,
                 st == TEXTFILE_READ && error_number ? strerror(error_number) : "out of memory");
    char *text = st == TEXTFILE_OK ? options_keep(o, length + 1, err) : NULL;
    if (text)
        memcpy(text, read, length + 1);
    free(read);
    return text;
}

/* Splits text in place at white space, leaving out lines that start with
 * '#'; words needs room for strlen(text) / 2 + 1 of them. */
static int split_words(char *text, char **words) {
    int n = 0;
    for (char *p = text; *p;) {
        p += strspn(p, " \t\r\n");
        if (*p == '#') {
            p += strcspn(p, "\n");
            continue;
        }
        if (!*p)
            break;
        words[n++] = p;
        p += strcspn(p, " \t\r\n");
        if (*p)
            *p++ = '\0';
    }
    return n;
}

static int opt_args(const option_spec *s, const char *flag, const char *path, parse_ctx *ctx,
                    ivr_err *err) {
    (void)s;
    if (ctx->args_file)
        return ivr_fail(err, "%s inside an --args file is not supported", flag);
    char *text = read_args_file(path, ctx->opt, err);
    if (!text)
        return -1;
    char **words = options_keep(ctx->opt, sizeof *words * (strlen(text) / 2 + 1), err);
    if (!words)
        return -1;
    int n = split_words(text, words);
    parse_ctx inner = {ctx->opt, ctx->seen, path, ctx->library};
    if (parse_words(n, words, &inner, err) == 0)
        return 0;
    char msg[IVR_ERR_LEN];
    snprintf(msg, sizeof msg, "%s", err->msg);
    return ivr_fail(err, "%s: %s", path, msg);
}

/* ---- checks after parsing ---- */

/* The extension of path's file name: from the last '.' after the last '/'
 * (as ivr_frame_path names frames), or NULL when there is none. */
static const char *file_extension(const char *path) {
    const char *dot = strrchr(path, '.'), *slash = strrchr(path, '/');
    return dot && (!slash || dot > slash) ? dot : NULL;
}

static int has_suffix(const char *s, const char *suffix) {
    size_t ls = strlen(s), lx = strlen(suffix);
    return ls >= lx && strcasecmp(s + ls - lx, suffix) == 0;
}

int options_is_movie(const char *output) {
    return has_suffix(output, ".mp4") || has_suffix(output, ".webm");
}

int options_is_list(const char *volume) {
    return has_suffix(volume, ".txt");
}

/* ivr writes PNG images, or movies through ffmpeg (.mp4, .webm): another
 * extension would put PNG bytes under a name that says otherwise, so it is
 * refused; no extension gets ".png", which is what the frames of --frames
 * were already named. */
static int check_output(ivr_options *o, ivr_err *err) {
    const char *name = o->output, *ext = file_extension(name);
    const char *slash = strrchr(name, '/'), *base = slash ? slash + 1 : name;
    if (!*base || !strcmp(base, ".") || !strcmp(base, ".."))
        return ivr_fail(err, "-o '%s' names a folder, not an image file", name);
    if (ext && strcasecmp(ext, ".png") != 0 && !options_is_movie(name))
        return ivr_fail(err,
                        "-o %s: ivr writes PNG images only; name it %.*s.png (or a movie: "
                        "%.*s.mp4, %.*s.webm)",
                        name, (int)(ext - name), name, (int)(ext - name), name, (int)(ext - name),
                        name);
    if (ext)
        return 0;
    size_t size = strlen(name) + sizeof ".png";
    char *png = options_keep(o, size, err);
    if (!png)
        return -1;
    snprintf(png, size, "%s.png", name);
    o->output = png;
    return 0;
}

/* Volume formats that ivr-convert reads, and those it does not. */
static const char *const convertible[] = {".nii", ".nii.gz", ".hdr", ".img", ".img.gz", ".mha",
                                          ".mhd", ".vtk",    ".vti", ".mrc", ".map",    ".ccp4",
                                          ".dx",  ".cube",   ".cub", ".tif", ".tiff",   NULL};
static const char *const foreign[] = {".vtr", NULL};

/* A volume ivr cannot read gets the conversion that makes it readable, as a
 * command that works when pasted (advice.h): IN -> IN-without-extension.nrrd
 * (or the first free IN-K.nrrd), with the options a NIfTI header needs. */
static int check_volume(const char *volume, ivr_err *err) {
    const char *ext = NULL;
    for (int i = 0; convertible[i]; i++)
        if (has_suffix(volume, convertible[i]) && (!ext || strlen(convertible[i]) > strlen(ext)))
            ext = convertible[i];
    int raw = has_suffix(volume, ".raw");
    if (ext || raw) {
        char in[1024], out[1024], stem[1024], nrrd[1100], extra[64] = "";
        size_t cut = strlen(volume) - strlen(ext ? ext : ".raw");
        snprintf(stem, sizeof stem, "%.*s", (int)cut, volume);
        advice_free_output(stem, nrrd, sizeof nrrd);
        const char *from = ivr_shell_word(volume, in, sizeof in),
                   *to = ivr_shell_word(nrrd, out, sizeof out);
        if (raw)
            return ivr_fail(
                err,
                "%s: ivr reads NRRD and HDF5 only, and raw data has no header; convert with "
                "`ivr-convert %s %s --dims X,Y,Z --type T` giving its sizes and voxel "
                "type (see ivr-convert --help)",
                volume, from, to);
        if (!strcmp(ext, ".nii") || !strcmp(ext, ".nii.gz") || !strcmp(ext, ".hdr"))
            advice_nifti_options(volume, extra, sizeof extra);
        return ivr_fail(err,
                        "%s: ivr reads NRRD and HDF5 only; convert it with `ivr-convert %s %s%s`",
                        volume, from, to, extra);
    }
    if (has_suffix(volume, ".dcm")) {
        char folder[1024], word[1100], nrrd[64], out[96];
        advice_folder_of(volume, folder, sizeof folder);
        advice_free_output("volume", nrrd, sizeof nrrd);
        return ivr_fail(err,
                        "%s: ivr reads NRRD and HDF5 only; convert the DICOM series to NIfTI with "
                        "`dcm2niix -z y -f volume -o . %s` (Debian package dcm2niix), then "
                        "`ivr-convert volume.nii.gz %s`",
                        volume, ivr_shell_word(folder, word, sizeof word),
                        ivr_shell_word(nrrd, out, sizeof out));
    }
    for (int i = 0; foreign[i]; i++)
        if (has_suffix(volume, foreign[i]))
            return ivr_fail(
                err,
                "%s: ivr reads NRRD and HDF5 only and ivr-convert does not read %s files; "
                "export the volume as NIfTI, MetaImage, VTK, MRC or raw data and "
                "convert that with ivr-convert",
                volume, foreign[i]);
    return 0;
}

/* Combinations in which one flag would be ignored without a word. camera.c
 * honours --center and --up with --view (the orbit turns about --center and
 * --up sets the roll), so only --eye excludes --view. */
static int check_combinations(const parse_ctx *ctx, ivr_err *err) {
    const ivr_options *o = ctx->opt;
    if (option_seen(ctx, "--eye") && option_seen(ctx, "--view"))
        return ivr_fail(err, "--eye and --view both place the eye: drop --view to look from "
                             "--eye, or drop --eye to orbit the default camera with --view");
    if (option_seen(ctx, "--fov") && option_seen(ctx, "--ortho-scale"))
        return ivr_fail(err, "--fov (perspective) and --ortho-scale (orthographic) exclude each "
                             "other: drop one");
    if (o->serve) {
        static const char *const batch_only[] = {"--output", "--frames", "--orbit", "--stats",
                                                 "--first-frame"};
        for (int i = 0; i < 5; i++)
            if (option_seen(ctx, batch_only[i]))
                return ivr_fail(err,
                                "%s is for writing images; --serve renders for the browser "
                                "instead: drop one of them",
                                batch_only[i]);
    } else {
        static const char *const serve_only[] = {"--serve-bind", "--serve-max-samples",
                                                 "--serve-token-file"};
        for (int i = 0; i < 3; i++)
            if (option_seen(ctx, serve_only[i]))
                return ivr_fail(err, "%s needs --serve", serve_only[i]);
    }
    /* Slices are never shaded (renderer 1: RENDER_SLICES of render.h);
     * --serve may turn shading on later. */
    int slices = o->renderer == 1;
    if (o->gradients == GRADIENT_PACKED && (slices || (!o->shade && !o->serve)))
        return ivr_fail(err, "--gradients packed is for shaded ray casting: drop it, or drop %s",
                        slices ? "--renderer slices" : "--no-shade");
    if (o->classification == 1 && slices)
        return ivr_fail(err, "--classification preintegrated is for the ray caster: the slice "
                             "renderer's segment length changes from pixel to pixel; drop one "
                             "of them");
    int series = o->steps_text || (o->volume && options_is_list(o->volume));
    if (option_seen(ctx, "--prefetch") && !series)
        return ivr_fail(err, "--prefetch is for a time series: add --steps FIRST:LAST to a "
                             "pattern such as run_%%04d.nrrd, or give a .txt list of volumes");
    if (option_seen(ctx, "--fps") && !options_is_movie(o->output))
        return ivr_fail(err, "--fps sets a movie's frame rate: it needs -o NAME.mp4 or "
                             "NAME.webm");
    if (option_seen(ctx, "--first-frame") && options_is_movie(o->output))
        return ivr_fail(err,
                        "--first-frame continues a run of PNG frames; a movie (-o %s) is "
                        "one file, made in one run",
                        o->output);
    if (o->first_frame >= o->frames && !series)
        return ivr_fail(err,
                        "--first-frame %d is past the last frame (--frames %d: frames 0 to %d)",
                        o->first_frame, o->frames, o->frames - 1);
    if (option_seen(ctx, "--orbit") && o->frames < 2 && !series)
        return ivr_fail(err,
                        "--orbit turns the camera over the frames: it needs --frames F with "
                        "F of 2 or more (--frames is %d)",
                        o->frames);
    return 0;
}

/* The library (docs/library.md) renders one frame per call, to the path
 * the call names: the flags of many frames and of the program's own output
 * are not for it. */
static int check_library(const parse_ctx *ctx, ivr_err *err) {
    static const char *const program_only[] = {
        "--output", "--frames",     "--orbit", "--first-frame", "--fps",          "--steps",
        "--serve",  "--serve-bind", "--stats", "--help",        "--list-devices", "--version"};
    for (size_t i = 0; i < sizeof program_only / sizeof *program_only; i++)
        if (option_seen(ctx, program_only[i]))
            return ivr_fail(err,
                            "%s is a flag of the ivr program; the library renders one frame per "
                            "ivr_render, to the path that call names (docs/library.md)",
                            program_only[i]);
    if (ctx->opt->volume && options_is_list(ctx->opt->volume))
        return ivr_fail(err, "%s: a series is for the ivr program; the library renders one volume",
                        ctx->opt->volume);
    return 0;
}

static int check_options(parse_ctx *ctx, ivr_err *err) {
    ivr_options *o = ctx->opt;
    if (ctx->library && check_library(ctx, err))
        return -1;
    if (ctx->library && !o->volume) /* the data come from the caller's blocks */
        return check_combinations(ctx, err);
    if (o->list_devices || o->help || o->version)
        return 0;
    if (!o->volume)
        return ivr_fail(err, "no volume given (usage: ivr VOLUME.nrrd [options], see --help)");
    return check_volume(o->volume, err) || check_output(o, err) || check_combinations(ctx, err) ? -1
                                                                                                : 0;
}

static int options_parse_in(int argc, char **argv, int library, ivr_options *opt, ivr_err *err) {
    options_defaults(opt);
    unsigned char seen[OPTION_COUNT] = {0};
    parse_ctx ctx = {opt, seen, NULL, library};
    if (parse_words(argc - 1, argv + 1, &ctx, err) == 0 && check_options(&ctx, err) == 0)
        return 0;
    options_free(opt);
    options_defaults(opt);
    return -1;
}

int options_parse(int argc, char **argv, ivr_options *opt, ivr_err *err) {
    return options_parse_in(argc, argv, 0, opt, err);
}

int options_parse_library(int argc, char **argv, ivr_options *opt, ivr_err *err) {
    return options_parse_in(argc, argv, 1, opt, err);
}

/* ---- --help ---- */

/* The default of a number or list, from options_defaults itself. */
static void print_default(FILE *out, const option_spec *s) {
    ivr_options d;
    options_defaults(&d);
    if (s->parse == opt_double)
        fprintf(out, " (default %g)", *FIELD(&d, s, double));
    else if (s->parse == opt_int)
        fprintf(out, " (default %d)", *FIELD(&d, s, int));
    else if (s->parse == opt_list)
        for (int i = 0; i < s->count; i++)
            fprintf(out, "%s%g%s", i ? "," : " (default ", FIELD(&d, s, double)[i],
                    i == s->count - 1 ? ")" : "");
}

static void print_flag(FILE *out, const option_spec *s) {
    const options_flag *f = &s->flag;
    int used = fprintf(out, "  %s%s%s%s%s", f->alias ? f->alias : "", f->alias ? ", " : "", f->name,
                       f->metavar ? " " : "", f->metavar ? f->metavar : "");
    if (used >= OPTIONS_HELP_COLUMN)
        fprintf(out, "\n%*s", OPTIONS_HELP_COLUMN, "");
    else
        fprintf(out, "%*s", OPTIONS_HELP_COLUMN - used, "");
    for (const char *p = f->help; *p; p++) {
        fputc(*p, out);
        if (*p == '\n')
            fprintf(out, "%*s", OPTIONS_HELP_COLUMN, "");
    }
    if (s->show_default)
        print_default(out, s);
    fputc('\n', out);
    if (s->help_tail)
        s->help_tail(out);
}

void options_usage(FILE *out) {
    fputs("usage: mpirun -np N ivr VOLUME.nrrd [options]   (docs/running.md explains each)\n", out);
    for (int i = 0; i < OPTION_COUNT; i++)
        print_flag(out, &option_table[i]);
    fputs("Flags that take a value accept --flag=VALUE too. VOLUME is raw-encoded NRRD;\n"
          "convert anything else with ivr-convert.\n",
          out);
}
