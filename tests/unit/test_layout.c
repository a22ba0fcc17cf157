/* Unit tests for host/plan/layout.c: groups for any rank count, the factorisation
 * of G, k-d bricks (exact cuts, proportions, tiling), member lattices (global
 * lattice, exact partition of each brick's voxels, memory per rank), pixel
 * interleaving, brick footprints and the compositing order against a
 * brute-force ray test for views from every octant. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include "plan/layout.h"
#include "base/random.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Asserts a failure whose message contains `want`. */
#define assert_error(rc, err, want) error_at((rc), (err), (want), __LINE__)
static void error_at(int rc, const ivr_err *err, const char *want, int line) {
    if (rc != -1)
        fail_msg("line %d: expected failure with '%s', got rc %d", line, want, rc);
    if (!strstr(err->msg, want))
        fail_msg("line %d: message '%s' lacks '%s'", line, err->msg, want);
}

#define assert_near(a, b, eps) near_at((a), (b), (eps), __LINE__)
static void near_at(double a, double b, double eps, int line) {
    if (!(fabs(a - b) <= eps))
        fail_msg("line %d: %.17g != %.17g (eps %g)", line, a, b, eps);
}

/* Deterministic (random.h) so failures reproduce. */
static uint64_t g_rng = 1;
static double rnd(void) {
    return ivr_random_unit(&g_rng);
}

static ivr_volume_info volume(int nx, int ny, int nz) {
    ivr_volume_info v;
    memset(&v, 0, sizeof v);
    v.dims[0] = nx;
    v.dims[1] = ny;
    v.dims[2] = nz;
    for (int a = 0; a < 3; a++)
        v.spacing[a] = 1;
    return v;
}

/* 97x64x80 with a non-trivial anisotropic world frame. */
static ivr_volume_info odd_volume(void) {
    ivr_volume_info v = volume(97, 64, 80);
    double origin[3] = {-3, 2, 5}, spacing[3] = {0.5, 1, 0.8};
    memcpy(v.origin, origin, sizeof origin);
    memcpy(v.spacing, spacing, sizeof spacing);
    return v;
}

static ivr_layout make_layout(const ivr_volume_info *v, int ranks, int interleave, int vi, int w,
                              int h) {
    layout_request req = {
        .ranks = ranks, .interleave = interleave, .volume_interleave = vi, .width = w, .height = h};
    ivr_layout lay;
    ivr_err err = {0};
    if (layout_init(&req, v, &lay, &err) != 0)
        fail_msg("layout_init(%d, %d): %s", ranks, interleave, err.msg);
    return lay;
}

static void volume_box(const ivr_layout *lay, double lo[3], double hi[3]) {
    for (int a = 0; a < 3; a++) {
        lo[a] = lay->origin[a];
        hi[a] = lay->origin[a] + (lay->dims[a] - 1) * lay->spacing[a];
    }
}

static ivr_camera view_camera(const ivr_layout *lay, double az, double el, int perspective,
                              double fov, double zoom) {
    camera_request req;
    memset(&req, 0, sizeof req);
    req.has_view = 1;
    req.azimuth = az;
    req.elevation = el;
    req.perspective = perspective;
    req.fov_deg = fov;
    req.zoom = zoom;
    double lo[3], hi[3];
    volume_box(lay, lo, hi);
    ivr_camera cam;
    ivr_err err = {0};
    if (camera_setup(&req, lo, hi, lay->width, lay->height, &cam, &err) != 0)
        fail_msg("camera_setup: %s", err.msg);
    return cam;
}

static ivr_camera random_camera(const ivr_layout *lay, int perspective) {
    return view_camera(lay, 360 * rnd(), -85 + 170 * rnd(), perspective, 20 + 50 * rnd(),
                       0.7 + 1.3 * rnd());
}

/* ---- groups ---- */

static void test_groups_n8(void **state) {
    (void)state;
    ivr_volume_info v = volume(64, 64, 64);
    for (int i = 0; i <= 3; i++) {
        ivr_layout lay = make_layout(&v, 8, i, 1, 64, 64);
        assert_int_equal(lay.members, 1 << i);
        assert_int_equal(lay.groups, 8 >> i);
        assert_int_equal(lay.levels, 3 - i);
        for (int l = 0; l < lay.levels; l++)
            assert_int_equal(lay.factor[l], 2);
        for (int r = 0; r < 8; r++) {
            assert_int_equal(layout_group_of(&lay, r), r / (1 << i));
            assert_int_equal(layout_local_of(&lay, r), r % (1 << i));
        }
    }
    ivr_layout lay = make_layout(&v, 8, 1, 1, 64, 64);
    assert_int_equal(layout_group_of(&lay, 5), 2);
    assert_int_equal(layout_local_of(&lay, 5), 1);
    lay = make_layout(&v, 1, 0, 1, 64, 64);
    assert_int_equal(lay.groups, 1);
    assert_int_equal(lay.members, 1);
}

/* Any N: M = 2^i must divide it, G = N / M is anything. */
static void test_groups_any_n(void **state) {
    (void)state;
    ivr_volume_info v = volume(64, 64, 64);
    for (int n = 1; n <= 48; n++)
        for (int i = 0; n % (1 << i) == 0; i++) {
            ivr_layout lay = make_layout(&v, n, i, 1, 64, 64);
            assert_int_equal(lay.members, 1 << i);
            assert_int_equal(lay.groups, n >> i);
            long long product = 1;
            for (int l = 0; l < lay.levels; l++)
                product *= lay.factor[l];
            assert_int_equal(product, lay.groups);
            for (int r = 0; r < n; r++) {
                assert_int_equal(layout_group_of(&lay, r), r >> i);
                assert_int_equal(layout_local_of(&lay, r), r % (1 << i));
            }
        }
    ivr_layout lay = make_layout(&v, 12, 1, 1, 64, 64); /* 6 groups of 2: 3 x 2 */
    assert_int_equal(lay.levels, 2);
    assert_int_equal(lay.factor[0], 3);
    assert_int_equal(lay.factor[1], 2);
    assert_int_equal(lay.place[0], 2);
    assert_int_equal(lay.place[1], 1);
}

static void test_groups_errors(void **state) {
    (void)state;
    ivr_volume_info v = volume(64, 64, 64);
    ivr_layout lay;
    ivr_err err = {0};
    layout_request req = {
        .ranks = 6, .interleave = 2, .volume_interleave = 1, .width = 64, .height = 64};
    assert_error(layout_init(&req, &v, &lay, &err), &err,
                 "interleaving factor 2 does not fit 6 ranks");
    assert_non_null(strstr(err.msg, "6 ranks allow i = 0, 1"));
    assert_null(strstr(err.msg, "0, 1, "));
    req = (layout_request){24, 4, 1, 64, 64};
    assert_error(layout_init(&req, &v, &lay, &err), &err, "24 ranks allow i = 0, 1, 2, 3");
    req = (layout_request){7, 1, 1, 64, 64};
    assert_error(layout_init(&req, &v, &lay, &err), &err, "7 ranks allow i = 0");
    req.ranks = 0;
    req.interleave = 0;
    assert_error(layout_init(&req, &v, &lay, &err), &err, "0 ranks: ivr needs at least one");
    req = (layout_request){8, 4, 1, 64, 64};
    assert_error(layout_init(&req, &v, &lay, &err), &err, "8 ranks allow i = 0, 1, 2, 3");
    req.interleave = -1;
    assert_error(layout_init(&req, &v, &lay, &err), &err, "interleaving factor -1");
    req.interleave = 31;
    assert_error(layout_init(&req, &v, &lay, &err), &err, "interleaving factor 31");
}

