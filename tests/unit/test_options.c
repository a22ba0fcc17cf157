/* The command line: every flag of the table parses (as --flag VALUE and
 * --flag=VALUE) and is in --help, every bad value or ignored combination is
 * refused with a message naming the flag. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <cmocka.h>

#include "plan/filter.h"
#include "render/gradient.h"
#include "run/options.h"
#include "input/tf.h"

static int parse(ivr_options *o, ivr_err *err, int n, const char **args) {
    char *argv[64];
    argv[0] = "ivr";
    for (int i = 0; i < n; i++)
        argv[i + 1] = (char *)args[i];
    return options_parse(n + 1, argv, o, err);
}

#define PARSE(o, err, ...)                                                                         \
    parse(o, err, sizeof((const char *[]){__VA_ARGS__}) / sizeof(char *),                          \
          (const char *[]){__VA_ARGS__})

static void test_defaults(void **state) {
    (void)state;
    ivr_options o;
    ivr_err err;
    assert_int_equal(PARSE(&o, &err, "v.nrrd"), 0);
    assert_string_equal(o.volume, "v.nrrd");
    assert_string_equal(o.output, "ivr.png");
    assert_int_equal(o.width, 512);
    assert_int_equal(o.shade, 1);
    assert_true(o.ert == 0.99 && o.step == 0.5);
    assert_true(o.ambient == 0.1 && o.diffuse == 0.7 && o.specular == 0.2 &&
                o.specular_power == 10);
    assert_int_equal(o.camera.perspective, 0);
    assert_int_equal(o.interleave, 0);
    assert_int_equal(o.frames, 1);
}

static void test_every_flag(void **state) {
    (void)state;
    ivr_options o;
    ivr_err err;
    assert_int_equal(PARSE(&o, &err, "v.nrrd", "-o", "x.png", "--size", "640x480", "--tf",
                           "ct-bone", "--eye", "1,2,3", "--center", "4,5,6", "--up", "0,0,1",
                           "--fov", "40", "--zoom", "2", "--no-shade", "--ambient", "0.2",
                           "--diffuse", "0.5", "--specular", "0.3", "--specular-power", "20",
                           "--ert", "1", "--step", "0.25", "--opacity-unit", "2", "--bg", "1,0.5,0",
                           "--no-skip", "-i", "2", "--volume-interleave", "off", "--filter", "none",
                           "--no-bbox", "--frames", "8", "--orbit", "90", "--device", "cpu",
                           "--stats", "s.json", "--verbose"),
                     0);
    assert_string_equal(o.output, "x.png");
    assert_true(o.width == 640 && o.height == 480);
    assert_string_equal(o.tf, "ct-bone");
    assert_true(o.camera.has_eye && o.camera.eye[2] == 3 && o.camera.center[0] == 4);
    assert_true(o.camera.has_up && o.camera.up[2] == 1);
    assert_true(o.camera.perspective && o.camera.fov_deg == 40 && o.camera.zoom == 2);
    assert_int_equal(o.shade, 0);
    assert_true(o.ambient == 0.2 && o.diffuse == 0.5 && o.specular == 0.3 &&
                o.specular_power == 20);
    assert_true(o.ert == 1 && o.step == 0.25 && o.opacity_unit == 2);
    assert_true(o.bg[0] == 1 && o.bg[1] == 0.5 && o.bg[2] == 0);
    assert_true(!o.skip_empty && o.interleave == 2 && !o.volume_interleave &&
                o.filter == FILTER_NONE);
    assert_true(!o.use_bbox && o.frames == 8 && o.orbit == 90);
    assert_string_equal(o.device, "cpu");
    assert_string_equal(o.stats, "s.json");
    assert_true(o.verbose);
    assert_int_equal(PARSE(&o, &err, "v.nrrd", "--view", "30,-20", "--ortho-scale", "5"), 0);
    assert_true(o.camera.has_view && o.camera.azimuth == 30 && o.camera.elevation == -20);
    assert_true(!o.camera.perspective && o.camera.ortho_scale == 5);
}

static void expect_error(const char *flag, const char *value, const char *words) {
    ivr_options o;
    ivr_err err = {0};
    int rc = value ? PARSE(&o, &err, "v.nrrd", flag, value) : PARSE(&o, &err, "v.nrrd", flag);
    assert_int_equal(rc, -1);
    if (!strstr(err.msg, words))
        fail_msg("'%s %s': message '%s' lacks '%s'", flag, value ? value : "", err.msg, words);
}

static void test_bad_flags(void **state) {
    (void)state;
    expect_error("--size", "0x0", "--size");
    expect_error("--size", "100", "WIDTHxHEIGHT");
    expect_error("--size", "100x", "WIDTHxHEIGHT");
    expect_error("--step", "-1", "--step");
    expect_error("--step", "0", "--step");
    expect_error("--step", "abc", "not a number");
    expect_error("--ert", "1.5", "--ert");
    expect_error("--fov", "180", "--fov");
    expect_error("--zoom", "0", "--zoom");
    /* Fuzz regression: --ortho-scale 1e30 --zoom 1e-300 gave an infinite view. */
    expect_error("--zoom", "1e-300", "--zoom");
    expect_error("--eye", "1,2", "3 comma-separated");
    expect_error("--eye", "1,2,3,4", "3 comma-separated");
    expect_error("--bg", "2,0,0", "--bg");
    expect_error("--view", "30", "2 comma-separated");
    /* A list longer than the parser's buffer is refused, not cut short. */
    char long_bg[400];
    snprintf(long_bg, sizeof long_bg, "0,0,0.%0300d1e300", 0);
    expect_error("--bg", long_bg, "too long");
    expect_error("-i", "-1", "-i");
    expect_error("-i", "1.5", "integer");
    expect_error("--frames", "0", "--frames");
    expect_error("--volume-interleave", "maybe", "neither on nor off");
    expect_error("--filter", "box", "is not opacity, lsq, tent or none");
    expect_error("--bogus", NULL, "unknown option '--bogus'");
    expect_error("--step", NULL, "--step needs a value");
    /* A flag whose value was left out before the next flag. */
    expect_error("--step", "--size", "--step needs a value");
    expect_error("-o", "--stats=s.json", "-o needs a value");
    expect_error("extra.nrrd", NULL, "one volume only");
}

