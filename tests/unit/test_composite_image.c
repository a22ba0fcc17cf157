/* The image layer of compositing (host/composite/composite_image.c), without MPI: the
 * run-length messages (their exact length, the whole-rectangle form where
 * it is no longer, runs that continue across rows), their checks on
 * arrival, blending every mix of inputs in front of and behind the rank's
 * own pixels bit for bit as acc = 0, acc += (1 - acc.a) * p, and the tally
 * of pixels read in place, which must cost what the message would. The
 * schedules and both transports are tested over MPI by
 * tests/mpi/composite_check.c. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "composite/composite_image.h"
#include "base/random.h"

#define W 23
#define H 17

static uint64_t rng(uint64_t *s) {
    return ivr_random_next(s);
}

/* A premultiplied pixel, or empty with probability `empty` percent. */
static void random_pixel(float *p, uint64_t *s, int empty) {
    memset(p, 0, 4 * sizeof *p);
    if ((int)(rng(s) % 100) < empty)
        return;
    p[3] = 0.05f + 0.9f * (float)(rng(s) >> 40) / 16777216.0f;
    for (int c = 0; c < 3; c++)
        p[c] = p[3] * (float)(rng(s) >> 40) / 16777216.0f;
}

static float *random_image(uint64_t seed, int empty) {
    float *img = calloc(4 * W * H, sizeof *img);
    for (int i = 0; i < W * H; i++)
        random_pixel(img + 4 * i, &seed, empty);
    return img;
}

/* Packs r of img by runs; unpacks it inside keep. */
static size_t pack_unpack(const float *img, ivr_rect r, ivr_rect keep, unsigned char *buf,
                          composite_block *in) {
    int32_t scan[3 * W * H];
    composite_scan sc = {scan, composite_scan_runs(W, H)};
    const size_t len = composite_pack_runs(&sc, buf, img, W, r);
    ivr_err err = {0};
    assert_int_equal(composite_unpack(buf, (int)len, keep, in, &err), 0);
    return len;
}

/* The message's pixels land where they came from, and nothing else. */
static void assert_round_trip(const float *img, ivr_rect r, const composite_block *in) {
    float out[4 * W * H] = {0};
    composite_cursor cur[1];
    float acc[4 * W];
    const composite_block *list[1] = {in};
    composite_blend_inputs(out, W, list, 1, 0, cur, acc);
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            const int inside = x >= r.x0 && x < r.x1 && y >= r.y0 && y < r.y1;
            const float *want = img + 4 * (y * W + x), zero[4] = {0, 0, 0, 0};
            assert_memory_equal(out + 4 * (y * W + x), inside ? want : zero, 4 * sizeof(float));
        }
}

static void test_empty_and_whole(void **state) {
    (void)state;
    unsigned char buf[16 + 16 * W * H];
    composite_block in;
    float *empty = calloc(4 * W * H, sizeof *empty);
    const ivr_rect all = {0, 0, W, H};
    assert_int_equal(pack_unpack(empty, all, all, buf, &in), 16);
    assert_true(ivr_rect_empty(in.rect));
    /* Every pixel active: one run would cost 16 + 16 a + 8 + 4, so the
     * rectangle goes whole, 16 + 16 a, and the length says so. */
    float *full = random_image(7, 0);
    const ivr_rect r = {3, 2, 20, 15};
    assert_int_equal(pack_unpack(full, r, all, buf, &in), 16 + 16 * 17 * 13);
    assert_null(in.runs);
    assert_memory_equal(&in.rect, &r, sizeof r);
    assert_round_trip(full, r, &in);
    /* One empty pixel between two runs: whole and runs cost the same; whole
     * it is, the empty pixel included. */
    memset(full + 4 * (5 * W + 9), 0, 4 * sizeof *full);
    assert_int_equal(pack_unpack(full, r, all, buf, &in), 16 + 16 * 17 * 13);
    assert_null(in.runs);
    assert_round_trip(full, r, &in);
    free(empty);
    free(full);
}