static void expect_factors(int groups, int count, const int *want) {
    int f[IVR_LAYOUT_MAX_BITS], radix[IVR_LAYOUT_MAX_BITS];
    int n = layout_factorise(groups, f);
    if (n != count)
        fail_msg("G=%d: %d factors, want %d", groups, n, count);
    assert_int_equal(layout_radices(groups, radix), count);
    for (int l = 0; l < n; l++) {
        if (f[l] != want[l])
            fail_msg("G=%d: factor %d is %d, want %d", groups, l, f[l], want[l]);
        assert_int_equal(radix[n - 1 - l], want[l]);
    }
}

/* Primes, largest first; the rounds take them deepest level first. */
static void test_factorise(void **state) {
    (void)state;
    expect_factors(1, 0, NULL);
    expect_factors(2, 1, (int[]){2});
    expect_factors(3, 1, (int[]){3});
    expect_factors(6, 2, (int[]){3, 2});
    expect_factors(8, 3, (int[]){2, 2, 2});
    expect_factors(12, 3, (int[]){3, 2, 2});
    expect_factors(24, 4, (int[]){3, 2, 2, 2});
    expect_factors(30, 3, (int[]){5, 3, 2});
    expect_factors(49, 2, (int[]){7, 7});
    expect_factors(96, 6, (int[]){3, 2, 2, 2, 2, 2});
    expect_factors(97, 1, (int[]){97});
    expect_factors(2147483647, 1, (int[]){2147483647});
    int f[IVR_LAYOUT_MAX_BITS];
    assert_int_equal(layout_factorise(1 << 30, f), 30);
    for (int g = 2; g <= 1000; g++) {
        int n = layout_factorise(g, f);
        long long product = 1;
        for (int l = 0; l < n; l++) {
            product *= f[l];
            assert_true(l == 0 || f[l] <= f[l - 1]);
            for (int d = 2; d * d <= f[l]; d++)
                assert_true(f[l] % d != 0);
        }
        assert_int_equal(product, g);
    }
}

/* ---- k-d bricks ---- */

static void expect_cells(const ivr_layout *lay, int g, int x0, int x1, int y0, int y1, int z0,
                         int z1) {
    ivr_brick b;
    layout_brick(lay, g, &b);
    int want[6] = {x0, x1, y0, y1, z0, z1};
    for (int a = 0; a < 3; a++) {
        if (b.cell_lo[a] != want[2 * a] || b.cell_hi[a] != want[2 * a + 1])
            fail_msg("G=%d group %d axis %d: cells [%d,%d), want [%d,%d)", lay->groups, g, a,
                     b.cell_lo[a], b.cell_hi[a], want[2 * a], want[2 * a + 1]);
        assert_int_equal(b.voxels.lo[a], b.cell_lo[a]);
        assert_int_equal(b.voxels.hi[a], b.cell_hi[a] + 1);
        assert_near(b.world_lo[a], lay->origin[a] + b.cell_lo[a] * lay->spacing[a], 1e-12);
        assert_near(b.world_hi[a], lay->origin[a] + b.cell_hi[a] * lay->spacing[a], 1e-12);
    }
}

/* 96x63x79 cells: x splits at 48, then z at 39, then y at 31. The root
 * split (x) decides the highest group bit. */
static void test_bricks_exact(void **state) {
    (void)state;
    ivr_volume_info v = odd_volume();
    ivr_layout l1 = make_layout(&v, 1, 0, 1, 64, 64);
    expect_cells(&l1, 0, 0, 96, 0, 63, 0, 79);
    ivr_layout l2 = make_layout(&v, 2, 0, 1, 64, 64);
    expect_cells(&l2, 0, 0, 48, 0, 63, 0, 79);
    expect_cells(&l2, 1, 48, 96, 0, 63, 0, 79);
    ivr_layout l4 = make_layout(&v, 4, 0, 1, 64, 64);
    expect_cells(&l4, 0, 0, 48, 0, 63, 0, 39);
    expect_cells(&l4, 1, 0, 48, 0, 63, 39, 79);
    expect_cells(&l4, 2, 48, 96, 0, 63, 0, 39);
    expect_cells(&l4, 3, 48, 96, 0, 63, 39, 79);
    ivr_layout l8 = make_layout(&v, 8, 0, 1, 64, 64);
    expect_cells(&l8, 0, 0, 48, 0, 31, 0, 39);
    expect_cells(&l8, 1, 0, 48, 31, 63, 0, 39);
    expect_cells(&l8, 2, 0, 48, 0, 31, 39, 79);
    expect_cells(&l8, 3, 0, 48, 31, 63, 39, 79);
    expect_cells(&l8, 4, 48, 96, 0, 31, 0, 39);
    expect_cells(&l8, 5, 48, 96, 31, 63, 0, 39);
    expect_cells(&l8, 6, 48, 96, 0, 31, 39, 79);
    expect_cells(&l8, 7, 48, 96, 31, 63, 39, 79);
    /* Groups follow the group count, not the rank count: 16 ranks with
     * i = 1 give the same 8 bricks. */
    ivr_layout l16 = make_layout(&v, 16, 1, 1, 64, 64);
    expect_cells(&l16, 5, 48, 96, 31, 63, 0, 39);
    /* Ties go to the lowest axis: 9x9x9 (8 cells each) splits x first. */
    ivr_volume_info cube = volume(9, 9, 9);
    ivr_layout lc = make_layout(&cube, 2, 0, 1, 64, 64);
    expect_cells(&lc, 1, 4, 8, 0, 8, 0, 8);
    lc = make_layout(&cube, 4, 0, 1, 64, 64);
    expect_cells(&lc, 1, 0, 4, 4, 8, 0, 8);
}

/* 96x63x79 cells. G = 3 cuts x at 32 and 64; G = 5 at 19, 38, 57, 76 (one
 * plane of rounding); G = 7 at 13, 27, 41, 54, 68, 82. G = 6 = 3 x 2 cuts x
 * in three, then each 32x63x79 slab along z at 39; G = 12 = 3 x 2 x 2 then
 * each 32x63x39(40) along y at 31. Group IDs read the root digit first. */
static void test_bricks_proportional(void **state) {
    (void)state;
    ivr_volume_info v = odd_volume();
    ivr_layout l3 = make_layout(&v, 3, 0, 1, 64, 64);
    expect_cells(&l3, 0, 0, 32, 0, 63, 0, 79);
    expect_cells(&l3, 1, 32, 64, 0, 63, 0, 79);
    expect_cells(&l3, 2, 64, 96, 0, 63, 0, 79);
    ivr_layout l5 = make_layout(&v, 5, 0, 1, 64, 64);
    int x5[6] = {0, 19, 38, 57, 76, 96};
    for (int g = 0; g < 5; g++)
        expect_cells(&l5, g, x5[g], x5[g + 1], 0, 63, 0, 79);
    ivr_layout l7 = make_layout(&v, 14, 1, 1, 64, 64); /* 7 groups of 2 */
    int x7[8] = {0, 13, 27, 41, 54, 68, 82, 96};
    for (int g = 0; g < 7; g++)
        expect_cells(&l7, g, x7[g], x7[g + 1], 0, 63, 0, 79);
    ivr_layout l6 = make_layout(&v, 6, 0, 1, 64, 64);
    expect_cells(&l6, 0, 0, 32, 0, 63, 0, 39);
    expect_cells(&l6, 1, 0, 32, 0, 63, 39, 79);
    expect_cells(&l6, 4, 64, 96, 0, 63, 0, 39);
    expect_cells(&l6, 5, 64, 96, 0, 63, 39, 79);
    ivr_layout l12 = make_layout(&v, 12, 0, 1, 64, 64);
    expect_cells(&l12, 0, 0, 32, 0, 31, 0, 39);
    expect_cells(&l12, 1, 0, 32, 31, 63, 0, 39);
    expect_cells(&l12, 2, 0, 32, 0, 31, 39, 79);
    expect_cells(&l12, 7, 32, 64, 31, 63, 39, 79);
    expect_cells(&l12, 11, 64, 96, 31, 63, 39, 79);
}

