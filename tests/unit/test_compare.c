/* Image comparison: PSNR infinite for identical images, exact values for a
 * constructed pair, SSIM 1 for identical images and lower for noise. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "output/compare.h"

enum { W = 16, H = 12 };

static void test_identical(void **state) {
    (void)state;
    uint8_t a[3 * W * H];
    for (int i = 0; i < 3 * W * H; i++)
        a[i] = (uint8_t)(i * 7);
    compare_result r = compare_rgb8(a, a, W, H);
    assert_true(isinf(r.psnr));
    assert_true(fabs(r.ssim - 1) < 1e-12);
    assert_int_equal(r.max_diff, 0);
}

/* Every channel off by exactly 5: MSE 25, PSNR = 10 log10(255^2 / 25). */
static void test_known_psnr(void **state) {
    (void)state;
    uint8_t a[3 * W * H], b[3 * W * H];
    for (int i = 0; i < 3 * W * H; i++)
        a[i] = 100, b[i] = 105;
    compare_result r = compare_rgb8(a, b, W, H);
    assert_true(fabs(r.psnr - 10 * log10(255.0 * 255.0 / 25)) < 1e-9);
    assert_int_equal(r.max_diff, 5);
    /* One channel of one pixel off by 255: MSE = 255^2 / n. */
    memcpy(b, a, sizeof a);
    b[7] = 255, a[7] = 0;
    r = compare_rgb8(a, b, W, H);
    assert_true(fabs(r.psnr - 10 * log10(3.0 * W * H)) < 1e-9);
    assert_int_equal(r.max_diff, 255);
}

static void test_ssim_drops_with_noise(void **state) {
    (void)state;
    uint8_t a[3 * W * H], b[3 * W * H];
    for (int i = 0; i < 3 * W * H; i++) {
        a[i] = (uint8_t)(128 + 60 * sin(i * 0.1));
        b[i] = (uint8_t)(a[i] + ((i * 2654435761u) >> 28) * 4);
    }
    compare_result r = compare_rgb8(a, b, W, H);
    assert_true(r.ssim < 0.99 && r.ssim > 0);
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_identical),
        cmocka_unit_test(test_known_psnr),
        cmocka_unit_test(test_ssim_drops_with_noise),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
