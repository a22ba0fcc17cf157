/* ivr-convert's command line, parsed into plain values (no I/O), so the
 * rules are testable: see cv_options_usage for what each flag means. */
#ifndef CV_OPTIONS_H
#define CV_OPTIONS_H

#include <stdio.h>

#include "cv_orient.h"
#include "cv_quant.h"
#include "cv_read.h"

typedef struct {
    const char *input;  /* NULL with --generate */
    const char *output; /* NULL only with --info */
    int help, info, detached;
    int generate; /* --generate NAME:SIZE given */
    char generator[64];
    int gen_dims[3];
    int gen_steps; /* NAME:SIZE:STEPS: a series of STEPS volumes, OUTPUT a pattern; else 0 */
    int raw;       /* --dims given: INPUT is headerless raw */
    cv_raw_params raw_params;
    cv_read_choice choice; /* --volume, --array */
    int has_type;          /* --type given (raw: the file's type) */
    int has_out_type;      /* an output type was chosen (--type or --out-type) */
    cv_type out_type;
    cv_window window;
    int has_crop, crop[6];
    int has_resample, resample[3];
    int has_permute, permute[3];
    int flip[3];        /* 1: mirror that axis (a repeated --flip cancels) */
    cv_oblique oblique; /* --oblique: what to do with an oblique input */
    int has_spacing;
    double spacing[3];
    int has_origin;
    double origin[3];
    int has_fill; /* --fill VALUE: voxels equal to it become NaN (missing) */
    double fill;
} cv_options;

int cv_options_parse(int argc, char **argv, cv_options *opt, ivr_err *err);
void cv_options_usage(FILE *out);

#endif