/* --spacing and --origin replace the header's geometry (docs/running.md):
 * three finite numbers, the spacing positive; --volume K is an index; unset
 * they change nothing. */
static void test_geometry(void **state) {
    (void)state;
    ivr_options o;
    ivr_err err = {0};
    assert_int_equal(PARSE(&o, &err, "v.h5", "--spacing", "0.5,1,2", "--origin", "-3,1,2.5"), 0);
    const volume_request *g = &o.request;
    assert_true(g->has_spacing && g->has_origin);
    assert_true(g->spacing[0] == 0.5 && g->spacing[1] == 1 && g->spacing[2] == 2);
    assert_true(g->origin[0] == -3 && g->origin[1] == 1 && g->origin[2] == 2.5);
    assert_int_equal(PARSE(&o, &err, "v.h5", "--origin", "0,0,0"), 0);
    assert_true(!g->has_spacing && g->has_origin);
    assert_int_equal(PARSE(&o, &err, "v.h5"), 0);
    assert_true(!g->has_spacing && !g->has_origin && !g->has_volume);
    assert_int_equal(PARSE(&o, &err, "v.h5", "--volume", "3"), 0);
    assert_true(g->has_volume && g->volume == 3);
    expect_error("--volume", "-1", "--volume: -1 is outside [0,");
    expect_error("--volume", "1.5", "--volume: '1.5' is not an integer");
    expect_error("--spacing", "1,0,1", "--spacing: 0 is outside (0,");
    expect_error("--spacing", "1,1,-2", "--spacing: -2 is outside (0,");
    expect_error("--spacing", "nan,1,1", "--spacing: 'nan,1,1' is not 3 comma-separated numbers");
    expect_error("--spacing", "1,inf,1", "is not 3 comma-separated numbers");
    expect_error("--spacing", "1,1", "--spacing: '1,1' is not 3 comma-separated numbers");
    expect_error("--spacing", "1,1,1,1", "is not 3 comma-separated numbers");
    expect_error("--origin", "0,1e999,0", "--origin: '0,1e999,0' is not 3 comma-separated numbers");
    expect_error("--origin", "1,2", "--origin: '1,2' is not 3 comma-separated numbers");
}

static void test_no_volume(void **state) {
    (void)state;
    ivr_options o;
    ivr_err err;
    char *argv[] = {"ivr", NULL};
    assert_int_equal(options_parse(1, argv, &o, &err), -1);
    assert_non_null(strstr(err.msg, "no volume"));
    char *argv2[] = {"ivr", "--list-devices", NULL};
    assert_int_equal(options_parse(2, argv2, &o, &err), 0);
    assert_true(o.list_devices);
}

/* ---- the table ---- */

/* A value each flag accepts, with the flags it needs beside it. A flag added
 * to the table without a row here fails test_table_every_flag. */
typedef struct {
    const char *name, *value, *with[2];
} flag_example;

static char g_args_path[512];