/* Each brick has cells in proportion to its one group: every cut of n cells
 * into f slabs gives each floor(n / f) or ceil(n / f), so a brick's cell
 * count is within one cell per axis of the share, and within 10 % of it for
 * G <= 16 and G = 24 on 96x63x79 (a prime G = 17 cuts 96 cells into slabs of
 * 5 and 6: 11 % below the share). */
static void test_bricks_balanced(void **state) {
    (void)state;
    ivr_volume_info v = odd_volume();
    const double cells = 96.0 * 63 * 79;
    for (int groups = 1; groups <= 40; groups++) {
        ivr_layout lay = make_layout(&v, groups, 0, 1, 64, 64);
        const double share = cells / groups;
        for (int g = 0; g < groups; g++) {
            ivr_brick b;
            layout_brick(&lay, g, &b);
            double lo = 1, hi = 1, n[3];
            for (int a = 0; a < 3; a++) {
                n[a] = b.cell_hi[a] - b.cell_lo[a];
                lo *= n[a] - 1;
                hi *= n[a] + 1;
            }
            if (!(lo <= share && share <= hi))
                fail_msg("G=%d group %d: %gx%gx%g cells, share %.1f", groups, g, n[0], n[1], n[2],
                         share);
            double ratio = n[0] * n[1] * n[2] / share;
            if ((groups <= 16 || groups == 24) && (ratio < 0.9 || ratio > 1.1))
                fail_msg("G=%d group %d holds %.3f of its share", groups, g, ratio);
        }
    }
}

/* Every cell belongs to exactly one brick, for G = 1 .. 30 and 64. */
static void test_bricks_tile(void **state) {
    (void)state;
    ivr_volume_info v = odd_volume();
    int cx = 96, cy = 63, cz = 79;
    unsigned char *owner = malloc((size_t)cx * cy * cz);
    assert_non_null(owner);
    for (int groups = 1; groups <= 31; groups++) {
        ivr_layout lay = make_layout(&v, groups == 31 ? 64 : groups, 0, 1, 64, 64);
        memset(owner, 0, (size_t)cx * cy * cz);
        for (int g = 0; g < lay.groups; g++) {
            ivr_brick b;
            layout_brick(&lay, g, &b);
            for (int z = b.cell_lo[2]; z < b.cell_hi[2]; z++)
                for (int y = b.cell_lo[1]; y < b.cell_hi[1]; y++)
                    for (int x = b.cell_lo[0]; x < b.cell_hi[0]; x++)
                        owner[((size_t)z * cy + y) * cx + x]++;
        }
        for (size_t c = 0; c < (size_t)cx * cy * cz; c++)
            if (owner[c] != 1)
                fail_msg("G=%d: cell %zu owned %d times", lay.groups, c, owner[c]);
    }
    free(owner);
}

static void test_split_errors(void **state) {
    (void)state;
    ivr_volume_info v = volume(2, 2, 2);
    ivr_layout lay;
    ivr_err err = {0};
    layout_request req = {
        .ranks = 64, .interleave = 0, .volume_interleave = 1, .width = 64, .height = 64};
    assert_error(layout_init(&req, &v, &lay, &err), &err,
                 "more ranks than the volume can be split into");
    assert_non_null(strstr(err.msg, "64 groups"));
    assert_non_null(strstr(err.msg, "2x2x2 volume"));
    assert_non_null(strstr(err.msg, "1x1x1 cells"));
    req.ranks = 2;
    assert_error(layout_init(&req, &v, &lay, &err), &err, "more ranks than");
    /* One group of all ranks needs no split. */
    req = (layout_request){64, 6, 0, 64, 64};
    assert_int_equal(layout_init(&req, &v, &lay, &err), 0);
    /* 3x2x2 halves once along x, not twice. */
    ivr_volume_info w = volume(3, 2, 2);
    req = (layout_request){2, 0, 1, 64, 64};
    assert_int_equal(layout_init(&req, &w, &lay, &err), 0);
    req.ranks = 4;
    assert_error(layout_init(&req, &w, &lay, &err), &err, "more ranks than");

    assert_non_null(strstr(err.msg, "into 2 slabs along x"));
    /* More groups than planes: 5x4x4 has 4 cells along x, 5 groups need 5. */
    ivr_volume_info few = volume(5, 4, 4);
    req = (layout_request){5, 0, 1, 64, 64};
    assert_error(layout_init(&req, &few, &lay, &err), &err, "cannot be cut into 5 slabs along x");
    assert_non_null(strstr(err.msg, "5 groups (k-d cuts 5)"));
    req.ranks = 4;
    assert_int_equal(layout_init(&req, &few, &lay, &err), 0);
    /* 3x2x2: two cells along x take G = 2, not 3; 6 = 3 x 2 fails at the root. */
    req = (layout_request){3, 0, 1, 64, 64};
    assert_error(layout_init(&req, &w, &lay, &err), &err, "cannot be cut into 3 slabs");
    req.ranks = 6;
    assert_error(layout_init(&req, &w, &lay, &err), &err, "6 groups (k-d cuts 3x2)");

    ivr_volume_info flat = volume(97, 64, 1);
    req = (layout_request){1, 0, 1, 64, 64};
    assert_error(layout_init(&req, &flat, &lay, &err), &err, "fewer than 2 voxels along z");
}

/* 5x5x5 = 4 cells per axis. 64 ranks, i = 6: one group, stride 4 fits;
 * 128 ranks, i = 6: two bricks of 2 cells along x, thinner than stride 4. */
static void test_thin_bricks(void **state) {
    (void)state;
    ivr_volume_info v = volume(5, 5, 5);
    ivr_layout lay;
    ivr_err err = {0};
    layout_request req = {
        .ranks = 64, .interleave = 6, .volume_interleave = 1, .width = 64, .height = 64};
    assert_int_equal(layout_init(&req, &v, &lay, &err), 0);
    assert_int_equal(lay.lattice_stride[0], 4);
    req.ranks = 128;
    assert_error(layout_init(&req, &v, &lay, &err), &err, "bricks too thin for their ghosts");
    assert_non_null(strstr(err.msg, "2x4x4 cells"));
    assert_non_null(strstr(err.msg, "stride 4x4x4"));
    /* Without volume interleaving every member has stride 1. */
    req.volume_interleave = 0;
    assert_int_equal(layout_init(&req, &v, &lay, &err), 0);
    assert_int_equal(lay.lattice_stride[0], 1);
}

/* ---- member lattices ---- */

static void expect_lattice(const ivr_layout *lay, int local, int sx, int sy, int sz, int ox, int oy,
                           int oz) {
    ivr_member m;
    layout_member(lay, 0, local, &m);
    int want[6] = {sx, sy, sz, ox, oy, oz};
    for (int a = 0; a < 3; a++) {
        if (m.stride[a] != want[a] || m.offset[a] != want[3 + a])
            fail_msg("i=%d local %d axis %d: stride %d offset %d, want %d %d", lay->interleave,
                     local, a, m.stride[a], m.offset[a], want[a], want[3 + a]);
        assert_int_equal(lay->lattice_stride[a], want[a]);
    }
    int max = sx > sy ? sx : sy;
    assert_int_equal(m.step_scale, max > sz ? max : sz);
}

