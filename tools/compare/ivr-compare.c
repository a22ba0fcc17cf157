/* ivr-compare A.png B.png [--max-diff N] [--min-psnr DB]: prints PSNR (dB,
 * two decimals; "inf" for identical images), SSIM (mean over RGB of the
 * 7x7-window SSIM of Wang et al. 2004, uniform window, K1 = 0.01,
 * K2 = 0.03) and the max channel difference. Exits 1 when a threshold is
 * not met, 2 on bad input (unreadable files, different sizes). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "output/compare.h"
#include "output/image.h"

static int usage(void) {
    fprintf(stderr, "usage: ivr-compare A.png B.png [--max-diff N] [--min-psnr DB]\n");
    return 2;
}

int main(int argc, char **argv) {
    if (argc < 3)
        return usage();
    double max_diff = -1, min_psnr = -1;
    for (int i = 3; i < argc; i++) {
        if (i + 1 < argc && !strcmp(argv[i], "--max-diff"))
            max_diff = atof(argv[++i]);
        else if (i + 1 < argc && !strcmp(argv[i], "--min-psnr"))
            min_psnr = atof(argv[++i]);
        else
            return usage();
    }
    uint8_t *a = NULL, *b = NULL;
    int wa, ha, wb, hb;
    ivr_err err;
    if (image_read_png(argv[1], &a, &wa, &ha, &err) ||
        image_read_png(argv[2], &b, &wb, &hb, &err)) {
        fprintf(stderr, "ivr-compare: %s\n", err.msg);
        free(a);
        return 2;
    }
    if (wa != wb || ha != hb) {
        fprintf(stderr, "ivr-compare: %s is %dx%d but %s is %dx%d: sizes differ\n", argv[1], wa, ha,
                argv[2], wb, hb);
        free(a);
        free(b);
        return 2;
    }
    compare_result r = compare_rgb8(a, b, wa, ha);
    if (isinf(r.psnr))
        printf("PSNR inf dB, SSIM %.4f, max channel difference %d\n", r.ssim, r.max_diff);
    else
        printf("PSNR %.2f dB, SSIM %.4f, max channel difference %d\n", r.psnr, r.ssim, r.max_diff);
    free(a);
    free(b);
    int bad = (max_diff >= 0 && r.max_diff > max_diff) || (min_psnr >= 0 && r.psnr < min_psnr);
    return bad ? 1 : 0;
}