static const flag_example g_examples[] = {
    {"--output", "x.png", {NULL}},
    {"--size", "640x480", {NULL}},
    {"--tf", "hot", {NULL}},
    {"--range", "1,5", {NULL}},
    {"--fill", "-9999", {NULL}},
    {"--spacing", "0.5,1,2", {NULL}},
    {"--origin", "-3,1,2.5", {NULL}},
    {"--volume", "2", {NULL}},
    {"--read", "independent", {NULL}},
    {"--view", "-30,20", {NULL}},
    {"--eye", "1,2,3", {NULL}},
    {"--center", "4,5,6", {NULL}},
    {"--up", "0,0,1", {NULL}},
    {"--ortho-scale", "5", {NULL}},
    {"--fov", "40", {NULL}},
    {"--zoom", "2", {NULL}},
    {"--renderer", "slices", {NULL}},
    {"--shade", NULL, {"--no-shade"}},
    {"--no-shade", NULL, {NULL}},
    {"--gradients", "packed", {NULL}},
    {"--classification", "preintegrated", {NULL}},
    {"--ambient", "0.2", {NULL}},
    {"--diffuse", "0.5", {NULL}},
    {"--specular", "0.3", {NULL}},
    {"--specular-power", "20", {NULL}},
    {"--step", "0.25", {NULL}},
    {"--opacity-unit", "2", {NULL}},
    {"--ert", "1", {NULL}},
    {"--no-skip", NULL, {NULL}},
    {"--bg", "1,0.5,0", {NULL}},
    {"--interleave", "2", {NULL}},
    {"--volume-interleave", "off", {NULL}},
    {"--filter", "none", {NULL}},
    {"--no-bbox", NULL, {NULL}},
    {"--frames", "8", {NULL}},
    {"--orbit", "90", {"--frames", "4"}},
    {"--first-frame", "3", {"--frames", "4"}},
    {"--steps", "0:3", {NULL}},
    {"--prefetch", "off", {"--steps", "0:3"}},
    {"--fps", "30", {"-o", "m.mp4"}},
    {"--serve", "9000", {NULL}},
    {"--serve-bind", "0.0.0.0", {"--serve"}},
    {"--serve-max-samples", "1e9", {"--serve"}},
    {"--serve-token-file", "t.txt", {"--serve"}},
    {"--device", "cpu", {NULL}},
    {"--list-devices", NULL, {NULL}},
    {"--mem-limit", "512M", {NULL}},
    {"--stage-timeout", "60", {NULL}},
    {"--composite", "direct-send", {NULL}},
    {"--stats", "s.json", {NULL}},
    {"--verbose", NULL, {NULL}},
    {"--args", g_args_path, {NULL}},
    {"--help", NULL, {NULL}},
    {"--version", NULL, {NULL}},
};

static const flag_example *example_of(const char *name) {
    for (size_t i = 0; i < sizeof g_examples / sizeof g_examples[0]; i++)
        if (!strcmp(g_examples[i].name, name))
            return &g_examples[i];
    return NULL;
}

/* Parses v.nrrd, the example's companions and then `words`. */
static int parse_example(const flag_example *e, const char *w0, const char *w1, ivr_options *o,
                         ivr_err *err) {
    const char *args[8];
    int n = 0;
    args[n++] = "v.nrrd";
    for (int k = 0; k < 2 && e->with[k]; k++)
        args[n++] = e->with[k];
    args[n++] = w0;
    if (w1)
        args[n++] = w1;
    return parse(o, err, n, args);
}

/* The strings are compared by content, the rest of the struct bytewise
 * (options_defaults zeroes the padding). */
static void assert_same_options(ivr_options *a, ivr_options *b) {
    const char **sa[] = {&a->volume, &a->output,     &a->tf,         &a->device,
                         &a->stats,  &a->serve_bind, &a->steps_text, &a->serve_token_file};
    const char **sb[] = {&b->volume, &b->output,     &b->tf,         &b->device,
                         &b->stats,  &b->serve_bind, &b->steps_text, &b->serve_token_file};
    for (int i = 0; i < 8; i++) {
        assert_true((*sa[i] == NULL) == (*sb[i] == NULL));
        if (*sa[i])
            assert_string_equal(*sa[i], *sb[i]);
        *sa[i] = *sb[i] = NULL;
    }
    options_free(a);
    options_free(b);
    assert_memory_equal(a, b, sizeof *a);
}

static void write_text(const char *path, const char *text) {
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    fputs(text, f);
    assert_int_equal(fclose(f), 0);
}

/* Every flag: parsed as "--flag VALUE" and "--flag=VALUE" to the same
 * options, differently from the defaults; refused without its value, or
 * with one when it takes none. */