static void test_lattice_bits(void **state) {
    (void)state;
    ivr_volume_info v = volume(128, 128, 128);
    ivr_layout l0 = make_layout(&v, 8, 0, 1, 64, 64);
    expect_lattice(&l0, 0, 1, 1, 1, 0, 0, 0);
    ivr_layout l1 = make_layout(&v, 8, 1, 1, 64, 64);
    expect_lattice(&l1, 0, 2, 1, 1, 0, 0, 0);
    expect_lattice(&l1, 1, 2, 1, 1, 1, 0, 0);
    ivr_layout l2 = make_layout(&v, 8, 2, 1, 64, 64);
    expect_lattice(&l2, 0, 2, 2, 1, 0, 0, 0);
    expect_lattice(&l2, 1, 2, 2, 1, 1, 0, 0);
    expect_lattice(&l2, 2, 2, 2, 1, 0, 1, 0);
    expect_lattice(&l2, 3, 2, 2, 1, 1, 1, 0);
    ivr_layout l3 = make_layout(&v, 8, 3, 1, 64, 64);
    for (int m = 0; m < 8; m++)
        expect_lattice(&l3, m, 2, 2, 2, m & 1, (m >> 1) & 1, (m >> 2) & 1);
    /* Bit 3 returns to x as its second, more significant bit. */
    ivr_layout l4 = make_layout(&v, 16, 4, 1, 64, 64);
    expect_lattice(&l4, 8, 4, 2, 2, 2, 0, 0);
    expect_lattice(&l4, 9, 4, 2, 2, 3, 0, 0);
    expect_lattice(&l4, 14, 4, 2, 2, 2, 1, 1);
    /* Exact mode: stride 1, whatever i. */
    ivr_layout off = make_layout(&v, 8, 3, 0, 64, 64);
    expect_lattice(&off, 5, 1, 1, 1, 0, 0, 0);
}

static void expect_axis(const ivr_member *m, int a, int first, int count, int src_lo, int src_hi) {
    if (m->first_voxel[a] != first || m->held_dims[a] != count || m->source.lo[a] != src_lo ||
        m->source.hi[a] != src_hi)
        fail_msg("local %d axis %d: first %d count %d source [%d,%d), want %d %d [%d,%d)", m->local,
                 a, m->first_voxel[a], m->held_dims[a], m->source.lo[a], m->source.hi[a], first,
                 count, src_lo, src_hi);
    assert_int_equal(m->lattice_lo[a] * m->stride[a] + m->offset[a], first);
}

/* Hand-computed held boxes on 97x64x80, 4 ranks, i = 1 (bricks x [0,48)
 * and [48,96); stride 2 along x). */
static void test_lattice_held_exact(void **state) {
    (void)state;
    ivr_volume_info v = odd_volume();
    ivr_layout lay = make_layout(&v, 4, 1, 1, 64, 64);
    ivr_member m;
    /* Upper brick, even lattice: 48 is on it, 46 is the gradient point;
     * 96 is on it and the last point of the volume. */
    layout_member(&lay, 1, 0, &m);
    expect_axis(&m, 0, 46, 26, 45, 97);
    /* Odd lattice: 47 covers 48, 45 for gradients; 97 does not exist, so
     * the last held point is 95. */
    layout_member(&lay, 1, 1, &m);
    expect_axis(&m, 0, 45, 26, 44, 97);
    /* Lower brick [0, 48]: even 0..50, odd 1..51 (49 covers 48, 51 more). */
    layout_member(&lay, 0, 0, &m);
    expect_axis(&m, 0, 0, 26, 0, 52);
    layout_member(&lay, 0, 1, &m);
    expect_axis(&m, 0, 1, 26, 0, 53);
    /* Untouched axes: the brick plus one ghost layer, clamped. y: [0, 63]
     * whole; z (group 1 is z cells [0, 79) too: only x split) whole. */
    expect_axis(&m, 1, 0, 64, 0, 64);
    expect_axis(&m, 2, 0, 80, 0, 80);
    assert_int_equal(m.held_voxels, (size_t)26 * 64 * 80);
    assert_int_equal(m.step_scale, 2);
    assert_near(m.world_origin[0], -3 + 1 * 0.5, 1e-12);
    assert_near(m.world_spacing[0], 1.0, 1e-12);
    assert_near(m.world_spacing[1], 1.0, 1e-12);
    assert_near(m.world_spacing[2], 0.8, 1e-12);

    /* Stride 1 (i = 0, 8 bricks): the brick plus one ghost per side. */
    ivr_layout l8 = make_layout(&v, 8, 0, 1, 64, 64);
    layout_member(&l8, 4, 0, &m); /* x [48,96) y [0,31) z [0,39) */
    expect_axis(&m, 0, 47, 50, 47, 97);
    expect_axis(&m, 1, 0, 33, 0, 33);
    expect_axis(&m, 2, 0, 41, 0, 41);
    assert_near(m.world_origin[0], -3 + 47 * 0.5, 1e-12);
    assert_near(m.world_origin[2], 5, 1e-12);
}

/* Over the M members the lattice points in a brick partition its voxels,
 * and the member that owns a voxel holds it with its gradient neighbours. */
static void check_partition(const ivr_layout *lay) {
    for (int g = 0; g < lay->groups; g++) {
        ivr_brick b;
        layout_brick(lay, g, &b);
        ivr_member *m = calloc((size_t)lay->members, sizeof *m);
        assert_non_null(m);
        size_t inside = 0;
        for (int k = 0; k < lay->members; k++)
            layout_member(lay, g, k, &m[k]);
        for (int z = b.voxels.lo[2]; z < b.voxels.hi[2]; z++)
            for (int y = b.voxels.lo[1]; y < b.voxels.hi[1]; y++)
                for (int x = b.voxels.lo[0]; x < b.voxels.hi[0]; x++) {
                    int p[3] = {x, y, z}, owners = 0;
                    for (int k = 0; k < lay->members; k++) {
                        int mine = 1;
                        for (int a = 0; a < 3; a++)
                            mine &= (p[a] - m[k].offset[a]) % m[k].stride[a] == 0;
                        if (!mine)
                            continue;
                        owners++;
                        for (int a = 0; a < 3; a++) {
                            int s = m[k].stride[a], first = m[k].first_voxel[a];
                            int last = first + s * (m[k].held_dims[a] - 1);
                            int lo = p[a] - s < 0 ? p[a] : p[a] - s;
                            int hi = p[a] + s > lay->dims[a] - 1 ? p[a] : p[a] + s;
                            if (lo < first || hi > last)
                                fail_msg("G=%d M=%d: voxel %d,%d,%d (axis %d) not held with its "
                                         "neighbours by member %d: [%d, %d]",
                                         lay->groups, lay->members, x, y, z, a, k, first, last);
                            /* The tent footprint +-(s - 1) of every held point, clamped. */
                            int src_lo = first - (s - 1) < 0 ? 0 : first - (s - 1);
                            int src_hi = last + s > lay->dims[a] ? lay->dims[a] : last + s;
                            assert_int_equal(m[k].source.lo[a], src_lo);
                            assert_int_equal(m[k].source.hi[a], src_hi);
                        }
                    }
                    if (owners != 1)
                        fail_msg("voxel %d,%d,%d has %d owners", x, y, z, owners);
                    inside++;
                }
        assert_int_equal(inside, (size_t)(b.cell_hi[0] - b.cell_lo[0] + 1) *
                                     (b.cell_hi[1] - b.cell_lo[1] + 1) *
                                     (b.cell_hi[2] - b.cell_lo[2] + 1));
        free(m);
    }
}

static void test_lattice_partition(void **state) {
    (void)state;
    ivr_volume_info v = odd_volume();
    for (int i = 0; i <= 3; i++) {
        ivr_layout lay = make_layout(&v, 8, i, 1, 64, 64);
        check_partition(&lay);
    }
    ivr_volume_info small = volume(33, 20, 27);
    for (int i = 0; i <= 6; i++) {
        ivr_layout lay = make_layout(&small, 64, i, 1, 64, 64);
        check_partition(&lay);
    }
}

/* Members with the same local ID in neighbouring groups sample one global
 * lattice: their held points agree on the residue class. */
static void test_lattice_global(void **state) {
    (void)state;
    ivr_volume_info v = odd_volume();
    ivr_layout lay = make_layout(&v, 16, 2, 1, 64, 64); /* 4 groups of 4 */
    for (int k = 0; k < 4; k++)
        for (int g = 0; g < 4; g++) {
            ivr_member m;
            layout_member(&lay, g, k, &m);
            for (int a = 0; a < 3; a++)
                assert_int_equal((m.first_voxel[a] - m.offset[a]) % m.stride[a], 0);
        }
    /* Group 2's brick starts at cell 48 in x; local 1 (odd x) starts at 45,
     * not at 48 + 1 as a brick-relative lattice would. */
    ivr_member m;
    layout_member(&lay, 2, 1, &m);
    assert_int_equal(m.first_voxel[0], 45);
}

