#include "cv_quant.h"

#include <math.h>
#include <stdlib.h>

static void quant_swap(float *a, size_t i, size_t j) {
    float t = a[i];
    a[i] = a[j];
    a[j] = t;
}

/* Quickselect with median-of-three pivots: afterwards a[k] is the k-th
 * smallest, a[i] <= a[k] for i < k and a[i] >= a[k] for i > k. Scans stop
 * on values equal to the pivot, so mostly-equal data (air) stays fast. */
static void quant_select(float *a, size_t n, size_t k) {
    size_t l = 0, r = n - 1;
    while (r > l + 1) {
        size_t mid = l + (r - l) / 2;
        quant_swap(a, mid, l + 1);
        if (a[l] > a[r])
            quant_swap(a, l, r);
        if (a[l + 1] > a[r])
            quant_swap(a, l + 1, r);
        if (a[l] > a[l + 1])
            quant_swap(a, l, l + 1);
        float pivot = a[l + 1];
        size_t i = l + 1, j = r;
        for (;;) {
            do
                i++;
            while (a[i] < pivot);
            do
                j--;
            while (a[j] > pivot);
            if (j < i)
                break;
            quant_swap(a, i, j);
        }
        a[l + 1] = a[j];
        a[j] = pivot;
        if (j >= k)
            r = j - 1;
        if (j <= k)
            l = i;
    }
    if (r == l + 1 && a[r] < a[l])
        quant_swap(a, l, r);
}

/* p-th percentile of a (n finite values, reordered). */
static double quant_percentile(float *a, size_t n, double p) {
    double pos = p / 100.0 * (double)(n - 1);
    size_t k = (size_t)floor(pos);
    quant_select(a, n, k);
    double v0 = a[k];
    if (k + 1 >= n || pos == (double)k)
        return v0;
    float v1 = a[k + 1];
    for (size_t i = k + 2; i < n; i++) /* the smallest above position k */
        if (a[i] < v1)
            v1 = a[i];
    return v0 + (pos - (double)k) * (v1 - v0);
}

int cv_percentiles(const float *data, size_t n, double p_lo, double p_hi, double *lo, double *hi,
                   ivr_err *err) {
    float *copy = malloc((n ? n : 1) * sizeof(float));
    if (!copy)
        return ivr_fail(err, "out of memory for the percentile window");
    size_t m = 0;
    for (size_t i = 0; i < n; i++)
        if (isfinite(data[i]))
            copy[m++] = data[i];
    if (m == 0) {
        free(copy);
        return ivr_fail(err, "no finite values to choose a window from");
    }
    *lo = quant_percentile(copy, m, p_lo);
    *hi = quant_percentile(copy, m, p_hi);
    free(copy);
    return 0;
}

float cv_window_value(float v, double lo, double hi, double top) {
    if (isnan(v))
        return 0.0f;
    double t = (v - lo) / (hi - lo);
    t = t < 0 ? 0 : t > 1 ? 1 : t;
    return top > 0 ? (float)floor(t * top + 0.5) : (float)t;
}

/* Values already representable: clamp to the type and round. */
static void quant_cast(float *data, size_t n, cv_type out) {
    double lo, hi;
    cv_type_range(out, &lo, &hi);
    for (size_t i = 0; i < n; i++) {
        double v = isnan(data[i]) ? 0.0 : floor(data[i] + 0.5);
        data[i] = (float)(v < lo ? lo : v > hi ? hi : v);
    }
}

int cv_window_plan(const cv_volume *vol, cv_type out, const cv_window *win, double w[2]) {
    w[0] = 0;
    w[1] = 0;
    if (win->mode == CV_WINDOW_VALUES) {
        w[0] = win->lo;
        w[1] = win->hi;
        return 0;
    }
    if (win->mode == CV_WINDOW_DEFAULT) {
        if (vol->unit_range && cv_type_is_integer(out)) {
            w[1] = 1;
            return 0;
        }
        if (cv_type_fits(vol->type, out))
            return 0;
    }
    return 1;
}

/* The window to apply, or lo >= hi for none. */
static int quant_choose(const cv_volume *vol, cv_type out, const cv_window *win, double w[2],
                        ivr_err *err) {
    size_t n = cv_voxel_count(vol->dims, 1);
    if (!cv_window_plan(vol, out, win, w))
        return 0;
    if (cv_percentiles(vol->data, n, CV_AUTO_PERCENT_LO, CV_AUTO_PERCENT_HI, &w[0], &w[1], err))
        return -1;
    if (w[0] >= w[1]) /* most values equal: fall back to the full range */
        return cv_percentiles(vol->data, n, 0, 100, &w[0], &w[1], err);
    return 0;
}

int cv_convert_check(cv_type out, const double applied[2], ivr_err *err) {
    if (out != CV_UINT8 && out != CV_UINT16 && out != CV_INT16 && out != CV_FLOAT)
        return ivr_fail(err, "cannot write type %s (uint8, uint16, int16 or float)",
                        cv_type_name(out));
    if (applied && applied[0] < applied[1] && out == CV_INT16)
        return ivr_fail(err, "a window needs an unsigned output type (--type uint8|uint16)");
    return 0;
}

void cv_convert_values(float *data, size_t n, cv_type out, const double applied[2]) {
    double lo, top;
    cv_type_range(out, &lo, &top);
    if (applied[0] < applied[1]) {
        if (!cv_type_is_integer(out))
            top = 0; /* float: LO..HI onto 0..1 */
        for (size_t i = 0; i < n; i++)
            data[i] = cv_window_value(data[i], applied[0], applied[1], top);
    } else if (cv_type_is_integer(out)) {
        quant_cast(data, n, out);
    }
}

int cv_convert(cv_volume *vol, cv_type out, const cv_window *win, double applied[2], ivr_err *err) {
    if (cv_convert_check(out, NULL, err) != 0)
        return -1;
    if (quant_choose(vol, out, win, applied, err) != 0 || cv_convert_check(out, applied, err) != 0)
        return -1;
    cv_convert_values(vol->data, cv_voxel_count(vol->dims, 1), out, applied);
    if (applied[0] < applied[1])
        vol->unit_range = !cv_type_is_integer(out);
    vol->type = out;
    return 0;
}