static void test_table_every_flag(void **state) {
    (void)state;
    ivr_options a, b, defaults;
    ivr_err err = {0};
    int flags = 0;
    for (const options_flag *f; (f = options_flag_at(flags)); flags++) {
        const flag_example *e = example_of(f->name);
        if (!e)
            fail_msg("%s has no example in g_examples", f->name);
        assert_true((e->value == NULL) == (f->metavar == NULL));
        if (e->value) {
            char joined[600];
            snprintf(joined, sizeof joined, "%s=%s", f->name, e->value);
            if (parse_example(e, f->name, e->value, &a, &err))
                fail_msg("%s %s: %s", f->name, e->value, err.msg);
            if (parse_example(e, joined, NULL, &b, &err))
                fail_msg("%s: %s", joined, err.msg);
            assert_same_options(&a, &b);
            snprintf(joined, sizeof joined, "%s=", f->name);
            assert_int_equal(parse_example(e, joined, NULL, &a, &err), -1);
            assert_non_null(strstr(err.msg, "needs a value"));
            /* A metavar in brackets may be left out (--serve [PORT]). */
            assert_int_equal(parse_example(e, f->name, NULL, &a, &err),
                             f->metavar[0] == '[' ? 0 : -1);
            if (f->metavar[0] == '[')
                options_free(&a);
            else
                assert_non_null(strstr(err.msg, "needs a value"));
        } else {
            char joined[128];
            snprintf(joined, sizeof joined, "%s=1", f->name);
            assert_int_equal(parse_example(e, joined, NULL, &a, &err), -1);
            char want[128];
            snprintf(want, sizeof want, "%s takes no value", f->name);
            assert_string_equal(err.msg, want);
        }
        /* The flag changes something: it is not parsed into nothing. */
        assert_int_equal(parse_example(e, f->name, e->value, &a, &err), 0);
        const char *base[] = {"v.nrrd", e->with[0], e->with[1]};
        assert_int_equal(parse(&defaults, &err, e->with[0] ? (e->with[1] ? 3 : 2) : 1, base), 0);
        a.volume = defaults.volume = NULL;
        if (!memcmp(&a, &defaults, sizeof a))
            fail_msg("%s %s left the options unchanged", f->name, e->value ? e->value : "");
        options_free(&a);
        options_free(&defaults);
        if (f->alias) {
            assert_int_equal(parse_example(e, f->alias, e->value, &b, &err), 0);
            assert_int_equal(parse_example(e, f->name, e->value, &a, &err), 0);
            assert_same_options(&a, &b);
        }
    }
    assert_int_equal(flags, (int)(sizeof g_examples / sizeof g_examples[0]));
}

static char *usage_text(void) {
    char *text = NULL;
    size_t size = 0;
    FILE *f = open_memstream(&text, &size);
    assert_non_null(f);
    options_usage(f);
    assert_int_equal(fclose(f), 0);
    return text;
}

/* --help shows every flag of the table with its alias and metavar, every
 * preset of tf.c, and no line wider than 80 columns. */
static void test_help_from_table(void **state) {
    (void)state;
    char *text = usage_text();
    for (int i = 0; options_flag_at(i); i++) {
        const options_flag *f = options_flag_at(i);
        char entry[128];
        snprintf(entry, sizeof entry, "  %s%s%s%s%s", f->alias ? f->alias : "",
                 f->alias ? ", " : "", f->name, f->metavar ? " " : "",
                 f->metavar ? f->metavar : "");
        if (!strstr(text, entry))
            fail_msg("--help lacks '%s'", entry);
    }
    int presets = 0;
    for (const char *const *p = tf_preset_names(); *p; p++, presets++)
        if (!strstr(text, *p))
            fail_msg("--help lacks the preset %s", *p);
    assert_true(presets >= 5);
    assert_non_null(strstr(text, "--ert T"));
    assert_non_null(strstr(text, "(default 0.99)"));
    for (char *line = text, *end; *line; line = end + 1) {
        end = strchr(line, '\n');
        assert_non_null(end);
        if (end - line > 80)
            fail_msg("--help line wider than 80: %.*s", (int)(end - line), line);
    }
    free(text);
}