/* 128^3 on 8 ranks: S^3/N = 64^3 voxels plus ghosts whatever i is. */
static void test_memory_invariant(void **state) {
    (void)state;
    ivr_volume_info v = volume(128, 128, 128);
    double share = 128.0 * 128 * 128 / 8;
    for (int i = 0; i <= 3; i++) {
        ivr_layout lay = make_layout(&v, 8, i, 1, 64, 64);
        for (int r = 0; r < 8; r++) {
            ivr_member m;
            layout_member(&lay, layout_group_of(&lay, r), layout_local_of(&lay, r), &m);
            assert_int_equal(m.held_voxels,
                             (size_t)m.held_dims[0] * m.held_dims[1] * m.held_dims[2]);
            if (m.held_voxels < share || m.held_voxels > 1.10 * share)
                fail_msg("i=%d rank %d holds %zu voxels, share %.0f", i, r, m.held_voxels, share);
        }
    }
    /* Any N: 6 and 12 ranks on 256^3 within 10 % of S^3/N for every i (on
     * 128^3 the ghost layers of a 3-way cut's 42-cell slabs alone cost 6 %). */
    ivr_volume_info big = volume(256, 256, 256);
    const int any_n[2] = {6, 12};
    for (int t = 0; t < 2; t++)
        for (int i = 0; any_n[t] % (1 << i) == 0; i++) {
            ivr_layout lay = make_layout(&big, any_n[t], i, 1, 64, 64);
            double part = 256.0 * 256 * 256 / any_n[t];
            for (int r = 0; r < any_n[t]; r++) {
                ivr_member m;
                layout_member(&lay, layout_group_of(&lay, r), layout_local_of(&lay, r), &m);
                if (m.held_voxels < 0.9 * part || m.held_voxels > 1.10 * part)
                    fail_msg("N=%d i=%d rank %d holds %zu voxels, share %.0f", any_n[t], i, r,
                             m.held_voxels, part);
            }
        }
    /* i = 3 is exact: 64 lattice points per axis. */
    ivr_layout l3 = make_layout(&v, 8, 3, 1, 64, 64);
    ivr_member m;
    layout_member(&l3, 0, 7, &m);
    assert_int_equal(m.held_voxels, (size_t)64 * 64 * 64);
    assert_int_equal(m.source.lo[0], 0);
    assert_int_equal(m.source.hi[0], 128);
    /* Volume interleaving off: every member holds the whole group brick,
     * M times more. */
    ivr_layout off = make_layout(&v, 8, 3, 0, 64, 64);
    for (int k = 0; k < 8; k++) {
        layout_member(&off, 0, k, &m);
        assert_int_equal(m.held_voxels, (size_t)128 * 128 * 128);
        assert_int_equal(m.step_scale, 1);
        assert_int_equal(m.first_voxel[0], 0);
        assert_near(m.world_spacing[0], 1, 0);
    }
}

/* Exact mode: every member of a group holds the same stride-1 box. */
static void test_whole_brick_mode(void **state) {
    (void)state;
    ivr_volume_info v = odd_volume();
    ivr_layout lay = make_layout(&v, 8, 1, 0, 64, 64);
    ivr_member ref, m;
    layout_member(&lay, 2, 0, &ref); /* x [48,96) z [0,39) */
    expect_axis(&ref, 0, 47, 50, 47, 97);
    expect_axis(&ref, 1, 0, 64, 0, 64);
    expect_axis(&ref, 2, 0, 41, 0, 41);
    layout_member(&lay, 2, 1, &m);
    assert_memory_equal(m.held_dims, ref.held_dims, sizeof m.held_dims);
    assert_memory_equal(m.first_voxel, ref.first_voxel, sizeof m.first_voxel);
    assert_memory_equal(&m.source, &ref.source, sizeof m.source);
}

/* ---- pixel interleaving ---- */

static void check_pixel_partition(const ivr_layout *lay, const ivr_camera *cam) {
    int w = lay->width, h = lay->height;
    int *owner = calloc((size_t)w * h, sizeof *owner);
    assert_non_null(owner);
    long long total = 0;
    for (int k = 0; k < lay->members; k++) {
        ivr_pixels p;
        layout_pixels(lay, cam, k, &p);
        assert_int_equal(p.local, k);
        assert_int_equal(p.lattice.compact[0],
                         (w - p.lattice.offset[0] + p.lattice.stride[0] - 1) / p.lattice.stride[0]);
        assert_int_equal(p.lattice.compact[1],
                         (h - p.lattice.offset[1] + p.lattice.stride[1] - 1) / p.lattice.stride[1]);
        assert_int_equal(p.lattice.stride[0] * p.lattice.stride[1], lay->members);
        total += (long long)p.lattice.compact[0] * p.lattice.compact[1];
        for (int v = 0; v < p.lattice.compact[1]; v++)
            for (int u = 0; u < p.lattice.compact[0]; u++) {
                int px = p.lattice.stride[0] * u + p.lattice.offset[0],
                    py = p.lattice.stride[1] * v + p.lattice.offset[1];
                assert_true(px < w && py < h);
                owner[(size_t)py * w + px]++;
            }
    }
    assert_int_equal(total, (long long)w * h);
    for (int i = 0; i < w * h; i++)
        if (owner[i] != 1)
            fail_msg("i=%d: pixel %d,%d owned %d times", lay->interleave, i % w, i / w, owner[i]);
    free(owner);
}

static void test_pixel_partition(void **state) {
    (void)state;
    ivr_volume_info v = odd_volume();
    int sizes[3][2] = {{37, 23}, {64, 64}, {17, 40}};
    for (int s = 0; s < 3; s++)
        for (int i = 0; i <= 4; i++) {
            ivr_layout lay = make_layout(&v, 16, i, 1, sizes[s][0], sizes[s][1]);
            for (int c = 0; c < 4; c++) {
                ivr_camera cam = random_camera(&lay, c & 1);
                check_pixel_partition(&lay, &cam);
            }
        }
}

/* Default view looks down -z with x to the right and y up. */
static void test_pixel_first_axis(void **state) {
    (void)state;
    ivr_volume_info wide = volume(200, 20, 20), tall = volume(20, 200, 20);
    for (int vi = 0; vi <= 1; vi++) {
        ivr_layout lw = make_layout(&wide, 4, 1, vi, 64, 64);
        ivr_camera cw = view_camera(&lw, 0, 0, 0, 0, 1);
        ivr_screen_box r;
        layout_volume_rect(&lw, &cw, &r);
        assert_true(r.x1 - r.x0 > r.y1 - r.y0);
        ivr_pixels p;
        layout_pixels(&lw, &cw, 1, &p);
        assert_int_equal(p.first_axis, 0);
        assert_int_equal(p.lattice.stride[0], 2);
        assert_int_equal(p.lattice.stride[1], 1);
        assert_int_equal(p.lattice.offset[0], 1);
        assert_int_equal(p.lattice.compact[0], 32);
        assert_int_equal(p.lattice.compact[1], 64);

        ivr_layout lt = make_layout(&tall, 16, 3, vi, 64, 48);
        ivr_camera ct = view_camera(&lt, 0, 0, 1, 40, 1);
        layout_pixels(&lt, &ct, 5, &p); /* bits 1 0 1: rows, columns, rows */
        assert_int_equal(p.first_axis, 1);
        assert_int_equal(p.lattice.stride[0], 2);
        assert_int_equal(p.lattice.stride[1], 4);
        assert_int_equal(p.lattice.offset[0], 0);
        assert_int_equal(p.lattice.offset[1], 3);
        assert_int_equal(p.lattice.compact[0], 32);
        assert_int_equal(p.lattice.compact[1], 12);
    }
    /* A cube seen head-on in a square image: equal sides, columns first. */
    ivr_volume_info cube = volume(32, 32, 32);
    ivr_layout lc = make_layout(&cube, 4, 2, 1, 64, 64);
    ivr_camera cc = view_camera(&lc, 0, 0, 0, 0, 1);
    ivr_pixels p;
    layout_pixels(&lc, &cc, 2, &p);
    assert_int_equal(p.first_axis, 0);
    assert_int_equal(p.lattice.offset[0], 0);
    assert_int_equal(p.lattice.offset[1], 1);
    /* Zoomed in so the volume overflows the image: clamped to it. */
    ivr_layout lz = make_layout(&wide, 4, 1, 1, 64, 32);
    ivr_camera cz = view_camera(&lz, 0, 0, 0, 0, 8);
    ivr_screen_box r;
    layout_volume_rect(&lz, &cz, &r);
    assert_near(r.x0, 0, 0);
    assert_near(r.x1, 64, 0);
    assert_true(r.y1 - r.y0 <= 32);
}

