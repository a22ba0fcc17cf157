/* The value range's pure parts: the --range request and percentiles of a
 * histogram (range.h). The collective scan of the file is load_range. */
#include "range.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

static int range_number(const char *text, const char *end, double *out) {
    char *stop;
    errno = 0;
    *out = strtod(text, &stop);
    return stop != text && stop == end && !errno && isfinite(*out) ? 0 : -1;
}

int range_parse(const char *text, range_request *req, ivr_err *err) {
    if (!strcmp(text, "auto") || !strcmp(text, "full")) {
        *req = (range_request){text[0] == 'a' ? RANGE_AUTO : RANGE_FULL, 0, 0};
        return 0;
    }
    const char *comma = strchr(text, ',');
    double lo, hi;
    if (!comma || range_number(text, comma, &lo) ||
        range_number(comma + 1, comma + 1 + strlen(comma + 1), &hi))
        return ivr_fail(err, "--range: '%s' is not auto, full or LO,HI", text);
    if (!(hi > lo))
        return ivr_fail(err, "--range: %g,%g is empty (LO must be below HI)", lo, hi);
    *req = (range_request){RANGE_FIXED, lo, hi};
    return 0;
}

double range_percentile(const uint64_t *bins, int nbins, double lo, double width, double p) {
    uint64_t total = 0;
    for (int b = 0; b < nbins; b++)
        total += bins[b];
    if (total == 0)
        return lo;
    double want = p / 100.0 * (double)total, seen = 0;
    for (int b = 0; b < nbins; b++) {
        double next = seen + (double)bins[b];
        if (bins[b] && next >= want)
            return lo + width * (b + (want - seen) / (double)bins[b]);
        seen = next;
    }
    return lo + width * nbins;
}
