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

/* The value of order statistic j (0-based) of the histogram. */
static double range_order_value(const uint64_t *bins, int nbins, double lo, double width,
                                double centre, uint64_t j) {
    uint64_t seen = 0;
    for (int b = 0; b < nbins; b++) {
        seen += bins[b];
        if (j < seen)
            return lo + width * (b + centre);
    }
    return lo + width * (nbins - 1 + centre);
}

double range_percentile(const uint64_t *bins, int nbins, double lo, double width, double centre,
                        double p) {
    uint64_t n = 0;
    for (int b = 0; b < nbins; b++)
        n += bins[b];
    if (n == 0)
        return lo;
    double pos = p / 100.0 * (double)(n - 1);
    uint64_t k = (uint64_t)floor(pos);
    double v0 = range_order_value(bins, nbins, lo, width, centre, k);
    if (k + 1 >= n || pos == (double)k)
        return v0;
    double v1 = range_order_value(bins, nbins, lo, width, centre, k + 1);
    return v0 + (pos - (double)k) * (v1 - v0);
}

static double range_clamp(double v, double lo, double hi) {
    return v < lo ? lo : v > hi ? hi : v;
}

void range_choose(const range_request *req, const uint64_t *bins, int nbins, double base,
                  double width, double centre, range_result *r) {
    r->lo = r->min, r->hi = r->max;
    if (req->mode == RANGE_FIXED) {
        r->lo = req->lo, r->hi = req->hi;
    } else if (req->mode == RANGE_AUTO && bins) {
        double lo = range_percentile(bins, nbins, base, width, centre, RANGE_AUTO_LO);
        double hi = range_percentile(bins, nbins, base, width, centre, RANGE_AUTO_HI);
        lo = range_clamp(lo, r->min, r->max), hi = range_clamp(hi, r->min, r->max);
        if (hi > lo)
            r->lo = lo, r->hi = hi;
    }
    if (!(r->hi > r->lo))
        r->hi = r->lo + 1;
}