static void test_image_too_small(void **state) {
    (void)state;
    ivr_volume_info v = volume(64, 64, 64);
    ivr_layout lay;
    ivr_err err = {0};
    layout_request req = {.ranks = 8,
                          .interleave = 3,
                          .volume_interleave = 1,
                          .width = 3,
                          .height = 100}; /* 4 x 2 or 2 x 4 pixel sets */
    assert_error(layout_init(&req, &v, &lay, &err), &err, "3x100 image is too small");
    req.width = 4;
    assert_int_equal(layout_init(&req, &v, &lay, &err), 0);
}

/* ---- brick footprints ---- */

static int nearest_compact(double x, int stride, int offset, int count) {
    int u = (int)lround((x - 0.5 - offset) / stride);
    return u < 0 ? 0 : u >= count ? count - 1 : u;
}

static void check_footprint(const ivr_layout *lay, const ivr_camera *cam, int local) {
    ivr_pixels p;
    layout_pixels(lay, cam, local, &p);
    for (int g = 0; g < lay->groups; g++) {
        ivr_brick b;
        ivr_rect r;
        layout_brick(lay, g, &b);
        layout_brick_rect(cam, &p, &b, &r);
        assert_true(r.x0 >= 0 && r.x1 <= p.lattice.compact[0] && r.y0 >= 0 &&
                    r.y1 <= p.lattice.compact[1]);
        for (int n = 0; n < 200; n++) {
            double q[3], x, y;
            for (int a = 0; a < 3; a++)
                q[a] = b.world_lo[a] + rnd() * (b.world_hi[a] - b.world_lo[a]);
            if (!camera_project(cam, q, &x, &y) || x < 0 || y < 0 || x >= lay->width ||
                y >= lay->height)
                continue;
            int u =
                nearest_compact(x, p.lattice.stride[0], p.lattice.offset[0], p.lattice.compact[0]);
            int v =
                nearest_compact(y, p.lattice.stride[1], p.lattice.offset[1], p.lattice.compact[1]);
            if (u < r.x0 || u >= r.x1 || v < r.y0 || v >= r.y1)
                fail_msg("group %d: point at %g,%g (compact %d,%d) outside [%d,%d)x[%d,%d)", g, x,
                         y, u, v, r.x0, r.x1, r.y0, r.y1);
        }
        /* Rays through compact pixels outside the footprint miss the brick. */
        for (int v = 0; v < p.lattice.compact[1]; v++)
            for (int u = 0; u < p.lattice.compact[0]; u++) {
                if (u >= r.x0 && u < r.x1 && v >= r.y0 && v < r.y1)
                    continue;
                double o[3], d[3], t0, t1;
                camera_ray(cam, p.lattice.stride[0] * u + p.lattice.offset[0],
                           p.lattice.stride[1] * v + p.lattice.offset[1], o, d);
                if (ray_box(o, d, b.world_lo, b.world_hi, &t0, &t1) && t1 > 0)
                    fail_msg("group %d: ray of compact pixel %d,%d hits the brick", g, u, v);
            }
    }
}

static void test_brick_footprint(void **state) {
    (void)state;
    ivr_volume_info v = odd_volume();
    ivr_layout lay = make_layout(&v, 32, 2, 1, 64, 48); /* 8 groups of 4 */
    for (int c = 0; c < 24; c++) {
        ivr_camera cam = random_camera(&lay, c & 1);
        check_footprint(&lay, &cam, c % 4);
    }
    /* Zoomed in: footprints are clamped to the compact image. */
    ivr_camera zoomed = view_camera(&lay, 30, 20, 1, 40, 4);
    check_footprint(&lay, &zoomed, 3);
}

/* A perspective eye inside the volume sees bricks behind it: whole image. */
static void test_footprint_behind_eye(void **state) {
    (void)state;
    ivr_volume_info v = volume(64, 64, 64);
    ivr_layout lay = make_layout(&v, 2, 0, 1, 40, 30);
    camera_request req;
    memset(&req, 0, sizeof req);
    req.has_eye = req.has_center = 1;
    double eye[3] = {10, 30, 30}, center[3] = {60, 30, 30};
    memcpy(req.eye, eye, sizeof eye);
    memcpy(req.center, center, sizeof center);
    req.perspective = 1;
    req.fov_deg = 60;
    double lo[3], hi[3];
    volume_box(&lay, lo, hi);
    ivr_camera cam;
    ivr_err err = {0};
    assert_int_equal(camera_setup(&req, lo, hi, 40, 30, &cam, &err), 0);
    ivr_pixels p;
    layout_pixels(&lay, &cam, 0, &p);
    ivr_screen_box s;
    layout_volume_rect(&lay, &cam, &s);
    assert_near(s.x1 - s.x0, 40, 0);
    assert_near(s.y1 - s.y0, 30, 0);
    ivr_brick b;
    ivr_rect r;
    layout_brick(&lay, 0, &b);
    layout_brick_rect(&cam, &p, &b, &r);
    assert_int_equal(r.x0, 0);
    assert_int_equal(r.x1, 40);
    assert_int_equal(r.y0, 0);
    assert_int_equal(r.y1, 30);
    /* The brick in front, x >= 31, is wholly ahead of the eye. */
    layout_brick(&lay, 1, &b);
    layout_brick_rect(&cam, &p, &b, &r);
    assert_true(r.x1 - r.x0 <= 40 && r.x1 > r.x0);
    /* A brick entirely behind an orthographic view is still projected. */
    ivr_camera ortho = view_camera(&lay, 90, 0, 0, 0, 1); /* looks down -x */
    layout_brick(&lay, 0, &b);
    layout_brick_rect(&ortho, &p, &b, &r);
    assert_true(r.x1 > r.x0 && r.y1 > r.y0);
}

/* ---- compositing schedule ---- */

static void expect_round(const ivr_schedule *s, int k, int factor, int digit, int place, int axis) {
    if (s->factor[k] != factor || s->digit[k] != digit || s->place[k] != place ||
        s->axis[k] != axis)
        fail_msg("group %d round %d: factor %d digit %d place %d axis %d, want %d %d %d %d",
                 s->group, k, s->factor[k], s->digit[k], s->place[k], s->axis[k], factor, digit,
                 place, axis);
}

