/* Conversion slab by slab (docs/formats.md, "Memory"): when the input has a
 * slab source (cv_slab.h) and no operation needs the whole volume (crop,
 * permute, flip, resample, --info), the voxels go from the input to the
 * output one slab at a time: the percentile window first counts the values
 * (cv_order.h), then the slabs are converted and written. The files are
 * byte for byte those of the whole-volume path. A raw dump written to a
 * detached header with its voxels unchanged is named in place instead. */
#ifndef CV_STREAM_H
#define CV_STREAM_H

#include "cv_options.h"
#include "cv_slab.h"

typedef struct {
    cv_slab_source src;
    int in_place; /* a raw dump, voxels unchanged, to a detached header */
} cv_stream_plan;

/* 1 with plan filled when opt's conversion to output streams (or is in
 * place, even where IVR_CONVERT_SLAB_PLANES=0 forces the whole volume), 0
 * when the volume must be read whole, -1 on a bad input or an output that
 * would overwrite the input (the message names it). */
int cv_stream_prepare(const cv_options *opt, const char *output, cv_stream_plan *plan,
                      ivr_err *err);

/* Converts plan's source to output as opt asks and prints the one-line
 * summary the whole-volume path prints. */
int cv_stream_convert(const cv_options *opt, const cv_stream_plan *plan, const char *output,
                      ivr_err *err);

/* The output type for values of vol's type: --type/--out-type, else uint8
 * under a window, else cv_type_natural_output. */
cv_type cv_output_type(const cv_options *opt, const cv_volume *vol);

#endif