static void test_runs(void **state) {
    (void)state;
    unsigned char buf[16 + 16 * W * H];
    composite_block in;
    const ivr_rect all = {0, 0, W, H};
    /* A checkerboard: every active pixel a run of its own. */
    float *img = calloc(4 * W * H, sizeof *img);
    uint64_t seed = 3;
    long long active = 0;
    for (int y = 0; y < H; y++)
        for (int x = (y & 1); x < W; x += 2, active++)
            random_pixel(img + 4 * (y * W + x), &seed, 0);
    size_t len = pack_unpack(img, all, all, buf, &in);
    assert_non_null(in.runs);
    assert_int_equal(in.nruns, active);
    assert_int_equal(len, 16 + 16 * active + 8 * active + 4);
    assert_round_trip(img, all, &in);
    /* Full rows of the tight rectangle join into one run; an empty row
     * between them breaks it. Rows 2-4 and 6-7 full in columns [5, 12),
     * row 5 holds one pixel at column 8. */
    memset(img, 0, 4 * W * H * sizeof *img);
    for (int y = 2; y < 8; y++)
        for (int x = 5; x < 12; x++)
            if (y != 5 || x == 8)
                random_pixel(img + 4 * (y * W + x), &seed, 0);
    len = pack_unpack(img, all, all, buf, &in);
    assert_int_equal(in.rect.x0, 5);
    assert_int_equal(in.rect.y0, 2);
    assert_int_equal(in.rect.x1, 12);
    assert_int_equal(in.rect.y1, 8);
    assert_int_equal(in.nruns, 3); /* rows 2-4, row 5's pixel, rows 6-7 */
    assert_int_equal(len, 16 + 16 * (5 * 7 + 1) + 8 * 3 + 4);
    assert_round_trip(img, all, &in);
    /* Packing a part of the image sends only that part. */
    const ivr_rect part = {7, 3, 10, 7};
    pack_unpack(img, part, all, buf, &in);
    assert_round_trip(img, part, &in);
    free(img);
}

/* Damaged messages are refused, not read. */
static void test_unpack_checks(void **state) {
    (void)state;
    unsigned char buf[16 + 16 * W * H + 64];
    composite_block in;
    ivr_err err = {0};
    const ivr_rect all = {0, 0, W, H};
    float *img = random_image(11, 60);
    int32_t scan[3 * W * H];
    composite_scan sc = {scan, composite_scan_runs(W, H)};
    const int len = (int)composite_pack_runs(&sc, buf, img, W, all);
    assert_int_equal(composite_unpack(buf, len, all, &in, &err), 0);
    assert_non_null(in.runs);
    const int nruns = in.nruns;
    assert_true(nruns >= 2);
    assert_int_equal(composite_unpack(buf, 15, all, &in, &err), -1);
    assert_int_equal(composite_unpack(buf, len - 4, all, &in, &err), -1);
    assert_int_equal(composite_unpack(buf, len + 16, all, &in, &err), -1);
    const ivr_rect small = {1, 1, W - 1, H - 1};
    assert_int_equal(composite_unpack(buf, len, small, &in, &err), -1);
    assert_non_null(strstr(err.msg, "does not fit"));
    /* A run table that overlaps, or runs past the rectangle. */
    int32_t *table = (int32_t *)(buf + len - 4) - 2 * nruns;
    int32_t first[4];
    memcpy(first, table, sizeof first);
    table[2] = table[0];
    assert_int_equal(composite_unpack(buf, len, all, &in, &err), -1);
    memcpy(table, first, sizeof first);
    table[0] = W * H;
    assert_int_equal(composite_unpack(buf, len, all, &in, &err), -1);
    memcpy(table, first, sizeof first);
    assert_int_equal(composite_unpack(buf, len, all, &in, &err), 0);
    free(img);
}

/* acc = 0, then acc = acc + (1 - acc.a) * p over the inputs in order,
 * skipping empty ones: what every blend must give, bit for bit. */
static void reference(float *out, const float *const *inputs, int count) {
    for (int i = 0; i < W * H; i++) {
        float acc[4] = {0, 0, 0, 0};
        for (int k = 0; k < count; k++) {
            const float *p = inputs[k] + 4 * i;
            if (p[0] == 0 && p[1] == 0 && p[2] == 0 && p[3] == 0)
                continue;
            const float t = 1.0f - acc[3];
            for (int c = 0; c < 4; c++)
                acc[c] = acc[c] + t * p[c];
        }
        memcpy(out + 4 * i, acc, sizeof acc);
    }
}

