/* The command line (README.md documents every flag). Pure: parses argv into
 * a plain struct, or fails with one message naming the flag. */
#ifndef IVR_OPTIONS_H
#define IVR_OPTIONS_H

#include <stdio.h>

#include "camera.h"
#include "error.h"
#include "range.h"

typedef struct {
    const char *volume;      /* positional VOLUME.nrrd */
    const char *output;      /* -o, default ivr.png */
    const char *tf;          /* --tf FILE|PRESET; NULL: the default preset */
    const char *device;      /* --device cpu|gpu|INDEX */
    const char *stats;       /* --stats FILE.json */
    int width, height;       /* --size WxH */
    camera_request camera;
    int shade;               /* --shade / --no-shade */
    double ambient, diffuse, specular, specular_power;
    double ert;              /* --ert */
    double step;             /* --step, in units of the smallest spacing */
    double opacity_unit;     /* --opacity-unit, world units; <= 0: smallest spacing */
    double bg[3];            /* --bg R,G,B */
    range_request range;     /* --range auto|full|LO,HI (default auto) */
    int skip_empty;          /* --no-skip turns empty-space skipping off */
    int renderer;            /* --renderer raycast|slices (RENDER_RAYCAST, RENDER_SLICES) */
    double mem_limit;        /* --mem-limit BYTES per rank; 0: only the device's limit */
    int verbose;
    int list_devices, help, version;
    /* parallel rendering */
    int interleave;          /* -i/--interleave */
    int volume_interleave;   /* --volume-interleave on|off */
    int tent_filter;         /* --filter tent|none */
    int use_bbox;            /* --no-bbox */
    int composite;           /* --composite: composite_strategy of composite.h (0: auto) */
    int frames;              /* --frames F */
    double orbit;            /* --orbit DEG: total orbit over the frames */
} ivr_options;

void options_defaults(ivr_options *opt);

/* Parses argv; on error fills err with a message naming the flag. */
int options_parse(int argc, char **argv, ivr_options *opt, ivr_err *err);

/* Prints the usage summary. */
void options_usage(FILE *out);

#endif
