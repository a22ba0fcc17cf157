#include "options.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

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
    opt->tent_filter = 1;
    opt->use_bbox = 1;
    opt->frames = 1;
}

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

/* BYTES with an optional K, M, G or T suffix (powers of 1024). */
static int parse_bytes(const char *flag, const char *text, double *out, ivr_err *err) {
    char *end;
    errno = 0;
    double v = strtod(text, &end);
    const char *units = "KMGT";
    const char *u = *end ? strchr(units, *end) : NULL;
    if (end == text || errno || !isfinite(v) || v <= 0 || (*end && (!u || end[1])))
        return ivr_fail(err, "%s: '%s' is not a positive size (e.g. 512M, 4G)", flag, text);
    for (const char *k = units; u && k <= u; k++)
        v *= 1024;
    *out = v;
    return 0;
}

static int parse_size(const char *text, int *w, int *h, ivr_err *err) {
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
    *w = (int)a;
    *h = (int)b;
    return 0;
}

static int parse_switch(const char *flag, const char *text, const char *on, const char *off,
                        int *out, ivr_err *err) {
    if (strcmp(text, on) == 0)
        *out = 1;
    else if (strcmp(text, off) == 0)
        *out = 0;
    else
        return ivr_fail(err, "%s: '%s' is neither %s nor %s", flag, text, on, off);
    return 0;
}

static int check_range(const char *flag, double v, double lo, double hi, int lo_open,
                       ivr_err *err) {
    if (v < lo || v > hi || (lo_open && v == lo))
        return ivr_fail(err, "%s: %g is outside %s%g, %g]", flag, v, lo_open ? "(" : "[", lo, hi);
    return 0;
}

/* Flags that take a value; the value is argv[i + 1]. */
static int parse_valued(const char *f, const char *v, ivr_options *o, ivr_err *err) {
    camera_request *c = &o->camera;
    int rc = 0;
    if (!strcmp(f, "-o") || !strcmp(f, "--output"))
        o->output = v;
    else if (!strcmp(f, "--tf"))
        o->tf = v;
    else if (!strcmp(f, "--range"))
        rc = range_parse(v, &o->range, err);
    else if (!strcmp(f, "--device"))
        o->device = v;
    else if (!strcmp(f, "--stats"))
        o->stats = v;
    else if (!strcmp(f, "--size"))
        rc = parse_size(v, &o->width, &o->height, err);
    else if (!strcmp(f, "--eye"))
        rc = parse_list(f, v, c->eye, 3, err), c->has_eye = 1;
    else if (!strcmp(f, "--center"))
        rc = parse_list(f, v, c->center, 3, err), c->has_center = 1;
    else if (!strcmp(f, "--up"))
        rc = parse_list(f, v, c->up, 3, err), c->has_up = 1;
    else if (!strcmp(f, "--view")) {
        double ae[2];
        rc = parse_list(f, v, ae, 2, err);
        c->azimuth = ae[0], c->elevation = ae[1], c->has_view = 1;
    } else if (!strcmp(f, "--ortho-scale"))
        rc = parse_double(f, v, &c->ortho_scale, err) ||
             check_range(f, c->ortho_scale, 0, 1e30, 1, err),
        c->perspective = 0;
    else if (!strcmp(f, "--fov"))
        rc = parse_double(f, v, &c->fov_deg, err) || check_range(f, c->fov_deg, 0, 179, 1, err),
        c->perspective = 1;
    else if (!strcmp(f, "--zoom"))
        /* Bounded below too: ortho-scale / zoom must stay finite. */
        rc = parse_double(f, v, &c->zoom, err) || check_range(f, c->zoom, 1e-6, 1e6, 0, err);
    else if (!strcmp(f, "--ambient"))
        rc = parse_double(f, v, &o->ambient, err) || check_range(f, o->ambient, 0, 10, 0, err);
    else if (!strcmp(f, "--diffuse"))
        rc = parse_double(f, v, &o->diffuse, err) || check_range(f, o->diffuse, 0, 10, 0, err);
    else if (!strcmp(f, "--specular"))
        rc = parse_double(f, v, &o->specular, err) || check_range(f, o->specular, 0, 10, 0, err);
    else if (!strcmp(f, "--specular-power"))
        rc = parse_double(f, v, &o->specular_power, err) ||
             check_range(f, o->specular_power, 0, 1000, 0, err);
    else if (!strcmp(f, "--ert"))
        rc = parse_double(f, v, &o->ert, err) || check_range(f, o->ert, 0, 1, 1, err);
    else if (!strcmp(f, "--step"))
        rc = parse_double(f, v, &o->step, err) || check_range(f, o->step, 0, 1000, 1, err);
    else if (!strcmp(f, "--opacity-unit"))
        rc = parse_double(f, v, &o->opacity_unit, err) ||
             check_range(f, o->opacity_unit, 0, 1e30, 1, err);
    else if (!strcmp(f, "--bg")) {
        rc = parse_list(f, v, o->bg, 3, err);
        for (int i = 0; i < 3 && !rc; i++)
            rc = check_range(f, o->bg[i], 0, 1, 0, err);
    } else if (!strcmp(f, "-i") || !strcmp(f, "--interleave"))
        rc = parse_int(f, v, &o->interleave, err) || check_range(f, o->interleave, 0, 30, 0, err);
    else if (!strcmp(f, "--volume-interleave"))
        rc = parse_switch(f, v, "on", "off", &o->volume_interleave, err);
    else if (!strcmp(f, "--filter"))
        rc = parse_switch(f, v, "tent", "none", &o->tent_filter, err);
    else if (!strcmp(f, "--composite")) {
        static const char *const names[] = {"auto", "bswap", "radix-k", "direct-send"};
        o->composite = -1;
        for (int k = 0; k < 4; k++)
            o->composite = strcmp(v, names[k]) ? o->composite : k;
        if (o->composite < 0)
            rc = ivr_fail(err, "%s: '%s' is not auto, bswap, radix-k or direct-send", f, v);
    }
    else if (!strcmp(f, "--frames"))
        rc = parse_int(f, v, &o->frames, err) || check_range(f, o->frames, 1, 100000, 0, err);
    else if (!strcmp(f, "--renderer")) {
        int raycast = 0;
        rc = parse_switch(f, v, "raycast", "slices", &raycast, err);
        o->renderer = raycast ? 0 : 1; /* RENDER_RAYCAST, RENDER_SLICES of render.h */
    } else if (!strcmp(f, "--mem-limit"))
        rc = parse_bytes(f, v, &o->mem_limit, err);
    else if (!strcmp(f, "--orbit"))
        rc = parse_double(f, v, &o->orbit, err);
    else
        return 1; /* not a valued flag */
    return rc ? -1 : 0;
}

