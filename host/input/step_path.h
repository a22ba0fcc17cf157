/* The names of a time series' steps (docs/design.md: Time series): a
 * printf-style pattern with one integer conversion, `run_%04d.nrrd`, and the
 * steps `A:B[:STRIDE]` it is expanded for. Pure: neither MPI nor OpenCL, so
 * that ivr-convert, which writes a series, names its files the same way. */
#ifndef IVR_STEP_PATH_H
#define IVR_STEP_PATH_H

#include <stddef.h>

#include "base/error.h"

/* Steps first, first + stride, ... up to last (inclusive). */
typedef struct {
    long first, last, stride;
} step_range;

/* The most steps a range may have. */
#define STEP_MAX_COUNT 1000000L

/* "A:B" or "A:B:STRIDE": 0 <= A <= B <= INT_MAX, STRIDE >= 1, at most
 * STEP_MAX_COUNT steps; fails naming `flag` and the text. */
int step_range_parse(const char *flag, const char *text, step_range *range, ivr_err *err);

/* Steps in the range. */
long step_range_count(const step_range *range);

/* The k-th step of the range (0-based). */
long step_range_at(const step_range *range, long k);

/* A pattern holds exactly one conversion %d, %i or %u, with optional flags
 * (0 - + space) and width (no precision, no length modifier); %% is a
 * literal percent sign. Fails naming the pattern. */
int step_pattern_check(const char *pattern, ivr_err *err);

/* Non-zero when text holds a conversion at all (a '%' that is not %%). */
int step_pattern_has_conversion(const char *text);

/* The pattern (checked) with step n, into out; -1 when it does not fit. */
int step_pattern_format(const char *pattern, long n, char *out, size_t len);

#endif