static void test_equals_form(void **state) {
    (void)state;
    ivr_options o;
    ivr_err err = {0};
    assert_int_equal(PARSE(&o, &err, "v.nrrd", "--size=640x480", "--view=-30,20", "-o", "a.png"),
                     0);
    assert_true(o.width == 640 && o.height == 480 && o.camera.elevation == 20);
    assert_int_equal(PARSE(&o, &err, "v.nrrd", "--tf=a=b.tf"), 0);
    assert_string_equal(o.tf, "a=b.tf"); /* only the first '=' splits */
    expect_error("--shade=1", NULL, "--shade takes no value");
    expect_error("--bogus=3", NULL, "unknown option '--bogus' (see --help)");
    expect_error("-o=x.png", NULL, "unknown option '-o=x.png'");
    expect_error("--step=-1", NULL, "--step: -1 is outside (0, 1000]");
    expect_error("--interleave=x", NULL, "--interleave: 'x' is not an integer");
}

/* ---- refused combinations ---- */

static void expect_refused(const char *words, int n, const char **args) {
    ivr_options o;
    ivr_err err = {0};
    assert_int_equal(parse(&o, &err, n, args), -1);
    if (!strstr(err.msg, words))
        fail_msg("message '%s' lacks '%s'", err.msg, words);
}
#define REFUSED(words, ...)                                                                        \
    expect_refused(words, sizeof((const char *[]){__VA_ARGS__}) / sizeof(char *),                  \
                   (const char *[]){__VA_ARGS__})

static void test_refused_combinations(void **state) {
    (void)state;
    REFUSED("--orbit turns the camera over the frames", "v.nrrd", "--orbit", "30");
    REFUSED("(--frames is 1)", "v.nrrd", "--frames", "1", "--orbit", "30");
    REFUSED("--prefetch is for a time series", "v.nrrd", "--prefetch", "on");
    REFUSED("--fps sets a movie's frame rate", "v.nrrd", "--fps", "10");
    REFUSED("--fps sets a movie's frame rate", "v.nrrd", "-o", "x.png", "--fps", "10");
    REFUSED("--steps: '3' is not FIRST:LAST", "run_%d.nrrd", "--steps", "3");
    REFUSED("--steps 4:2: LAST is below FIRST", "run_%d.nrrd", "--steps", "4:2");
    REFUSED("STRIDE must be 1 or more", "run_%d.nrrd", "--steps", "0:4:0");
    REFUSED("more than the 1000000 a series may have", "run_%d.nrrd", "--steps", "0:2000000");
    REFUSED("drop --view to look from --eye", "v.nrrd", "--eye", "1,2,3", "--view", "10,20");
    REFUSED("drop one", "v.nrrd", "--fov", "30", "--ortho-scale", "2");
    ivr_options o;
    ivr_err err = {0};
    /* --center and --up are honoured with --view (camera.c). */
    assert_int_equal(PARSE(&o, &err, "v.nrrd", "--view", "10,20", "--center", "1,2,3", "--up",
                           "0,0,1", "--frames", "2", "--orbit", "30"),
                     0);
    assert_true(o.camera.has_view && o.camera.has_center && o.camera.has_up && o.orbit == 30);
    /* Informational flags do not need a consistent render. */
    assert_int_equal(PARSE(&o, &err, "--help", "--orbit", "30"), 0);
    assert_true(o.help);
}

/* --gradients: sampled by default, packed on request; a bad word names
 * both; refused where it would be ignored (unshaded without --serve, which
 * may turn shading on; the slice renderer, never shaded). */
static void test_gradients(void **state) {
    (void)state;
    ivr_options o;
    ivr_err err = {0};
    assert_int_equal(PARSE(&o, &err, "v.nrrd"), 0);
    assert_int_equal(o.gradients, GRADIENT_SAMPLED);
    assert_int_equal(PARSE(&o, &err, "v.nrrd", "--gradients", "packed"), 0);
    assert_int_equal(o.gradients, GRADIENT_PACKED);
    assert_int_equal(PARSE(&o, &err, "v.nrrd", "--gradients=sampled", "--no-shade"), 0);
    assert_int_equal(o.gradients, GRADIENT_SAMPLED);
    assert_int_equal(PARSE(&o, &err, "v.nrrd", "--serve", "--no-shade", "--gradients", "packed"),
                     0);
    assert_int_equal(o.gradients, GRADIENT_PACKED);
    options_free(&o);
    expect_error("--gradients", "central", "--gradients: 'central' is neither sampled nor packed");
    expect_error("--gradients", NULL, "--gradients needs a value");
    REFUSED("--gradients packed is for shaded ray casting: drop it, or drop --no-shade", "v.nrrd",
            "--no-shade", "--gradients", "packed");
    REFUSED("drop it, or drop --renderer slices", "v.nrrd", "--renderer", "slices", "--gradients",
            "packed");
}

/* --classification: post by default, preintegrated on request; a bad word
 * names both; refused with the slice renderer. */
