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

/* ---- the auto transfer function's marks (range_marks_of) ---- */

/* The binomial [1 4 6 4 1] / 16 smoothing, zero beyond the ends: a noisy
 * flank then has no spurious valleys. */
static void range_smooth(const double *h, int n, double *s) {
    static const double w[5] = {1, 4, 6, 4, 1};
    for (int b = 0; b < n; b++) {
        s[b] = 0;
        for (int k = -2; k <= 2; k++)
            s[b] += b + k >= 0 && b + k < n ? w[k + 2] * h[b + k] / 16 : 0;
    }
}

/* From the peak m in direction d: the first bin after which the count
 * rises while below half the peak (*found = 1), or the last bin of a..z. */
static int range_valley(const double *s, int a, int z, int m, int d, int *found) {
    int c = m;
    *found = 0;
    for (; c + d >= a && c + d <= z; c += d)
        if (s[c + d] > s[c] && s[c] < s[m] / 2) {
            *found = 1;
            break;
        }
    return c;
}

static double range_mass(const double *h, int from, int to) {
    double n = 0;
    for (int b = from; b <= to; b++)
        n += h[b];
    return n;
}

/* The foreground bins f0..f1 of the populated a..z: the background peak
 * and all beyond it left out where there is one (range.h). */
static range_background range_split(const double *h, int a, int z, int *f0, int *f1) {
    double s[RANGE_COARSE_BINS];
    range_smooth(h, z + 1, s);
    int m = a, low, high;
    for (int b = a; b <= z; b++)
        m = s[b] > s[m] ? b : m;
    int p0 = range_valley(s, a, z, m, -1, &low), p1 = range_valley(s, a, z, m, 1, &high);
    double below = range_mass(h, a, p0 - 1), above = range_mass(h, p1 + 1, z);
    *f0 = a, *f1 = z;
    if (high && below < RANGE_END_SHARE * above) {
        *f0 = p1 + 1;
        return RANGE_BG_LOW;
    }
    if (low && above < RANGE_END_SHARE * below) {
        *f1 = p0 - 1;
        return RANGE_BG_HIGH;
    }
    return RANGE_BG_NONE;
}

/* The value below which share t of bins f0..f1's total lies. */
static double range_quantile(const double *h, int f0, int f1, double base, double width, double t) {
    double seen = 0;
    for (int b = f0; b <= f1; b++) {
        if (h[b] > 0 && seen + h[b] >= t)
            return base + width * (b + (t - seen) / h[b]);
        seen += h[b];
    }
    return base + width * (f1 + 1);
}

void range_marks_of(const double *bins, int n, double base, double width, range_marks *out) {
    static const double percents[RANGE_MARKS] = RANGE_MARK_PERCENTS;
    int a = 0, z = n - 1;
    while (a < n && !(bins[a] > 0))
        a++;
    while (z > a && !(bins[z] > 0))
        z--;
    memset(out, 0, sizeof *out);
    if (a >= n) { /* nothing counted: even marks */
        for (int k = 0; k < RANGE_MARKS; k++)
            out->at[k] = base + width * n * k / (RANGE_MARKS - 1);
        return;
    }
    int f0, f1;
    out->background = range_split(bins, a, z, &f0, &f1);
    if (out->background != RANGE_BG_NONE)
        out->edge = base + width * (out->background == RANGE_BG_LOW ? f0 : f1 + 1);
    double fore = range_mass(bins, f0, f1);
    out->foreground = fore / range_mass(bins, a, z);
    for (int k = 0; k < RANGE_MARKS; k++)
        out->at[k] = range_quantile(bins, f0, f1, base, width, percents[k] / 100 * fore);
}

int range_coarse_integer(const uint64_t *bins, int nbins, double first, double lo, double hi,
                         double coarse[RANGE_COARSE_BINS], double *base, double *width) {
    double l = floor(lo), h = ceil(hi);
    double w = ceil((h - l + 1) / RANGE_COARSE_BINS);
    int n = (int)ceil((h - l + 1) / w);
    for (int b = 0; b < n; b++)
        coarse[b] = 0;
    for (int v = 0; v < nbins; v++) {
        if (!bins[v])
            continue;
        double c = floor((first + v - l) / w);
        coarse[c < 0 ? 0 : c > n - 1 ? n - 1 : (int)c] += (double)bins[v];
    }
    *base = l - 0.5, *width = w;
    return n;
}

/* Adds count spread evenly over coarse positions u0..u1 (clamped to 0..n). */
static void range_spread(double *coarse, int n, double u0, double u1, double count) {
    u0 = range_clamp(u0, 0, n), u1 = range_clamp(u1, 0, n);
    int b0 = (int)floor(u0), b1 = (int)floor(u1);
    b0 = b0 > n - 1 ? n - 1 : b0, b1 = b1 > n - 1 ? n - 1 : b1;
    if (b0 == b1 || !(u1 > u0)) {
        coarse[b0] += count;
        return;
    }
    for (int b = b0; b <= b1; b++) {
        double from = b > u0 ? b : u0, to = b + 1 < u1 ? b + 1 : u1;
        coarse[b] += to > from ? count * (to - from) / (u1 - u0) : 0;
    }
}

int range_coarse_keyed(const uint64_t *bins, double lo, double hi, double coarse[RANGE_COARSE_BINS],
                       double *base, double *width) {
    const int n = RANGE_COARSE_BINS;
    double w = (hi - lo) / n;
    for (int b = 0; b < n; b++)
        coarse[b] = 0;
    for (int k = 0; k < RANGE_FLOAT_BINS; k++) {
        if (!bins[k])
            continue;
        double x0 = range_unkey((uint32_t)k << 16), x1 = range_unkey((uint32_t)k << 16 | 0xffffu);
        range_spread(coarse, n, (x0 - lo) / w, (x1 - lo) / w, (double)bins[k]);
    }
    *base = lo, *width = w;
    return n;
}