static void test_schedule_exact(void **state) {
    (void)state;
    ivr_volume_info v = odd_volume();
    ivr_layout lay = make_layout(&v, 16, 1, 1, 64, 64); /* 8 groups of 2 */
    ivr_camera cam = view_camera(&lay, 30, 20, 0, 0, 1);
    ivr_schedule s;
    layout_schedule(&lay, &cam, 11, &s); /* group 5 = 101b, local 1 */
    assert_int_equal(s.group, 5);
    assert_int_equal(s.local, 1);
    assert_int_equal(s.stages, 3);
    /* Binary swap: round k pairs group 5 with 5 ^ (1 << k) = 4, 7, 1; the
     * deepest cut (y) first, then z, then the root's x. */
    expect_round(&s, 0, 2, 1, 1, 1);
    expect_round(&s, 1, 2, 0, 2, 2);
    expect_round(&s, 2, 2, 1, 4, 0);
    int partner[3] = {4, 7, 1};
    for (int k = 0; k < 3; k++) {
        assert_int_equal(layout_partner_rank(&lay, &s, k, 1 - s.digit[k]), partner[k] * 2 + 1);
        assert_int_equal(layout_partner_rank(&lay, &s, k, s.digit[k]), 11);
    }
    /* The eye sits at +x +y +z of the centre: rays go high to low on every
     * axis, so the upper slabs are in front. */
    for (int k = 0; k < 3; k++)
        assert_int_equal(s.front[k], 1);
    ivr_camera back = view_camera(&lay, 210, -20, 1, 40, 1);
    layout_schedule(&lay, &back, 11, &s);
    for (int k = 0; k < 3; k++)
        assert_int_equal(s.front[k], 0);
    /* 12 groups = 3 x 2 x 2: group 7 has digits 1, 1, 1 (root first); its
     * last round blends groups 3, 7, 11 along x. */
    ivr_layout l12 = make_layout(&v, 12, 0, 1, 64, 64);
    layout_schedule(&l12, &cam, 7, &s);
    assert_int_equal(s.stages, 3);
    expect_round(&s, 0, 2, 1, 1, 1);
    expect_round(&s, 1, 2, 1, 2, 2);
    expect_round(&s, 2, 3, 1, 4, 0);
    for (int j = 0; j < 3; j++)
        assert_int_equal(layout_partner_rank(&l12, &s, 2, j), 3 + 4 * j);
    assert_int_equal(s.front[2], 2);
    layout_schedule(&l12, &back, 7, &s);
    assert_int_equal(s.front[2], 0);
    /* A perspective eye inside the middle slab along x meets it first. */
    camera_request req;
    memset(&req, 0, sizeof req);
    req.has_eye = req.has_center = 1;
    req.perspective = 1;
    req.fov_deg = 60;
    double eye[3] = {-3 + 40 * 0.5, 30, 20}, center[3] = {40, 30, 20};
    memcpy(req.eye, eye, sizeof eye);
    memcpy(req.center, center, sizeof center);
    double lo[3], hi[3];
    volume_box(&l12, lo, hi);
    ivr_camera inside;
    ivr_err err = {0};
    assert_int_equal(camera_setup(&req, lo, hi, 64, 64, &inside, &err), 0);
    layout_schedule(&l12, &inside, 7, &s);
    assert_int_equal(s.front[2], 1);
    /* The order that starts at slab 1 of 3: 1, 0, 2. */
    assert_int_equal(layout_view_slab(1, 0), 1);
    assert_int_equal(layout_view_slab(1, 1), 0);
    assert_int_equal(layout_view_slab(1, 2), 2);
    /* One group: no rounds. */
    ivr_layout one = make_layout(&v, 4, 2, 1, 64, 64);
    layout_schedule(&one, &cam, 3, &s);
    assert_int_equal(s.stages, 0);
}

/* World box of slab j of round k of group g: the groups that share g's
 * digits above the round's level and have digit j at it. */
static void slab_box(const ivr_layout *lay, const ivr_schedule *s, int k, int j, double lo[3],
                     double hi[3]) {
    for (int a = 0; a < 3; a++) {
        lo[a] = INFINITY;
        hi[a] = -INFINITY;
    }
    const int block = s->place[k] * s->factor[k];
    for (int h = 0; h < lay->groups; h++) {
        if (h / block != s->group / block || h / s->place[k] % s->factor[k] != j)
            continue;
        ivr_brick b;
        layout_brick(lay, h, &b);
        for (int a = 0; a < 3; a++) {
            lo[a] = fmin(lo[a], b.world_lo[a]);
            hi[a] = fmax(hi[a], b.world_hi[a]);
        }
    }
}

/* Brute force: a ray through two slabs of a round meets the one earlier in
 * the view order first. Returns the number of ray/slab-pair tests made. */
static int check_order(const ivr_layout *lay, const ivr_camera *cam, int rays) {
    int checked = 0;
    for (int g = 0; g < lay->groups; g++) {
        ivr_schedule sched;
        layout_schedule(lay, cam, g * lay->members, &sched);
        for (int k = 0; k < sched.stages; k++) {
            if (sched.digit[k] != 0)
                continue; /* one check per node */
            const int f = sched.factor[k];
            for (int p = 0; p < f; p++)
                for (int q = p + 1; q < f; q++) {
                    double flo[3], fhi[3], blo[3], bhi[3];
                    slab_box(lay, &sched, k, layout_view_slab(sched.front[k], p), flo, fhi);
                    slab_box(lay, &sched, k, layout_view_slab(sched.front[k], q), blo, bhi);
                    for (int n = 0; n < rays; n++) {
                        double o[3], d[3], f0, f1, b0, b1;
                        camera_ray(cam, rnd() * lay->width, rnd() * lay->height, o, d);
                        if (!ray_box(o, d, flo, fhi, &f0, &f1) ||
                            !ray_box(o, d, blo, bhi, &b0, &b1))
                            continue;
                        /* Only the part of the ray ahead of its origin counts. */
                        f0 = fmax(f0, 0);
                        b0 = fmax(b0, 0);
                        if (f1 - f0 < 1e-6 || b1 - b0 < 1e-6)
                            continue;
                        if (!(f1 <= b0 + 1e-9))
                            fail_msg("G=%d group %d round %d (axis %d, front %d): slab at "
                                     "position %d [%g, %g] after position %d [%g, %g]",
                                     lay->groups, g, k, sched.axis[k], sched.front[k], p, f0, f1, q,
                                     b0, b1);
                        checked++;
                    }
                }
        }
    }
    return checked;
}

/* A perspective camera with its eye at a random point of the volume's box
 * (front slabs in the middle of a cut). */
static ivr_camera inside_camera(const ivr_layout *lay) {
    camera_request req;
    memset(&req, 0, sizeof req);
    req.has_eye = req.has_center = 1;
    req.perspective = 1;
    req.fov_deg = 60 + 40 * rnd();
    req.zoom = 1;
    double lo[3], hi[3];
    volume_box(lay, lo, hi);
    for (int a = 0; a < 3; a++) {
        req.eye[a] = lo[a] + rnd() * (hi[a] - lo[a]);
        req.center[a] = lo[a] + rnd() * (hi[a] - lo[a]);
    }
    req.center[0] += 1e-3; /* never the eye */
    ivr_camera cam;
    ivr_err err = {0};
    if (camera_setup(&req, lo, hi, lay->width, lay->height, &cam, &err) != 0)
        fail_msg("camera_setup: %s", err.msg);
    return cam;
}

/* Every octant, orthographic and perspective, plus eyes inside the volume,
 * for G with unequal subtrees (3, 5, 6, 7, 12, 24) and powers of two. */
