#include "output/compare.h"

#include <math.h>
#include <stdlib.h>

#define SSIM_RADIUS 3 /* 7x7 windows */

/* SSIM of one channel: the mean over every full 7x7 window. */
static double compare_ssim_channel(const uint8_t *a, const uint8_t *b, int w, int h, int c) {
    const double c1 = (0.01 * 255) * (0.01 * 255), c2 = (0.03 * 255) * (0.03 * 255);
    const int n = (2 * SSIM_RADIUS + 1) * (2 * SSIM_RADIUS + 1);
    double total = 0;
    long windows = 0;
    for (int y = SSIM_RADIUS; y < h - SSIM_RADIUS; y++)
        for (int x = SSIM_RADIUS; x < w - SSIM_RADIUS; x++) {
            double sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
            for (int dy = -SSIM_RADIUS; dy <= SSIM_RADIUS; dy++)
                for (int dx = -SSIM_RADIUS; dx <= SSIM_RADIUS; dx++) {
                    size_t i = 3 * ((size_t)(y + dy) * w + (x + dx)) + c;
                    double va = a[i], vb = b[i];
                    sa += va, sb += vb, saa += va * va, sbb += vb * vb, sab += va * vb;
                }
            double ma = sa / n, mb = sb / n;
            double va = saa / n - ma * ma, vb = sbb / n - mb * mb, cov = sab / n - ma * mb;
            total +=
                ((2 * ma * mb + c1) * (2 * cov + c2)) / ((ma * ma + mb * mb + c1) * (va + vb + c2));
            windows++;
        }
    return windows ? total / windows : 1.0;
}

compare_result compare_rgb8(const uint8_t *a, const uint8_t *b, int width, int height) {
    compare_result r = {0, 0, 0};
    size_t n = 3 * (size_t)width * height;
    double sq = 0;
    for (size_t i = 0; i < n; i++) {
        int d = abs((int)a[i] - b[i]);
        r.max_diff = d > r.max_diff ? d : r.max_diff;
        sq += (double)d * d;
    }
    double mse = n ? sq / n : 0;
    r.psnr = mse > 0 ? 10 * log10(255.0 * 255.0 / mse) : INFINITY;
    for (int c = 0; c < 3; c++)
        r.ssim += compare_ssim_channel(a, b, width, height, c) / 3;
    return r;
}
