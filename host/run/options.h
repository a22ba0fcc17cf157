/* The command line (docs/running.md documents every flag). One table in options.c
 * both parses argv and prints --help. Parses argv into a plain struct, or
 * fails with one message naming the flag; the only file it reads is an
 * --args file. */
#ifndef IVR_OPTIONS_H
#define IVR_OPTIONS_H

#include <stdio.h>

#include "plan/camera.h"
#include "base/error.h"
#include "input/range.h"
#include "input/volume.h"
#include "input/step_path.h"

typedef struct {
    const char *volume; /* positional VOLUME.nrrd */
    const char *output; /* -o, default ivr.png */
    const char *tf;     /* --tf FILE|PRESET; NULL: the default preset */
    const char *device; /* --device cpu|gpu|INDEX */
    const char *stats;  /* --stats FILE.json */
    int width, height;  /* --size WxH */
    camera_request camera;
    int shade; /* --shade / --no-shade */
    double ambient, diffuse, specular, specular_power;
    double ert;             /* --ert */
    double step;            /* --step, in units of the smallest spacing */
    double opacity_unit;    /* --opacity-unit, world units; <= 0: smallest spacing */
    double bg[3];           /* --bg R,G,B */
    range_request range;    /* --range auto|full|LO,HI (default auto) */
    volume_request request; /* --spacing, --origin, --volume, --read: over the header */
    int skip_empty;         /* --no-skip turns empty-space skipping off */
    int renderer;           /* --renderer raycast|slices (RENDER_RAYCAST, RENDER_SLICES) */
    int gradients;          /* --gradients sampled|packed (gradient_mode of gradient.h) */
    int classification;     /* --classification post|preintegrated (RENDER_POST, ...) */
    double mem_limit;       /* --mem-limit BYTES per rank (host/run/memory.h); 0: none */
    double stage_timeout;   /* --stage-timeout SECONDS per stage; 0: no watchdog */
    int stage_timeout_set;  /* 1: given (kept for every run; the default adapts: watchdog.h) */
    int verbose;
    int list_devices, help, version;
    /* parallel rendering */
    int interleave;        /* -i/--interleave */
    int volume_interleave; /* --volume-interleave on|off */
    int filter;            /* --filter opacity|tent|none: filter_kind of filter.h */
    int use_bbox;          /* --no-bbox */
    int composite;         /* --composite: composite_strategy of composite.h (0: auto) */
    int frames;            /* --frames F */
    int frames_set;        /* 1: --frames was given (a series defaults to one frame a step) */
    double orbit;          /* --orbit DEG: total orbit over the frames */
    int first_frame;       /* --first-frame K: frames before K are not rendered (resume) */
    /* time series (host/front/series.h; docs/design.md: Time series) */
    const char *steps_text; /* --steps FIRST:LAST[:STRIDE] as given, or NULL */
    step_range steps;       /* ... parsed */
    int prefetch;           /* --prefetch on|off: load the next step while this one renders */
    double fps;             /* --fps: frames per second of an -o movie (.mp4, .webm) */
    /* interactive exploration (host/front/serve.h) */
    int serve;                    /* --serve [PORT] given */
    int serve_port;               /* its PORT, 0: the system picks a free one */
    const char *serve_bind;       /* --serve-bind ADDR, an IPv4 address (default 127.0.0.1) */
    double serve_max_samples;     /* --serve-max-samples N: a served frame's sample budget */
    const char *serve_token_file; /* --serve-token-file FILE: the access token, or NULL */
    void *owned;                  /* --args text, resolved paths, -o NAME.png: options_free */
} ivr_options;

/* What --help shows of one flag; options_flag_at lists them in table order. */
typedef struct {
    const char *name;    /* "--output" */
    const char *alias;   /* "-o", or NULL */
    const char *metavar; /* "FILE.png"; NULL for a flag that takes no value */
    const char *help;
} options_flag;

void options_defaults(ivr_options *opt);

/* Parses argv; on error fills err with a message naming the flag and leaves
 * the defaults (nothing to free). After success, options_free releases what
 * the strings of opt may point into. */
int options_parse(int argc, char **argv, ivr_options *opt, ivr_err *err);
/* The same for the library (docs/library.md): the volume may be absent (the
 * caller's arrays are rendered) and the flags of the program's own frames
 * and output (--output, --frames, --orbit, --steps, --serve, --stats, ...)
 * are refused. */
int options_parse_library(int argc, char **argv, ivr_options *opt, ivr_err *err);
void options_free(ivr_options *opt);

/* Prints the usage summary, one entry per flag of the table. */
void options_usage(FILE *out);

/* Non-zero for an output that is a movie (.mp4, .webm: frames piped to
 * ffmpeg), and for a VOLUME that lists a series' volumes (.txt). */
int options_is_movie(const char *output);
int options_is_list(const char *volume);

/* The i-th flag of the table, or NULL past the last. */
const options_flag *options_flag_at(int i);

#endif
