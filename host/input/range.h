/* The value range that transfer-function presets and ParaView maps stretch
 * over (docs/design.md: Transfer functions, Value range). It is a property
 * of the source file, never of a member's filtered lattice: the tent filter
 * pulls outliers in by a different amount at every interleaving factor, so
 * a range taken after filtering would shift the colours with i. Every rank
 * reads a disjoint share of the file's voxels once (two passes for a
 * percentile range of float data), so the range is the same for every N and
 * i by construction. This header is pure (no MPI): the collective scan is
 * load_range in load.h, which feeds the accumulators below. */
#ifndef IVR_RANGE_H
#define IVR_RANGE_H

#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "base/error.h"
#include "input/volume.h"

/* --range auto|full|LO,HI. AUTO (the default) is the robust window: the
 * RANGE_AUTO_LO and RANGE_AUTO_HI percentiles of the finite values, as
 * ivr-convert's --window auto; FULL is min..max; FIXED is the user's LO,HI.
 * uint8 data keeps 0..255 for AUTO and FULL (it was windowed when it was
 * converted). */
typedef enum { RANGE_AUTO = 0, RANGE_FULL = 1, RANGE_FIXED = 2 } range_mode;

#define RANGE_AUTO_LO 0.5  /* percent */
#define RANGE_AUTO_HI 99.5 /* percent */
/* Histogram bins of float data's percentiles (uint16 and int16 data are
 * binned per value, which makes their percentiles exact): the first pass
 * bins the top 16 bits of each value's order-preserving key (range_key),
 * a second the low 16 bits of the values in the (at most
 * RANGE_REFINE_BINS) bins that hold the order statistics the percentiles
 * interpolate, so float percentiles are exact too, however far outliers
 * stretch min..max. */
#define RANGE_FLOAT_BINS 65536
#define RANGE_REFINE_BINS 4

typedef struct {
    range_mode mode;
    double lo, hi; /* FIXED only */
    /* --fill VALUE: voxels equal to it (as the file's type holds it) are
     * missing, as NaN always is: left out of the range and counted. */
    int has_fill;
    double fill;
} range_request;

/* The "auto" transfer function's marks (docs/design.md: Transfer
 * functions): the value histogram over lo..hi in at most RANGE_COARSE_BINS
 * bins, its background mode left out when it lies at an end, and the
 * RANGE_MARK_PERCENTS percentiles of the rest (the foreground). */
#define RANGE_MARKS 5
#define RANGE_MARK_PERCENTS                                                                        \
    { 5.0, 25.0, 50.0, 75.0, 95.0 }
#define RANGE_COARSE_BINS 256
/* A peak is a background when the values beyond it, towards its end of the
 * range, are fewer than this share of those beyond it on the other side. */
#define RANGE_END_SHARE 0.5
typedef enum { RANGE_BG_NONE = 0, RANGE_BG_LOW = 1, RANGE_BG_HIGH = 2 } range_background;
typedef struct {
    range_background background;
    double edge;            /* LOW: the background lies below; HIGH: above */
    double at[RANGE_MARKS]; /* the foreground's percentiles, ascending */
    double foreground;      /* the share of the counted values in the foreground */
} range_marks;

typedef struct {
    double lo, hi;       /* what the presets stretch over (hi > lo) */
    double min, max;     /* finite minimum and maximum of the data */
    uint64_t non_finite; /* NaN and infinite voxels, left out of both */
    uint64_t nan;        /* of which NaN: missing, as the fill voxels are */
    uint64_t fill;       /* voxels equal to --fill, left out of both */
    /* Voxels equal to min and to max (where the scan counts them: 16-bit
     * data always, float data when AUTO's percentiles lie in their bins),
     * and how many values the percentiles were taken over: a lo or hi that
     * is an extreme held by many voxels may be a fill value. */
    uint64_t at_min, at_max, counted;
    range_marks marks;   /* for --tf auto (range_marks_of) */
    double seconds;      /* the whole stage on this rank */
    uint64_t bytes_read; /* by this rank */
} range_result;

/* "auto", "full" or "LO,HI" with LO < HI; fails naming --range. Sets the
 * mode and LO,HI only (not the fill). */
int range_parse(const char *text, range_request *req, ivr_err *err);

/* Whether the AUTO range's lo (side 0) or hi (side 1) looks like a fill
 * value: the data's extreme, held by at least RANGE_FILL_SHARE of the
 * counted voxels, and a number sentinels use (|v| >= 1e20, or -999, -9999,
 * -99999, -32768, -32767). Pure, for the hint ivr prints. */
