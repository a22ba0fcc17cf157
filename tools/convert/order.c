#include "cv_order.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* An unsigned key in the order of the floats (-0 and +0 are one value). */
static inline uint32_t order_key(float v) {
    uint32_t bits;
    memcpy(&bits, &v, sizeof bits);
    bits = bits == 0x80000000u ? 0 : bits;
    /* negative: all bits flipped; positive: the sign bit set */
    return bits ^ ((uint32_t) - (int32_t)(bits >> 31) | 0x80000000u);
}

static float order_value(uint32_t key) {
    uint32_t bits = key & 0x80000000u ? key & 0x7fffffffu : ~key;
    float v;
    memcpy(&v, &bits, sizeof v);
    return v;
}

int cv_order_init(cv_order *o, double p_lo, double p_hi, ivr_err *err) {
    memset(o, 0, sizeof *o);
    o->p_lo = p_lo;
    o->p_hi = p_hi;
    o->coarse = calloc(CV_ORDER_BINS, sizeof *o->coarse);
    o->coarse2 = calloc(CV_ORDER_BINS, sizeof *o->coarse2);
    o->slot_of_bin = malloc(CV_ORDER_BINS * sizeof *o->slot_of_bin);
    if (!o->coarse || !o->coarse2 || !o->slot_of_bin) {
        cv_order_free(o);
        return ivr_fail(err, "out of memory for the percentile window");
    }
    memset(o->slot_of_bin, 0xff, CV_ORDER_BINS * sizeof *o->slot_of_bin);
    return 0;
}

void cv_order_free(cv_order *o) {
    free(o->coarse);
    free(o->coarse2);
    free(o->slot_of_bin);
    for (int i = 0; i < CV_ORDER_RANKS; i++)
        free(o->fine[i]);
    memset(o, 0, sizeof *o);
}

/* Keys of NaN and the infinities fall in bins no finite value shares:
 * 0x0000..0x007f (negative) and 0xff80..0xffff (positive). */
#define ORDER_FINITE_FIRST 0x0080
#define ORDER_FINITE_LAST 0xff7f

/* Every value counted, non-finite ones in their own bins (dropped by
 * cv_order_plan): no test a voxel. Two interleaved histograms keep runs of
 * equal values from waiting on each other's increments. */
void cv_order_count(cv_order *o, const float *v, size_t n) {
    unsigned long long *a = o->coarse, *b = o->coarse2;
    size_t i = 0;
    for (; i + 1 < n; i += 2) {
        a[order_key(v[i]) >> 16]++;
        b[order_key(v[i + 1]) >> 16]++;
    }
    if (i < n)
        a[order_key(v[i]) >> 16]++;
}

void cv_order_count_n(cv_order *o, float v, unsigned long long n) {
    o->coarse[order_key(v) >> 16] += n;
}

/* Rank k and k+1 of percentile p, as cv_percentiles interpolates them. */
static void order_want(cv_order *o, double p) {
    double pos = p / 100.0 * (double)(o->count - 1);
    unsigned long long k = (unsigned long long)floor(pos);
    o->rank[o->nranks++] = k;
    o->rank[o->nranks++] = k + 1 < o->count ? k + 1 : k;
}

/* Which coarse bin holds each rank, and which bins need a second look. */
static int order_locate(cv_order *o, ivr_err *err) {
    for (int r = 0; r < o->nranks; r++) {
        unsigned long long below = 0;
        int b = 0;
        while (below + o->coarse[b] <= o->rank[r])
            below += o->coarse[b++];
        o->bin[r] = b;
        o->rank_in_bin[r] = o->rank[r] - below;
        if (o->slot_of_bin[b] < 0) {
            o->fine[o->nslots] = calloc(CV_ORDER_BINS, sizeof *o->fine[0]);
            if (!o->fine[o->nslots])
                return ivr_fail(err, "out of memory for the percentile window");
            o->slot_bin[o->nslots] = b;
            o->slot_of_bin[b] = (int16_t)o->nslots++;
        }
        o->slot_of_rank[r] = o->slot_of_bin[b];
    }
    return 0;
}

int cv_order_plan(cv_order *o, ivr_err *err) {
    o->count = 0;
    for (int b = 0; b < CV_ORDER_BINS; b++) {
        o->coarse[b] += o->coarse2[b];
        if (b < ORDER_FINITE_FIRST || b > ORDER_FINITE_LAST)
            o->coarse[b] = 0;
        o->count += o->coarse[b];
    }
    if (o->count == 0)
        return ivr_fail(err, "no finite values to choose a window from");
    order_want(o, o->p_lo);
    order_want(o, o->p_hi);
    o->rank[o->nranks++] = 0;
    o->rank[o->nranks++] = o->count - 1;
    return order_locate(o, err);
}

/* Non-finite values need no test: their bins have no slot. */
void cv_order_refine(cv_order *o, const float *v, size_t n) {
    for (size_t i = 0; i < n; i++) {
        uint32_t key = order_key(v[i]);
        int slot = o->slot_of_bin[key >> 16];
        if (slot >= 0)
            o->fine[slot][key & 0xffffu]++;
    }
}

void cv_order_refine_n(cv_order *o, float v, unsigned long long n) {
    uint32_t key = order_key(v);
    int slot = o->slot_of_bin[key >> 16];
    if (slot >= 0)
        o->fine[slot][key & 0xffffu] += n;
}

/* The value of wanted rank r. */
static float order_rank_value(const cv_order *o, int r) {
    const unsigned long long *fine = o->fine[o->slot_of_rank[r]];
    unsigned long long below = 0;
    uint32_t low = 0;
    while (below + fine[low] <= o->rank_in_bin[r])
        below += fine[low++];
    return order_value(((uint32_t)o->bin[r] << 16) | low);
}

/* cv_percentiles' interpolation between ranks k and k+1 (wanted r, r+1). */
static double order_percentile(const cv_order *o, int r, double p) {
    double pos = p / 100.0 * (double)(o->count - 1);
    unsigned long long k = o->rank[r];
    double v0 = order_rank_value(o, r);
    if (k + 1 >= o->count || pos == (double)k)
        return v0;
    float v1 = order_rank_value(o, r + 1);
    return v0 + (pos - (double)k) * (v1 - v0);
}

void cv_order_window(const cv_order *o, double w[2]) {
    w[0] = order_percentile(o, 0, o->p_lo);
    w[1] = order_percentile(o, 2, o->p_hi);
    if (w[0] >= w[1]) { /* most values equal: the full range, as cv_convert */
        w[0] = order_rank_value(o, 4);
        w[1] = order_rank_value(o, 5);
    }
}
