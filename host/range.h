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

#include "error.h"
#include "volume.h"

/* --range auto|full|LO,HI. AUTO (the default) is the robust window: the
 * RANGE_AUTO_LO and RANGE_AUTO_HI percentiles of the finite values, as
 * ivr-convert's --window auto; FULL is min..max; FIXED is the user's LO,HI.
 * uint8 data keeps 0..255 for AUTO and FULL (it was windowed when it was
 * converted). */
typedef enum { RANGE_AUTO = 0, RANGE_FULL = 1, RANGE_FIXED = 2 } range_mode;

#define RANGE_AUTO_LO 0.5  /* percent */
#define RANGE_AUTO_HI 99.5 /* percent */
/* Histogram bins of the percentile pass (float data; uint16 and int16 data
 * are binned per value, which makes their percentiles exact). */
#define RANGE_FLOAT_BINS 65536

typedef struct {
    range_mode mode;
    double lo, hi; /* FIXED only */
} range_request;

typedef struct {
    double lo, hi;       /* what the presets stretch over (hi > lo) */
    double min, max;     /* finite minimum and maximum of the data */
    uint64_t non_finite; /* NaN and infinite voxels, left out of both */
    double seconds;      /* the whole stage on this rank */
    uint64_t bytes_read; /* by this rank */
} range_result;

/* "auto", "full" or "LO,HI" with LO < HI; fails naming --range. */
int range_parse(const char *text, range_request *req, ivr_err *err);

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

#endif