static void test_classification(void **state) {
    (void)state;
    ivr_options o;
    ivr_err err = {0};
    assert_int_equal(PARSE(&o, &err, "v.nrrd"), 0);
    assert_int_equal(o.classification, 0);
    assert_int_equal(PARSE(&o, &err, "v.nrrd", "--classification", "preintegrated"), 0);
    assert_int_equal(o.classification, 1);
    options_free(&o);
    expect_error("--classification", "pre",
                 "--classification: 'pre' is neither post nor preintegrated");
    REFUSED("--classification preintegrated is for the ray caster", "v.nrrd", "--renderer",
            "slices", "--classification", "preintegrated");
}

/* --read: auto by default; each of the three words sets its mode; a bad
 * word names all three (a switch of three words). */
static void test_read_mode(void **state) {
    (void)state;
    static const char *const words[] = {"auto", "collective", "independent"};
    ivr_options o;
    ivr_err err = {0};
    assert_int_equal(PARSE(&o, &err, "v.nrrd"), 0);
    assert_int_equal(o.request.read_mode, IVR_READ_AUTO);
    options_free(&o);
    for (int m = 0; m < 3; m++) {
        assert_int_equal(PARSE(&o, &err, "v.nrrd", "--read", words[m]), 0);
        assert_int_equal(o.request.read_mode, m);
        options_free(&o);
    }
    assert_int_equal(IVR_READ_COLLECTIVE, 1);
    assert_int_equal(IVR_READ_INDEPENDENT, 2);
    expect_error("--read", "indep", "--read: 'indep' is none of auto, collective and independent");
}

/* --serve takes an optional PORT: a number after it, not the volume; the
 * batch-only flags and a stray --serve-bind are refused. */
static void test_serve(void **state) {
    (void)state;
    ivr_options o;
    ivr_err err = {0};
    assert_int_equal(PARSE(&o, &err, "--serve", "v.nrrd"), 0);
    assert_true(o.serve && o.serve_port == 8642 && !strcmp(o.volume, "v.nrrd"));
    assert_string_equal(o.serve_bind, "127.0.0.1");
    options_free(&o);
    assert_int_equal(PARSE(&o, &err, "v.nrrd", "--serve", "0", "--serve-bind", "0.0.0.0"), 0);
    assert_true(o.serve && o.serve_port == 0);
    assert_string_equal(o.serve_bind, "0.0.0.0");
    options_free(&o);
    assert_int_equal(PARSE(&o, &err, "v.nrrd", "--serve", "--size", "64x64"), 0);
    assert_true(o.serve && o.serve_port == 8642 && o.width == 64);
    options_free(&o);
    expect_error("--serve=70000", NULL, "--serve: 70000 is outside [0, 65535]");
    expect_error("--serve-bind", "localhost", "--serve-bind: 'localhost' is not an IPv4 address");
    REFUSED("--serve-bind needs --serve", "v.nrrd", "--serve-bind", "127.0.0.1");
    REFUSED("--serve-max-samples needs --serve", "v.nrrd", "--serve-max-samples", "1e9");
    REFUSED("--serve-token-file needs --serve", "v.nrrd", "--serve-token-file", "t.txt");
    assert_int_equal(PARSE(&o, &err, "v.nrrd", "--serve", "--serve-max-samples", "2.5e8"), 0);
    assert_true(o.serve_max_samples == 2.5e8 && !o.serve_token_file);
    options_free(&o);
    assert_int_equal(PARSE(&o, &err, "v.nrrd", "--serve"), 0);
    assert_true(o.serve_max_samples == 4e9);
    options_free(&o);
    expect_error("--serve-max-samples", "0", "--serve-max-samples: 0 is outside");
    REFUSED("--output is for writing images", "v.nrrd", "--serve", "-o", "x.png");
    REFUSED("--frames is for writing images", "v.nrrd", "--serve", "--frames", "3");
}

/* An explicit --up along the view is an error naming --up (the camera used
 * to fall back to another axis without a word). */
static void test_up_along_view(void **state) {
    (void)state;
    static const double lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
    ivr_options o;
    ivr_err err = {0};
    ivr_camera cam;
    assert_int_equal(PARSE(&o, &err, "v.nrrd", "--view", "0,90", "--up", "0,2,0"), 0);
    assert_int_equal(camera_setup(&o.camera, lo, hi, 8, 8, &cam, &err), -1);
    assert_non_null(strstr(err.msg, "--up 0,2,0 is along the view direction"));
    assert_int_equal(PARSE(&o, &err, "v.nrrd", "--view", "0,90"), 0);
    assert_int_equal(camera_setup(&o.camera, lo, hi, 8, 8, &cam, &err), 0);
}