static void test_front_back_bruteforce(void **state) {
    (void)state;
    ivr_volume_info v = odd_volume();
    const int groups[] = {2, 3, 5, 6, 7, 8, 12, 24};
    for (size_t gi = 0; gi < sizeof groups / sizeof groups[0]; gi++) {
        ivr_layout lay = make_layout(&v, 2 * groups[gi], 1, 1, 48, 48);
        int checked = 0;
        for (int octant = 0; octant < 8; octant++)
            for (int perspective = 0; perspective <= 1; perspective++) {
                double az = 45 + 90 * (octant & 3), el = octant & 4 ? -35 : 35;
                ivr_camera cam = view_camera(&lay, az, el, perspective, 40, 1);
                checked += check_order(&lay, &cam, 40);
            }
        for (int c = 0; c < 6; c++) {
            ivr_camera cam = c < 3 ? random_camera(&lay, c & 1) : inside_camera(&lay);
            checked += check_order(&lay, &cam, 40);
        }
        if (checked < 100 * (groups[gi] - 1))
            fail_msg("G=%d: only %d ray tests", groups[gi], checked);
    }
    /* Partners of a round agree on its factor, axis and front, and each is
     * the slab its digit says. */
    const int sizes[] = {16, 24, 14};
    for (size_t si = 0; si < 3; si++) {
        ivr_layout lay = make_layout(&v, sizes[si], 1, 1, 48, 48);
        ivr_camera cam = inside_camera(&lay);
        for (int r = 0; r < lay.ranks; r++) {
            ivr_schedule a, b;
            layout_schedule(&lay, &cam, r, &a);
            for (int k = 0; k < a.stages; k++)
                for (int j = 0; j < a.factor[k]; j++) {
                    layout_schedule(&lay, &cam, layout_partner_rank(&lay, &a, k, j), &b);
                    assert_int_equal(b.digit[k], j);
                    assert_int_equal(b.local, a.local);
                    assert_int_equal(b.factor[k], a.factor[k]);
                    assert_int_equal(b.axis[k], a.axis[k]);
                    assert_int_equal(b.front[k], a.front[k]);
                    assert_int_equal(layout_partner_rank(&lay, &b, k, a.digit[k]), r);
                }
        }
    }
}

/* Brute force over whole bricks: in `order`, a brick earlier than another
 * is met first by every ray through both. */
static int check_group_order(const ivr_layout *lay, const ivr_camera *cam, const int *order,
                             int rays) {
    int checked = 0;
    for (int p = 0; p < lay->groups; p++)
        for (int q = p + 1; q < lay->groups; q++) {
            ivr_brick a, b;
            layout_brick(lay, order[p], &a);
            layout_brick(lay, order[q], &b);
            for (int n = 0; n < rays; n++) {
                double o[3], d[3], a0, a1, b0, b1;
                camera_ray(cam, rnd() * lay->width, rnd() * lay->height, o, d);
                if (!ray_box(o, d, a.world_lo, a.world_hi, &a0, &a1) ||
                    !ray_box(o, d, b.world_lo, b.world_hi, &b0, &b1))
                    continue;
                a0 = fmax(a0, 0);
                b0 = fmax(b0, 0);
                if (a1 - a0 < 1e-6 || b1 - b0 < 1e-6)
                    continue;
                if (!(a1 <= b0 + 1e-9))
                    fail_msg("G=%d: group %d (position %d) [%g, %g] after group %d (position %d) "
                             "[%g, %g]",
                             lay->groups, order[p], p, a0, a1, order[q], q, b0, b1);
                checked++;
            }
        }
    return checked;
}

/* The orders composite_run takes: per round the slabs from the schedule's
 * front (radix-k), or every group in k-d front-to-back order (direct send). */
static void test_composite_order(void **state) {
    (void)state;
    ivr_volume_info v = odd_volume();
    const int groups[] = {1, 2, 6, 7, 12, 24};
    for (size_t gi = 0; gi < sizeof groups / sizeof groups[0]; gi++) {
        ivr_layout lay = make_layout(&v, groups[gi], 0, 1, 48, 48);
        int order[24], seen[24], checked = 0;
        for (int c = 0; c < 24; c++) {
            ivr_camera cam =
                c < 16 ? view_camera(&lay, 45 + 90 * (c & 3), c & 4 ? -35 : 35, c >= 8, 40, 1)
                       : inside_camera(&lay);
            int n = layout_composite_order(&lay, &cam, lay.groups - 1, 1, order);
            assert_int_equal(n, lay.groups > 1 ? lay.groups : 0);
            memset(seen, 0, sizeof seen);
            for (int k = 0; k < n; k++)
                assert_int_equal(seen[order[k]]++, 0);
            checked += check_group_order(&lay, &cam, order, 20);
            ivr_schedule sched;
            layout_schedule(&lay, &cam, lay.groups - 1, &sched);
            n = layout_composite_order(&lay, &cam, lay.groups - 1, 0, order);
            for (int s = 0, k = 0; s < sched.stages; s++)
                for (int pos = 0; pos < sched.factor[s]; pos++, k++)
                    assert_int_equal(order[k], layout_view_slab(sched.front[s], pos));
            int sum = 0;
            for (int l = 0; l < lay.levels; l++)
                sum += lay.factor[l];
            assert_int_equal(n, sum);
        }
        if (lay.groups > 1 && checked < 50 * lay.groups)
            fail_msg("G=%d: only %d ray tests", lay.groups, checked);
    }
}

/* ---- summary ---- */

static void test_summary(void **state) {
    (void)state;
    ivr_volume_info v = volume(200, 20, 20);
    ivr_layout lay = make_layout(&v, 8, 3, 1, 64, 64);
    ivr_camera cam = view_camera(&lay, 0, 0, 0, 0, 1);
    ivr_layout_summary s;
    layout_summary(&lay, &cam, &s);
    assert_int_equal(s.ranks, 8);
    assert_int_equal(s.interleave, 3);
    assert_int_equal(s.groups, 1);
    assert_int_equal(s.members, 8);
    assert_int_equal(s.volume_interleave, 1);
    assert_int_equal(s.listed, 8);
    for (int a = 0; a < 3; a++)
        assert_int_equal(s.lattice_stride[a], 2);
    assert_int_equal(s.pixel_first_axis, 0);
    assert_int_equal(s.pixel_stride[0], 4);
    assert_int_equal(s.pixel_stride[1], 2);
    for (int m = 0; m < 8; m++) {
        ivr_member mem;
        ivr_pixels p;
        layout_member(&lay, 0, m, &mem);
        layout_pixels(&lay, &cam, m, &p);
        assert_memory_equal(s.member[m].lattice_offset, mem.offset, sizeof mem.offset);
        assert_memory_equal(s.member[m].pixel_offset, p.lattice.offset, sizeof p.lattice.offset);
        assert_memory_equal(s.member[m].compact, p.lattice.compact, sizeof p.lattice.compact);
    }
    assert_int_equal(s.member[6].pixel_offset[0], 2); /* bits 0 1 1: x+0, y+1, x+2 */
    assert_int_equal(s.member[6].pixel_offset[1], 1);
    /* Exact mode reports stride 1 and no lattice offsets. */
    ivr_layout off = make_layout(&v, 8, 3, 0, 64, 64);
    layout_summary(&off, &cam, &s);
    assert_int_equal(s.volume_interleave, 0);
    assert_int_equal(s.lattice_stride[0], 1);
    assert_int_equal(s.member[7].lattice_offset[0], 0);
    assert_int_equal(s.pixel_stride[0], 4);
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_groups_n8),
        cmocka_unit_test(test_groups_any_n),
        cmocka_unit_test(test_groups_errors),
        cmocka_unit_test(test_factorise),
        cmocka_unit_test(test_bricks_exact),
        cmocka_unit_test(test_bricks_proportional),
        cmocka_unit_test(test_bricks_balanced),
        cmocka_unit_test(test_bricks_tile),
        cmocka_unit_test(test_split_errors),
        cmocka_unit_test(test_thin_bricks),
        cmocka_unit_test(test_lattice_bits),
        cmocka_unit_test(test_lattice_held_exact),
        cmocka_unit_test(test_lattice_partition),
        cmocka_unit_test(test_lattice_global),
        cmocka_unit_test(test_memory_invariant),
        cmocka_unit_test(test_whole_brick_mode),
        cmocka_unit_test(test_pixel_partition),
        cmocka_unit_test(test_pixel_first_axis),
        cmocka_unit_test(test_image_too_small),
        cmocka_unit_test(test_brick_footprint),
        cmocka_unit_test(test_footprint_behind_eye),
        cmocka_unit_test(test_schedule_exact),
        cmocka_unit_test(test_front_back_bruteforce),
        cmocka_unit_test(test_composite_order),
        cmocka_unit_test(test_summary),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
