/* Exact order statistics of values seen in passes, for the percentile
 * window of a volume read slab by slab (cv_stream.h): a first pass counts
 * the values by the high 16 bits of an order-keeping 32-bit key, a second
 * counts, within the few bins that hold the wanted ranks, the low 16 bits,
 * which pins each wanted value exactly. The percentiles equal those
 * cv_percentiles finds by selection on the whole volume. */
#ifndef CV_ORDER_H
#define CV_ORDER_H

#include <stddef.h>
#include <stdint.h>

#include "base/error.h"

#define CV_ORDER_BINS 65536
#define CV_ORDER_RANKS 6

typedef struct {
    unsigned long long count; /* finite values of the first pass (cv_order_plan) */
    unsigned long long *coarse, *coarse2;
    int nranks;
    unsigned long long rank[CV_ORDER_RANKS];
    unsigned long long rank_in_bin[CV_ORDER_RANKS];
    int bin[CV_ORDER_RANKS]; /* coarse bin of each rank */
    int slot_of_rank[CV_ORDER_RANKS];
    int nslots; /* distinct bins counted in the second pass */
    int slot_bin[CV_ORDER_RANKS];
    unsigned long long *fine[CV_ORDER_RANKS];
    int16_t *slot_of_bin; /* CV_ORDER_BINS entries: -1 or a slot */
    double p_lo, p_hi;
} cv_order;

int cv_order_init(cv_order *o, double p_lo, double p_hi, ivr_err *err);
void cv_order_free(cv_order *o);
/* First pass: every value (NaN and infinities are left out). */
void cv_order_count(cv_order *o, const float *v, size_t n);
/* The same for n copies of one value (a histogram of 8- or 16-bit codes). */
void cv_order_count_n(cv_order *o, float v, unsigned long long n);
/* Between the passes: picks the ranks the percentiles (and the full range,
 * their fallback) need. Fails when no value was finite. */
int cv_order_plan(cv_order *o, ivr_err *err);
/* Second pass: the same values again. */
void cv_order_refine(cv_order *o, const float *v, size_t n);
void cv_order_refine_n(cv_order *o, float v, unsigned long long n);
/* The window: the percentiles p_lo and p_hi, or the minimum and maximum
 * when they are equal (as cv_convert chooses). */
void cv_order_window(const cv_order *o, double w[2]);

#endif