static int parse_plain(const char *f, ivr_options *o) {
    if (!strcmp(f, "--shade"))
        o->shade = 1;
    else if (!strcmp(f, "--no-shade"))
        o->shade = 0;
    else if (!strcmp(f, "--no-skip"))
        o->skip_empty = 0;
    else if (!strcmp(f, "--no-bbox"))
        o->use_bbox = 0;
    else if (!strcmp(f, "-v") || !strcmp(f, "--verbose"))
        o->verbose = 1;
    else if (!strcmp(f, "--list-devices"))
        o->list_devices = 1;
    else if (!strcmp(f, "-h") || !strcmp(f, "--help"))
        o->help = 1;
    else if (!strcmp(f, "--version"))
        o->version = 1;
    else
        return 1;
    return 0;
}

int options_parse(int argc, char **argv, ivr_options *opt, ivr_err *err) {
    options_defaults(opt);
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (a[0] != '-' || !a[1]) {
            if (opt->volume)
                return ivr_fail(err, "unexpected argument '%s' (one volume only)", a);
            opt->volume = a;
            continue;
        }
        if (parse_plain(a, opt) == 0)
            continue;
        if (i + 1 >= argc) {
            if (parse_valued(a, "", &(ivr_options){0}, NULL) == 1)
                return ivr_fail(err, "unknown option '%s' (see --help)", a);
            return ivr_fail(err, "%s needs a value", a);
        }
        int rc = parse_valued(a, argv[i + 1], opt, err);
        if (rc < 0)
            return -1;
        if (rc > 0)
            return ivr_fail(err, "unknown option '%s' (see --help)", a);
        i++;
    }
    if (!opt->volume && !opt->list_devices && !opt->help && !opt->version)
        return ivr_fail(err, "no volume given (usage: ivr VOLUME.nrrd [options], see --help)");
    return 0;
}

void options_usage(FILE *out) {
    fputs("usage: mpirun -np N ivr VOLUME.nrrd [options]   (README.md explains each)\n"
          "  -o, --output FILE.png     image to write (default ivr.png)\n"
          "  --size WxH                image size (default 512x512)\n"
          "  --tf FILE|PRESET          transfer function: text file, ParaView .json or a\n"
          "                            preset (grey, ct-bone, mri-brain; default grey)\n"
          "  --range auto|full|LO,HI   values the presets stretch over (auto: the\n"
          "                            0.5..99.5 percentiles; 8-bit data 0..255)\n"
          "  --view AZ,EL              orbit the default camera (degrees)\n"
          "  --eye X,Y,Z --center X,Y,Z --up X,Y,Z   explicit camera\n"
          "  --ortho-scale H           orthographic, half view height in world units\n"
          "  --fov DEG                 perspective, vertical field of view\n"
          "  --zoom F                  magnify by F\n"
          "  --renderer raycast|slices ray casting (default) or object-aligned slices\n"
          "  --shade | --no-shade      gradient Blinn-Phong shading (default on)\n"
          "  --ambient A --diffuse D --specular S --specular-power P\n"
          "  --step S                  sample step in smallest voxel spacings (0.5)\n"
          "  --opacity-unit U          distance at which TF opacity holds (world units)\n"
          "  --ert T                   early ray termination opacity (0.99; 1 = off)\n"
          "  --no-skip                 turn empty-space skipping off\n"
          "  --bg R,G,B                background colour in [0,1] (default 0,0,0)\n"
          "  -i, --interleave I        interleaving factor, 2^I ranks per group (0)\n"
          "  --volume-interleave on|off   interleave the volume inside groups (on)\n"
          "  --filter tent|none        low-pass filter before subsampling (tent)\n"
          "  --no-bbox                 send whole pieces (halves in binary swap)\n"
          "  --composite auto|bswap|radix-k|direct-send   compositing strategy (auto)\n"
          "  --frames F --orbit DEG    render F frames orbiting DEG degrees in all\n"
          "  --device cpu|gpu|INDEX    OpenCL device; --list-devices lists them\n"
          "  --mem-limit BYTES         refuse a per-rank share above BYTES (K/M/G suffix)\n"
          "  --stats FILE.json         per-stage statistics; -v, --verbose prints them\n"
          "  --help, --version\n",
          out);
}