/* ---- output and volume names ---- */

static void test_output_names(void **state) {
    (void)state;
    ivr_options o;
    ivr_err err = {0};
    expect_error("-o", "x.jpg", "-o x.jpg: ivr writes PNG images only; name it x.png");
    expect_error("-o", "x.jpg", "(or a movie: x.mp4, x.webm)");
    expect_error("-o", "a.b/x.Jpeg", "name it a.b/x.png");
    expect_error("-o", "out/", "names a folder");
    expect_error("-o", "..", "names a folder");
    assert_int_equal(PARSE(&o, &err, "v.nrrd", "-o", "X.PNG"), 0);
    assert_string_equal(o.output, "X.PNG");
    /* Movies go to ffmpeg (host/output/movie.h); their frame rate is --fps. */
    assert_int_equal(PARSE(&o, &err, "v.nrrd", "-o", "m.MP4", "--fps", "12"), 0);
    assert_true(options_is_movie(o.output) && o.fps == 12);
    assert_int_equal(PARSE(&o, &err, "run_%03d.nrrd", "--steps", "2:8:3", "-o", "m.webm"), 0);
    assert_true(options_is_movie(o.output) && o.steps.first == 2 && o.steps.last == 8 &&
                o.steps.stride == 3 && o.prefetch == 1 && o.fps == 25);
    /* A .txt volume is a list: --prefetch and --orbit without --frames are a series'. */
    assert_int_equal(PARSE(&o, &err, "steps.txt", "--prefetch", "off", "--orbit", "90"), 0);
    assert_true(o.prefetch == 0 && !o.frames_set);
    /* No extension: NAME.png, as the frames of --frames are named. */
    assert_int_equal(PARSE(&o, &err, "v.nrrd", "-o", "v1.2/out"), 0);
    assert_string_equal(o.output, "v1.2/out.png");
    options_free(&o);
    assert_null(o.owned);
}

static void expect_volume_error(const char *volume, const char *words) {
    ivr_options o;
    ivr_err err = {0};
    assert_int_equal(PARSE(&o, &err, volume), -1);
    if (!strstr(err.msg, words))
        fail_msg("%s: message '%s' lacks '%s'", volume, err.msg, words);
}

static void test_foreign_volumes(void **state) {
    (void)state;
    expect_volume_error("d/brain.nii.gz",
                        "ivr reads NRRD and HDF5 only; convert it with `ivr-convert "
                        "d/brain.nii.gz d/brain.nrrd`");
    expect_volume_error("brain.NII", "`ivr-convert brain.NII brain.nrrd`");
    expect_volume_error("scan.mha", "`ivr-convert scan.mha scan.nrrd`");
    expect_volume_error("scan.mhd", "`ivr-convert scan.mhd scan.nrrd`");
    expect_volume_error("v.vtk", "`ivr-convert v.vtk v.nrrd`");
    expect_volume_error("a.hdr", "`ivr-convert a.hdr a.nrrd`");
    expect_volume_error("a.img", "`ivr-convert a.img a.nrrd`");
    expect_volume_error("my scan.nii", "`ivr-convert 'my scan.nii' 'my scan.nrrd'`");
    expect_volume_error("it's.mha", "`ivr-convert 'it'\\''s.mha' 'it'\\''s.nrrd'`");
    expect_volume_error("v.raw", "`ivr-convert v.raw v.nrrd --dims X,Y,Z --type T`");
    expect_volume_error("v.vti", "`ivr-convert v.vti v.nrrd`");
    expect_volume_error("m.mrc", "`ivr-convert m.mrc m.nrrd`");
    expect_volume_error("m.map", "`ivr-convert m.map m.nrrd`");
    expect_volume_error("m.ccp4", "`ivr-convert m.ccp4 m.nrrd`");
    expect_volume_error("p.dx", "`ivr-convert p.dx p.nrrd`");
    expect_volume_error("s.dcm", "`dcm2niix -z y -f volume -o . .`");
    expect_volume_error("/no/such dir/s.dcm", "`dcm2niix -z y -f volume -o . '/no/such dir'`");
    expect_volume_error("t.tif", "`ivr-convert t.tif t.nrrd`");
    expect_volume_error("cells.ome.tiff", "`ivr-convert cells.ome.tiff cells.ome.nrrd`");
    expect_volume_error("h2o.cube", "`ivr-convert h2o.cube h2o.nrrd`");
    expect_volume_error("g.vtr", "ivr-convert does not read .vtr files");
    ivr_options o;
    ivr_err err = {0};
    assert_int_equal(PARSE(&o, &err, "v.nhdr"), 0);
    assert_int_equal(PARSE(&o, &err, "v.NRRD"), 0);
}

