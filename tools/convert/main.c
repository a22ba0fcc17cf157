/* ivr-convert: reads a volume (or generates one), applies the requested
 * operations and writes the raw NRRD ivr renders. Every failure ends here
 * as one message on stderr and a non-zero exit; nothing partial is left. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "cv_generate.h"
#include "cv_info.h"
#include "cv_note.h"
#include "cv_ops.h"
#include "cv_options.h"
#include "cv_orient.h"
#include "cv_quant.h"
#include "cv_read.h"
#include "cv_stream.h"
#include "cv_write.h"
#include "input/step_path.h"

static int convert_load(const cv_options *opt, int step, cv_volume *vol, ivr_err *err) {
    if (opt->generate)
        return cv_generate_step(opt->generator, opt->gen_dims, step,
                                opt->gen_steps ? opt->gen_steps : 1, vol, err);
    if (cv_read_chosen(opt->input, opt->raw ? &opt->raw_params : NULL, &opt->choice, vol, err) != 0)
        return -1;
    if (cv_orient(vol, opt->oblique, err) != 0)
        return ivr_fail_prefix(err, "%s", opt->input);
    return 0;
}

/* On the reoriented volume: --spacing/--origin, crop, permute, flip,
 * resample, in that order. */
static int convert_operate(const cv_options *opt, cv_volume *vol, ivr_err *err) {
    if (opt->has_spacing)
        memcpy(vol->spacing, opt->spacing, sizeof vol->spacing);
    if (opt->has_origin)
        memcpy(vol->origin, opt->origin, sizeof vol->origin);
    if (opt->has_crop && cv_crop(vol, opt->crop, err) != 0)
        return -1;
    if (opt->has_permute && cv_permute(vol, opt->permute, err) != 0)
        return -1;
    for (int a = 0; a < 3; a++)
        if (opt->flip[a])
            cv_flip(vol, a);
    if (opt->has_resample && cv_resample(vol, opt->resample, err) != 0)
        return -1;
    return 0;
}

/* --fill: voxels equal to the fill value (as float holds it) become NaN;
 * returns how many voxels are missing (NaN) now. */
static size_t convert_mark_fill(const cv_options *opt, cv_volume *vol) {
    size_t n = cv_voxel_count(vol->dims, 1), missing = 0;
    float fill = (float)opt->fill;
    for (size_t i = 0; i < n; i++) {
        if (opt->has_fill && vol->data[i] == fill)
            vol->data[i] = NAN;
        missing += isnan(vol->data[i]) != 0;
    }
    return missing;
}

/* One volume (step `step` of a generated series) to `output`: slab by slab
 * where it can (cv_stream.h), else read whole; never over the input. */
static int convert_one(const cv_options *opt, int step, const char *output, cv_volume *vol,
                       ivr_err *err) {
    cv_stream_plan plan;
    int streams = opt->info ? 0 : cv_stream_prepare(opt, output, &plan, err);
    if (streams != 0)
        return streams < 0 ? -1 : cv_stream_convert(opt, &plan, output, err);
    if (!opt->info && cv_write_refuse_input(output, 1, opt->detached, opt->input, err) != 0)
        return -1;
    if (convert_load(opt, step, vol, err) != 0)
        return -1;
    size_t missing = convert_mark_fill(opt, vol);
    if (convert_operate(opt, vol, err) != 0)
        return -1;
    double win[2];
    if (cv_convert(vol, cv_output_type(opt, vol), &opt->window, win, err) != 0)
        return -1;
    const char *name = opt->input ? opt->input : opt->generator;
    if (opt->info) {
        cv_stats st;
        cv_stats_compute(vol, &st);
        cv_info_print(stdout, name, vol, &st);
        if (win[0] < win[1])
            printf("window:  %.9g %.9g (applied)\n", win[0], win[1]);
        return 0;
    }
    if (cv_write_nrrd(output, vol, opt->detached, err) != 0)
        return -1;
    printf("%s: %dx%dx%d %s", output, vol->dims[0], vol->dims[1], vol->dims[2],
           cv_type_name(vol->type));
    if (win[0] < win[1])
        printf(", window %.9g..%.9g", win[0], win[1]);
    if (missing)
        printf(", %zu missing voxels (NaN%s) %s", missing, opt->has_fill ? " or --fill" : "",
               cv_type_is_integer(vol->type) ? "written as 0: --type float keeps them NaN"
                                             : "written as NaN");
    printf("\n");
    return 0;
}

/* A single volume, or every step of a generated series (OUTPUT a pattern,
 * step_path.h), each file written whole before the next. */
static int convert_run(const cv_options *opt, cv_volume *vol, ivr_err *err) {
    if (!opt->gen_steps)
        return convert_one(opt, 0, opt->output, vol, err);
    for (int t = 0; t < opt->gen_steps; t++) {
        char path[4096];
        if (step_pattern_format(opt->output, t, path, sizeof path) != 0)
            return ivr_fail(err, "%s: step %d makes too long a path", opt->output, t);
        cv_volume_free(vol);
        if (convert_one(opt, t, path, vol, err) != 0)
            return -1;
    }
    return 0;
}

int main(int argc, char **argv) {
    cv_options opt;
    ivr_err err = {0};
    if (cv_options_parse(argc, argv, &opt, &err) != 0) {
        fprintf(stderr, "ivr-convert: %s\n", err.msg);
        return 2;
    }
    if (opt.help) {
        cv_options_usage(stdout);
        return 0;
    }
    cv_volume vol;
    cv_volume_init(&vol);
    int rc = convert_run(&opt, &vol, &err);
    cv_volume_free(&vol);
    if (rc != 0) {
        fprintf(stderr, "ivr-convert: %s\n", err.msg);
        return 1;
    }
    cv_note_flush(stderr);
    return 0;
}
