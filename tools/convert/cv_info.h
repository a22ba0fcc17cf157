/* --info: what a volume holds, for choosing windows, crops and transfer
 * functions without opening another tool. */
#ifndef CV_INFO_H
#define CV_INFO_H

#include <stdio.h>

#include "cv_volume.h"

#define CV_HIST_BINS 10

typedef struct {
    double min, max, mean;
    size_t finite;             /* values that are not NaN or infinite */
    size_t hist[CV_HIST_BINS]; /* equal bins over [min, max]; max falls in the last */
} cv_stats;

void cv_stats_compute(const cv_volume *vol, cv_stats *st);
void cv_info_print(FILE *out, const char *name, const cv_volume *vol, const cv_stats *st);

#endif
