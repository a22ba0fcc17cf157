#include "cv_info.h"

#include <math.h>
#include <string.h>

void cv_stats_compute(const cv_volume *vol, cv_stats *st) {
    memset(st, 0, sizeof *st);
    size_t n = cv_voxel_count(vol->dims, 1);
    double sum = 0;
    st->min = INFINITY;
    st->max = -INFINITY;
    for (size_t i = 0; i < n; i++) {
        double v = vol->data[i];
        if (!isfinite(v))
            continue;
        st->finite++;
        sum += v;
        st->min = v < st->min ? v : st->min;
        st->max = v > st->max ? v : st->max;
    }
    if (st->finite == 0) {
        st->min = st->max = st->mean = NAN;
        return;
    }
    st->mean = sum / (double)st->finite;
    double width = (st->max - st->min) / CV_HIST_BINS;
    for (size_t i = 0; i < n; i++) {
        double v = vol->data[i];
        if (!isfinite(v))
            continue;
        int b = width > 0 ? (int)((v - st->min) / width) : 0;
        st->hist[b >= CV_HIST_BINS ? CV_HIST_BINS - 1 : b]++;
    }
}

/* One histogram line with a bar scaled to the fullest bin. */
static void info_hist_line(FILE *out, double lo, double hi, char close, size_t count, size_t peak,
                           size_t total) {
    char bar[41];
    int len = peak ? (int)((double)count / (double)peak * 40.0 + 0.5) : 0;
    memset(bar, '#', (size_t)len);
    bar[len] = '\0';
    fprintf(out, "  [%12.6g, %12.6g%c %10zu %5.1f%% %s\n", lo, hi, close, count,
            total ? 100.0 * (double)count / (double)total : 0.0, bar);
}

void cv_info_print(FILE *out, const char *name, const cv_volume *vol, const cv_stats *st) {
    fprintf(out, "volume:  %s\n", name);
    fprintf(out, "dims:    %d %d %d\n", vol->dims[0], vol->dims[1], vol->dims[2]);
    fprintf(out, "type:    %s\n", cv_type_name(vol->type));
    fprintf(out, "spacing: %.9g %.9g %.9g\n", vol->spacing[0], vol->spacing[1], vol->spacing[2]);
    fprintf(out, "origin:  %.9g %.9g %.9g\n", vol->origin[0], vol->origin[1], vol->origin[2]);
    fprintf(out, "space:   %s\n", cv_space_name(vol->space));
    size_t n = cv_voxel_count(vol->dims, 1);
    if (st->finite < n)
        fprintf(out, "non-finite values: %zu\n", n - st->finite);
    fprintf(out, "min:     %.9g\nmax:     %.9g\nmean:    %.9g\n", st->min, st->max, st->mean);
    fprintf(out, "histogram (%d bins over min..max):\n", CV_HIST_BINS);
    size_t peak = 0;
    for (int b = 0; b < CV_HIST_BINS; b++)
        peak = st->hist[b] > peak ? st->hist[b] : peak;
    double width = (st->max - st->min) / CV_HIST_BINS;
    for (int b = 0; b < CV_HIST_BINS && st->finite; b++)
        info_hist_line(out, st->min + b * width, st->min + (b + 1) * width,
                       b == CV_HIST_BINS - 1 ? ']' : ')', st->hist[b], peak, st->finite);
}