#define RANGE_FILL_SHARE 0.005
int range_looks_like_fill(const range_request *req, const range_result *r, int side);

/* --fill VALUE: a finite number; fails naming --fill. */
int range_parse_fill(const char *text, range_request *req, ivr_err *err);

/* The p-th percentile (0..100) of the values a histogram counts, as
 * ivr-convert's --window auto defines it on sorted values: position
 * p / 100 * (n - 1) among them, interpolated linearly between the two order
 * statistics around it. Every value counted in bins[b] is taken to be
 * lo + width * (b + centre): centre 0 for histograms with one bin per value
 * (exact), 0.5 for float data binned over its range. Returns lo when the
 * bins are empty. Pure, for tests. */
double range_percentile(const uint64_t *bins, int nbins, double lo, double width, double centre,
                        double p);

/* The range the presets stretch over, from the scan's finite min/max and
 * its histogram of nbins bins from base (bins may be NULL for RANGE_FULL): AUTO takes the
 * percentiles and falls back to min..max when they coincide (most values
 * equal); hi is always above lo. */
void range_choose(const range_request *req, const uint64_t *bins, int nbins, double base,
                  double width, double centre, range_result *r);

/* The bin holding order statistic j (0-based) of the histogram, and the
 * count of the bins before it in *below. */
int range_order_bin(const uint64_t *bins, int nbins, uint64_t j, uint64_t *below);

/* Float values in the order of their bits: a float's key (NaN excluded)
 * orders as the float does, and range_unkey undoes it. Inline: the value
 * range scan keys every voxel. */
static inline uint32_t range_key(float x) {
    uint32_t u;
    memcpy(&u, &x, sizeof u);
    return u & 0x80000000u ? ~u : u | 0x80000000u;
}
float range_unkey(uint32_t key);

/* The coarse bins the AUTO percentiles' order statistics lie in, distinct,
 * ascending, at most RANGE_REFINE_BINS; returns how many. */
int range_refine_targets(const uint64_t *bins, int nbins, int targets[RANGE_REFINE_BINS]);

/* The p-th percentile (as range_percentile) of float values counted by
 * key: bins[b] the values whose key's top 16 bits are b, sub[t] (t <
 * ntargets) the low 16 bits of those in bin targets[t], which must include
 * range_refine_targets' bins. Exact: the order statistics are the values
 * themselves. Returns 0 when the bins are empty. */
double range_percentile_keyed(const uint64_t *bins, const int *targets, uint64_t *const *sub,
                              int ntargets, double p);

/* range_choose for AUTO on keyed float bins. */
void range_choose_keyed(const range_request *req, const uint64_t *bins, const int *targets,
                        uint64_t *const *sub, int ntargets, range_result *r);

/* The marks of a histogram of n bins (n <= RANGE_COARSE_BINS), bin b
 * holding the values in [base + b width, base + (b + 1) width), spread
 * evenly within it (so the percentiles interpolate inside bins). The
 * background is the smoothed histogram's highest peak, bounded on each side
 * by the first bin after which the count rises again while below half the
 * peak (a valley), or by the end of the populated bins: when a valley
 * separates it from the rest on one side and the values beyond it on the
 * other side are fewer than RANGE_END_SHARE of those, the peak and all
 * beyond it are left out. Without counts the marks divide base..end evenly.
 * Pure, for tests. */
void range_marks_of(const double *bins, int n, double base, double width, range_marks *out);

/* The coarse histogram of integer data binned per value (bins[v - first]
 * for the nbins values from first) over lo..hi: whole values a bin, at most
 * RANGE_COARSE_BINS bins, values outside lo..hi in the end bins; returns the
 * bin count and sets *base and *width for range_marks_of (value v spreads
 * over v - 0.5 .. v + 0.5). */
int range_coarse_integer(const uint64_t *bins, int nbins, double first, double lo, double hi,
                         double coarse[RANGE_COARSE_BINS], double *base, double *width);

/* The same for float data's keyed bins (range.h: range_key): each key bin's
 * count spread evenly over the values it spans, clamped into lo..hi;
 * RANGE_COARSE_BINS bins over lo..hi. */
int range_coarse_keyed(const uint64_t *bins, double lo, double hi, double coarse[RANGE_COARSE_BINS],
                       double *base, double *width);

#endif
