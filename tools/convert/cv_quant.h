/* Value conversion to the output type: a linear window LO..HI onto the
 * integer range (clamped, rounded to nearest), or unchanged values where the
 * source type fits the output type. */
#ifndef CV_QUANT_H
#define CV_QUANT_H

#include "cv_volume.h"

/* The automatic window: these percentiles of the finite values. */
#define CV_AUTO_PERCENT_LO 0.5
#define CV_AUTO_PERCENT_HI 99.5

typedef enum {
    CV_WINDOW_DEFAULT, /* choose: unit range, fits, or percentiles */
    CV_WINDOW_VALUES,  /* the given LO,HI */
    CV_WINDOW_AUTO     /* percentiles even where the type would fit */
} cv_window_mode;

typedef struct {
    cv_window_mode mode;
    double lo, hi;
} cv_window;

/* Percentiles p_lo and p_hi (in percent) of the finite values, linearly
 * interpolated between order statistics (numpy's default). Fails when no
 * value is finite. */
int cv_percentiles(const float *data, size_t n, double p_lo, double p_hi, double *lo, double *hi,
                   ivr_err *err);

/* q = round(clamp((v - lo) / (hi - lo), 0, 1) * top); NaN becomes 0. */
float cv_window_value(float v, double lo, double hi, double top);

/* Converts the voxels to type `out` (U8, U16, I16 or F32) with `win`; for a
 * float output a window maps LO..HI to 0..1. Reports the window applied
 * (applied[0] >= applied[1] when none). */
int cv_convert(cv_volume *vol, cv_type out, const cv_window *win, double applied[2], ivr_err *err);

/* cv_convert in parts, for a volume converted slab by slab (cv_stream.h). */
/* The window for values of vol's type and unit_range (its voxels unread):
 * 0 with w final (w[0] >= w[1]: none), 1 when it is the percentile window,
 * which needs the values (cv_percentiles, falling back to 0 and 100 when
 * the percentiles are equal). */
int cv_window_plan(const cv_volume *vol, cv_type out, const cv_window *win, double w[2]);
/* Refuses an output type that is not written, or a window onto int16
 * (applied may be NULL: the type alone). */
int cv_convert_check(cv_type out, const double applied[2], ivr_err *err);
/* The per-voxel step: n values to type `out` under the applied window. */
void cv_convert_values(float *data, size_t n, cv_type out, const double applied[2]);

#endif
