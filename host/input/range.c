/* The value range's pure parts: the --range request and percentiles of a
 * histogram (range.h). The collective scan of the file is load_range. */
#include "input/range.h"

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
        req->mode = text[0] == 'a' ? RANGE_AUTO : RANGE_FULL, req->lo = 0, req->hi = 0;
        return 0;
    }
    const char *comma = strchr(text, ',');
    double lo, hi;
    if (!comma || range_number(text, comma, &lo) ||
        range_number(comma + 1, comma + 1 + strlen(comma + 1), &hi))
        return ivr_fail(err, "--range: '%s' is not auto, full or LO,HI", text);
    if (!(hi > lo))
        return ivr_fail(err, "--range: %g,%g is empty (LO must be below HI)", lo, hi);
    req->mode = RANGE_FIXED, req->lo = lo, req->hi = hi;
    return 0;
}

int range_parse_fill(const char *text, range_request *req, ivr_err *err) {
    double v;
    if (range_number(text, text + strlen(text), &v))
        return ivr_fail(err, "--fill: '%s' is not a finite number (NaN is always missing)", text);
    req->has_fill = 1, req->fill = v;
    return 0;
}

int range_looks_like_fill(const range_request *req, const range_result *r, int side) {
    static const double sentinels[] = {-999, -9999, -99999, -32768, -32767};
    if (req->mode != RANGE_AUTO || r->counted == 0)
        return 0;
    double v = side ? r->hi : r->lo, extreme = side ? r->max : r->min;
    uint64_t at = side ? r->at_max : r->at_min;
    if (v != extreme || (double)at < RANGE_FILL_SHARE * (double)r->counted)
        return 0;
    int sentinel = fabs(v) >= 1e20;
    for (size_t i = 0; i < sizeof sentinels / sizeof sentinels[0]; i++)
        sentinel |= v == sentinels[i];
    return sentinel;
}

int range_order_bin(const uint64_t *bins, int nbins, uint64_t j, uint64_t *below) {
    uint64_t seen = 0;
    for (int b = 0; b < nbins; b++) {
        if (j < seen + bins[b]) {
            *below = seen;
            return b;
        }
        seen += bins[b];
    }
    *below = seen - (nbins ? bins[nbins - 1] : 0);
    return nbins - 1;
}

static uint64_t range_total(const uint64_t *bins, int nbins) {
    uint64_t n = 0;
    for (int b = 0; b < nbins; b++)
        n += bins[b];
    return n;
}

/* The order statistics position p/100 (n - 1) falls between: k, and k + 1
 * when it lies strictly between two; returns how many (1 or 2). */
static int range_order_pair(uint64_t n, double p, uint64_t k[2], double *frac) {
    double pos = p / 100.0 * (double)(n - 1);
    k[0] = (uint64_t)floor(pos);
    k[1] = k[0] + 1;
    *frac = pos - (double)k[0];
    return k[0] + 1 >= n || pos == (double)k[0] ? 1 : 2;
}

int range_refine_targets(const uint64_t *bins, int nbins, int targets[RANGE_REFINE_BINS]) {
    uint64_t n = range_total(bins, nbins), k[2], below;
    int count = 0;
    double frac;
    if (n == 0)
        return 0;
    const double ps[2] = {RANGE_AUTO_LO, RANGE_AUTO_HI};
    for (int q = 0; q < 2; q++) {
        int m = range_order_pair(n, ps[q], k, &frac);
        for (int t = 0; t < m; t++) {
            int b = range_order_bin(bins, nbins, k[t], &below), seen = 0;
            for (int u = 0; u < count; u++)
                seen |= targets[u] == b;
            if (!seen)
                targets[count++] = b;
        }
    }
    for (int u = 1; u < count; u++) /* ascending: at most 4, insertion */
        for (int v = u; v > 0 && targets[v - 1] > targets[v]; v--) {
            int x = targets[v];
            targets[v] = targets[v - 1], targets[v - 1] = x;
        }
    return count;
}

uint32_t range_key(float x) {
    uint32_t u;
    memcpy(&u, &x, sizeof u);
    return u & 0x80000000u ? ~u : u | 0x80000000u;
}

float range_unkey(uint32_t key) {
    uint32_t u = key & 0x80000000u ? key & 0x7fffffffu : ~key;
    float x;
    memcpy(&x, &u, sizeof x);
    return x;
}

/* Order statistic j: its key's top bits from bins, low bits from sub. */
static double range_keyed_value(const uint64_t *bins, const int *targets, uint64_t *const *sub,
                                int ntargets, uint64_t j) {
    uint64_t below, below_sub;
    int b = range_order_bin(bins, RANGE_FLOAT_BINS, j, &below);
    for (int t = 0; t < ntargets; t++)
        if (targets[t] == b) {
            int s = range_order_bin(sub[t], RANGE_FLOAT_BINS, j - below, &below_sub);
            return range_unkey((uint32_t)b << 16 | (uint32_t)s);
        }
    return range_unkey((uint32_t)b << 16); /* not refined: the bin's first key */
}

double range_percentile_keyed(const uint64_t *bins, const int *targets, uint64_t *const *sub,
                              int ntargets, double p) {
    uint64_t n = range_total(bins, RANGE_FLOAT_BINS), k[2];
    double frac;
    if (n == 0)
        return 0;
    int m = range_order_pair(n, p, k, &frac);
    double v0 = range_keyed_value(bins, targets, sub, ntargets, k[0]);
    if (m == 1)
        return v0;
    double v1 = range_keyed_value(bins, targets, sub, ntargets, k[1]);
    return v0 + frac * (v1 - v0);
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

/* AUTO's percentiles clamped to min..max, kept when they differ. */
static void range_take(range_result *r, double lo, double hi) {
    lo = range_clamp(lo, r->min, r->max), hi = range_clamp(hi, r->min, r->max);
    if (hi > lo)
        r->lo = lo, r->hi = hi;
}

void range_choose_keyed(const range_request *req, const uint64_t *bins, const int *targets,
                        uint64_t *const *sub, int ntargets, range_result *r) {
    r->lo = r->min, r->hi = r->max;
    if (req->mode == RANGE_AUTO)
        range_take(r, range_percentile_keyed(bins, targets, sub, ntargets, RANGE_AUTO_LO),
                   range_percentile_keyed(bins, targets, sub, ntargets, RANGE_AUTO_HI));
    if (!(r->hi > r->lo))
        r->hi = r->lo + 1;
}

void range_choose(const range_request *req, const uint64_t *bins, int nbins, double base,
                  double width, double centre, range_result *r) {
    r->lo = r->min, r->hi = r->max;
    if (req->mode == RANGE_FIXED) {
        r->lo = req->lo, r->hi = req->hi;
    } else if (req->mode == RANGE_AUTO && bins) {
        range_take(r, range_percentile(bins, nbins, base, width, centre, RANGE_AUTO_LO),
                   range_percentile(bins, nbins, base, width, centre, RANGE_AUTO_HI));
    }
    if (!(r->hi > r->lo))
        r->hi = r->lo + 1;
}