/* ---- --args ---- */

static void test_args_file(void **state) {
    (void)state;
    ivr_options o;
    ivr_err err = {0};
    /* Relative --tf paths are taken from the file's folder, presets and
     * absolute paths are kept; flags after --args override it. */
    write_text(g_args_path, "# a comment --bogus\n--tf tf/x.tf --view 10,20\n\n--zoom=2\n");
    assert_int_equal(PARSE(&o, &err, "v.nrrd", "--args", g_args_path, "--zoom", "3"), 0);
    char want[600];
    snprintf(want, sizeof want, "%.*s/tf/x.tf", (int)(strrchr(g_args_path, '/') - g_args_path),
             g_args_path);
    assert_string_equal(o.tf, want);
    assert_true(o.camera.has_view && o.camera.azimuth == 10 && o.camera.zoom == 3);
    options_free(&o);
    write_text(g_args_path, "--tf mri-brain\n");
    assert_int_equal(PARSE(&o, &err, "v.nrrd", "--args", g_args_path), 0);
    assert_string_equal(o.tf, "mri-brain");
    options_free(&o);
    write_text(g_args_path, "--tf /abs/x.tf\n");
    assert_int_equal(PARSE(&o, &err, "v.nrrd", "--args", g_args_path), 0);
    assert_string_equal(o.tf, "/abs/x.tf");
    options_free(&o);
    /* Errors name the file and the flag. */
    write_text(g_args_path, "--step -1\n");
    expect_error("--args", g_args_path, "args: --step: -1 is outside");
    write_text(g_args_path, "--args other.args\n");
    expect_error("--args", g_args_path, "--args inside an --args file is not supported");
    write_text(g_args_path, "other.nrrd\n");
    expect_error("--args", g_args_path, "'other.nrrd' is not a flag");
    expect_error("--args", "/nonexistent/x.args", "cannot open '/nonexistent/x.args'");
    expect_error("--args", "/dev/null", "is not a regular file");
    /* A failed parse leaves nothing to free. */
    write_text(g_args_path, "--tf tf/x.tf --step -1\n");
    assert_int_equal(PARSE(&o, &err, "v.nrrd", "--args", g_args_path), -1);
    assert_null(o.owned);
    assert_string_equal(o.output, "ivr.png");
}

/* ---- presets ---- */

/* A --tf name that is neither a file nor a preset lists the presets, all of
 * them, from tf.c's table. */
static void test_unknown_tf_name(void **state) {
    (void)state;
    char want[512] = "no file or preset named 'bone'; presets: ";
    for (const char *const *p = tf_preset_names(); *p; p++)
        snprintf(want + strlen(want), sizeof want - strlen(want), "%s%s",
                 p == tf_preset_names() ? "" : ", ", *p);
    static tf_function tf;
    ivr_err err = {0};
    assert_int_equal(tf_load("bone", 0, 1, &tf, &err), -1);
    assert_string_equal(err.msg, want);
    char list[512];
    assert_string_equal(tf_preset_list(list, sizeof list), strchr(want, ';') + 11);
    /* Cut short, the list still ends in a NUL. */
    assert_int_equal(strlen(tf_preset_list(list, 6)), 5);
}

static int setup_args_path(void **state) {
    (void)state;
    const char *tmp = getenv("TMPDIR");
    snprintf(g_args_path, sizeof g_args_path, "%s/test_options_%d.args", tmp ? tmp : "/tmp",
             (int)getpid());
    write_text(g_args_path, "--view 10,20\n");
    return 0;
}

static int remove_args_path(void **state) {
    (void)state;
    unlink(g_args_path);
    return 0;
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_defaults),         cmocka_unit_test(test_every_flag),
        cmocka_unit_test(test_bad_flags),        cmocka_unit_test(test_no_volume),
        cmocka_unit_test(test_table_every_flag), cmocka_unit_test(test_help_from_table),
        cmocka_unit_test(test_equals_form),      cmocka_unit_test(test_refused_combinations),
        cmocka_unit_test(test_up_along_view),    cmocka_unit_test(test_output_names),
        cmocka_unit_test(test_foreign_volumes),  cmocka_unit_test(test_args_file),
        cmocka_unit_test(test_unknown_tf_name),  cmocka_unit_test(test_serve),
        cmocka_unit_test(test_gradients),        cmocka_unit_test(test_classification),
        cmocka_unit_test(test_read_mode),        cmocka_unit_test(test_geometry),
    };
    return cmocka_run_group_tests(tests, setup_args_path, remove_args_path);
}