/* Four received inputs (from messages and read in place) and the rank's
 * own pixels at every position of the order. */
static void test_blend_every_position(void **state) {
    (void)state;
    enum { K = 5 };
    const ivr_rect all = {0, 0, W, H};
    const ivr_rect rects[K - 1] = {{0, 0, W, H}, {2, 3, 19, 12}, {5, 0, 9, H}, {0, 8, W, 9}};
    float *img[K];
    unsigned char *buf[K - 1];
    for (int k = 0; k < K; k++)
        img[k] = random_image(100 + (uint64_t)k, 30);
    for (int own = 0; own < K; own++) {
        composite_block blocks[K - 1];
        const composite_block *list[K - 1];
        const float *order[K];
        float *mine = malloc(4 * W * H * sizeof *mine);
        memcpy(mine, img[own], 4 * W * H * sizeof *mine);
        int32_t rows[2 * H * (K - 1)];
        composite_tally tally[K - 1];
        for (int k = 0, n = 0; k < K; k++) {
            order[k] = img[k];
            if (k == own)
                continue;
            /* The received images are empty outside their rectangles. */
            const ivr_rect r = rects[n];
            for (int y = 0; y < H; y++)
                for (int x = 0; x < W; x++)
                    if (x < r.x0 || x >= r.x1 || y < r.y0 || y >= r.y1)
                        memset(img[k] + 4 * (y * W + x), 0, 4 * sizeof(float));
            if (n % 2 == 0) {
                buf[n] = malloc(16 + 16 * W * H);
                pack_unpack(img[k], r, all, buf[n], &blocks[n]);
            } else {
                tally[n] =
                    (composite_tally){0, 0, {0, 0, 0, 0}, rows + 2 * H * n, rows + 2 * H * n + H};
                blocks[n] = (composite_block){r, NULL, 0, img[k], W, &tally[n]};
                buf[n] = NULL;
            }
            list[n] = &blocks[n];
            n++;
        }
        float want[4 * W * H], acc[4 * W];
        composite_cursor cur[K - 1];
        reference(want, order, K);
        composite_blend_inputs(mine, W, list, K - 1, own, cur, acc);
        assert_memory_equal(mine, want, sizeof want);
        /* What was read in place costs what its message would. */
        for (int n = 1; n < K - 1; n += 2) {
            ivr_rect tight, packed;
            unsigned char msg[16 + 16 * W * H];
            composite_block m;
            const long long cost = composite_tally_bytes(&tally[n], rects[n], &tight);
            const int k = n + (n >= own);
            assert_int_equal(cost, (long long)pack_unpack(img[k], rects[n], all, msg, &m));
            packed = m.rect;
            assert_memory_equal(&tight, &packed, sizeof tight);
        }
        for (int n = 0; n < K - 1; n++)
            free(buf[n]);
        free(mine);
    }
    for (int k = 0; k < K; k++)
        free(img[k]);
}

/* composite_reference, the serial composite that tests/mpi/composite_check.c
 * holds every strategy to, against this file's own formulation above, bit
 * for bit, with the inputs in a shuffled order: so that check's reference is
 * not the production code judging itself. */
static void test_serial_reference(void **state) {
    (void)state;
    enum { K = 6 };
    float *img[K], got[4 * W * H], want[4 * W * H];
    for (int k = 0; k < K; k++)
        img[k] = random_image(300 + (uint64_t)k, 25);
    const int order[K] = {3, 0, 5, 1, 4, 2};
    const float *ordered[K];
    for (int k = 0; k < K; k++)
        ordered[k] = img[order[k]];
    composite_reference(got, (const float *const *)img, order, K, W * H);
    reference(want, ordered, K);
    assert_memory_equal(got, want, sizeof want);
    for (int k = 0; k < K; k++)
        free(img[k]);
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_serial_reference),
        cmocka_unit_test(test_empty_and_whole),
        cmocka_unit_test(test_runs),
        cmocka_unit_test(test_unpack_checks),
        cmocka_unit_test(test_blend_every_position),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
