/* Image quality: PSNR, SSIM and max channel difference of two RGB8 images
 * of the same size (ivr-compare and the tests). Pure. */
#ifndef IVR_COMPARE_H
#define IVR_COMPARE_H

#include <stdint.h>

typedef struct {
    double psnr; /* dB over all channels, INFINITY when identical */
    double ssim; /* mean over RGB of 7x7 uniform-window SSIM */
    int max_diff;
} compare_result;

compare_result compare_rgb8(const uint8_t *a, const uint8_t *b, int width, int height);

#endif
