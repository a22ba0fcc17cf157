/* Unit tests for host/run/memory.c (the memory model, docs/design.md: Memory):
 * every part of one rank's model against a hand count of the buffers for
 * a small layout, the phases and the peak, the parts that depend on the
 * rank (gather on rank 0, compositing with several groups), the 16-bit
 * value-range scan and the opacity filter's tables; and the gather model
 * against what gather_init really allocates (MPI_COMM_SELF). The load
 * staging is checked against what the load really allocates, to the byte,
 * in tests/mpi/memlimit.sh. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include "composite/composite_image.h"
#include "plan/filter.h"
#include "output/gather.h"
#include "render/gradient.h"
#include "run/memory.h"
#include "input/tf.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static ivr_volume_info volume(int n, ivr_voxel_type type) {
    ivr_volume_info v;
    memset(&v, 0, sizeof v);
    for (int a = 0; a < 3; a++)
        v.dims[a] = n, v.spacing[a] = 1;
    v.type = type;
    snprintf(v.data_path, sizeof v.data_path, "unused.raw");
    return v;
}

static void make_layout(const ivr_volume_info *v, int ranks, int i, int w, int h, ivr_layout *lay) {
    layout_request req = {
        .ranks = ranks, .interleave = i, .volume_interleave = 1, .width = w, .height = h};
    ivr_err err = {0};
    if (layout_init(&req, v, lay, &err))
        fail_msg("layout: %s", err.msg);
}

static memory_model model_pre(const ivr_volume_info *v, const ivr_layout *lay, int rank, int filter,
                              int preintegrated) {
    range_request range = {0};
    memory_request req = {.info = v,
                          .lay = lay,
                          .filter = filter,
                          .range = &range,
                          .composite = COMPOSITE_AUTO,
                          .series = 0,
                          .gradients = 0,
                          .preintegrated = preintegrated};
    memory_model m;
    ivr_err err = {0};
    if (memory_model_rank(&req, rank, &m, &err))
        fail_msg("model: %s", err.msg);
    return m;
}

static memory_model model_with(const ivr_volume_info *v, const ivr_layout *lay, int rank,
                               int filter) {
    return model_pre(v, lay, rank, filter, 0);
}

static memory_model model(const ivr_volume_info *v, const ivr_layout *lay, int rank) {
    return model_with(v, lay, rank, FILTER_TENT);
}

/* The environment the parts read: a 1 MiB aggregator, one PoCL thread. */
static int setup(void **state) {
    (void)state;
    setenv("OMPI_MCA_io_ompio_bytes_per_agg", "1048576", 1);
    setenv("POCL_MAX_PTHREAD_COUNT", "1", 1);
    return 0;
}

/* Rank 0's memory file for a w x h screen and `ranks` header slots: its
 * 64-byte head, two RGB8 screens (to a cache line) and two frames' slots. */
static uint64_t screens_file(int w, int h, int ranks) {
    return 64 + (2 * (uint64_t)w * h * 3 + 63) / 64 * 64 + 2 * (uint64_t)ranks * 64;
}

/* One rank, 64^3 uint8 at 32x32: counted by hand. */
static void one_rank_by_hand(void **state) {
    (void)state;
    ivr_volume_info v = volume(64, IVR_U8);
    ivr_layout lay;
    make_layout(&v, 1, 0, 32, 32, &lay);
    memory_model m = model(&v, &lay, 0);
    const uint64_t *p = m.part;
    assert_int_equal(p[MEMORY_VOLUME], 64 * 64 * 64);
    /* a direct read lands in the voxels: only the kernels' weights, three
     * floats a stride per axis */
    assert_int_equal(p[MEMORY_LOAD], 3 * 3 * sizeof(float));
    /* 16 planes a read (a quarter of the held bytes), 64 rows each: the
     * aggregator's buffer holds at most those 64 KiB */
    assert_int_equal(p[MEMORY_MPI_IO], 2 * 16 * 4096 + 16 * 64 * 512);
    /* uint8 is scanned too, so that its statistics are measured: the whole
     * share in one chunk and 256 bins */
    assert_int_equal(p[MEMORY_RANGE], 64 * 64 * 64 + 256 * 8);
    /* 8^3 blocks: 10 bytes each; the scan's rows (64 + 2 * 64 * 8 + 2 * 8 * 8
     * floats, one thread) */
    uint64_t grid = 512 * 10 + 4 * (64 + 2 * 64 * 8 + 2 * 8 * 8);
    assert_int_equal(p[MEMORY_GRID], grid);
    /* the table's 256 entries (64 + 16 + 16 bytes each: device copy and
     * staging, the render context's copy, the table; the classification's
     * 257 counts) and the parsed function; the tent has no tables */
    uint64_t table = 256 * 64 + 257 * 4 + 256 * 16 + 256 * 16 + sizeof(tf_function);
    assert_int_equal(p[MEMORY_TABLE], table);
    assert_int_equal(p[MEMORY_IMAGES], 32 * 32 * 24);    /* device image, counts, their copy */
    assert_int_equal(p[MEMORY_COMPOSITE], 32 * 32 * 16); /* no rounds: the own partial image */
    /* the lattice, one rank's header, count and displacement, a row, the
     * tile and the memory file */
    assert_int_equal(p[MEMORY_GATHER], sizeof(ivr_pixel_lattice) + 24 + 8 + 3 * 32 + 32 * 32 * 3 +
                                           screens_file(32, 32, 1));
    assert_int_equal(p[MEMORY_RUNTIME], MEMORY_RUNTIME_BYTES);
    assert_int_equal(m.phase[MEMORY_SCAN], p[MEMORY_RANGE]);
    assert_int_equal(m.phase[MEMORY_LOADING], p[MEMORY_VOLUME] + p[MEMORY_LOAD] + p[MEMORY_MPI_IO]);
    assert_int_equal(m.phase[MEMORY_FRAMES], p[MEMORY_VOLUME] + grid + table + p[MEMORY_IMAGES] +
                                                 p[MEMORY_COMPOSITE] + p[MEMORY_GATHER]);
    uint64_t largest = m.phase[MEMORY_LOADING] > m.phase[MEMORY_FRAMES] ? m.phase[MEMORY_LOADING]
                                                                        : m.phase[MEMORY_FRAMES];
    assert_int_equal(m.peak, MEMORY_RUNTIME_BYTES + largest);
    /* --classification preintegrated: 256^2 nodes of 32 bytes on the device,
     * as many in staging, 16 in the built table; the running sums (5 doubles
     * an entry, 4 a node) */
    memory_model pre = model_pre(&v, &lay, 0, FILTER_TENT, 1);
    assert_int_equal(pre.part[MEMORY_TABLE], table + 256 * 256 * 80 + 256 * 40 + 256 * 32);
}

/* Rank 0 gathers every tile into its memory file; the others hold their
 * own tile and write their share of rank 0's screens in place. Two groups
 * composite in one round of radix 2. */
static void ranks_differ(void **state) {
    (void)state;
    ivr_volume_info v = volume(64, IVR_U8);
    ivr_layout lay;
    make_layout(&v, 2, 0, 32, 32, &lay);
    memory_model r0 = model(&v, &lay, 0), r1 = model(&v, &lay, 1);
    uint64_t common = sizeof(ivr_pixel_lattice) + 2 * (24 + 8) + 3 * 32;
    assert_int_equal(r0.part[MEMORY_GATHER], common + 32 * 32 * 3 + screens_file(32, 32, 2));
    assert_int_equal(r1.part[MEMORY_GATHER], common + 32 * 32 * 3 + 2 * 32 * 32 * 3 / 2);
    /* set-up: a blending row, a request and status pair each way, one
     * block, input, cursor and tally with its two rows, the order check */
    uint64_t setup = 4 * 32 * 4 + 2 * (sizeof(MPI_Request) + sizeof(MPI_Status)) +
                     sizeof(composite_block) + sizeof(void *) + sizeof(composite_cursor) +
                     sizeof(composite_tally) + 2 * 32 * 4 + 2;
    /* the image's memory file: head, image, the two counters' cache lines,
     * one partner's rectangle and count; the partners' addresses */
    uint64_t file = 64 + 32 * 32 * 16 + 128 + 4 * 4 + 8 + 2 * sizeof(void *);
    /* two slots of half the image and a header; the runs of one half */
    size_t runs = composite_scan_runs(32, 16) > composite_scan_runs(16, 32)
                      ? composite_scan_runs(32, 16)
                      : composite_scan_runs(16, 32);
    uint64_t messages = 2 * (16 + 16 * 32 * 16) + 3 * runs * 4 + 1;
    assert_int_equal(r0.part[MEMORY_COMPOSITE], setup + file + messages);
    assert_int_equal(r1.part[MEMORY_COMPOSITE], setup + file + messages);
    assert_true(r0.part[MEMORY_VOLUME] < 64 * 64 * 64); /* half the volume and a ghost layer */
}

/* 16-bit data: each rank scans its share in one chunk with a 64 Ki-bin
 * histogram before the load; a fixed range scans all the same (min, max
 * and the fill count are measured, only lo and hi are given). */
static void range_scan(void **state) {
    (void)state;
    ivr_volume_info v = volume(64, IVR_U16);
    ivr_layout lay;
    make_layout(&v, 4, 0, 32, 32, &lay);
    memory_model m = model(&v, &lay, 3);
    assert_int_equal(m.part[MEMORY_RANGE], 64 * 64 * 64 / 4 * 2 + 65536 * 8);
    assert_int_equal(m.phase[MEMORY_SCAN], m.part[MEMORY_RANGE]);
    range_request fixed = {.mode = RANGE_FIXED, .lo = 0, .hi = 1000};
    memory_request req = {.info = &v,
                          .lay = &lay,
                          .filter = FILTER_TENT,
                          .range = &fixed,
                          .composite = COMPOSITE_AUTO,
                          .series = 0,
                          .gradients = 0};
    ivr_err err = {0};
    assert_int_equal(memory_model_rank(&req, 3, &m, &err), 0);
    assert_int_equal(m.part[MEMORY_RANGE], 64 * 64 * 64 / 4 * 2 + 65536 * 8);
    /* Float data: the keyed bins for every --range (the auto transfer
     * function's marks come from them), and for auto the refining pass's
     * four sets of 65536 sub-bins beside them. */
    ivr_volume_info f = volume(64, IVR_F32);
    make_layout(&f, 4, 0, 32, 32, &lay);
    req.info = &f, req.lay = &lay;
    assert_int_equal(memory_model_rank(&req, 3, &m, &err), 0);
    assert_int_equal(m.part[MEMORY_RANGE], 64 * 64 * 64 / 4 * 4 + 65536 * 8);
    range_request full = {.mode = RANGE_FULL};
    req.range = &full;
    assert_int_equal(memory_model_rank(&req, 3, &m, &err), 0);
    assert_int_equal(m.part[MEMORY_RANGE], 64 * 64 * 64 / 4 * 4 + 65536 * 8);
    m = model(&f, &lay, 3);
    assert_int_equal(m.part[MEMORY_RANGE], 64 * 64 * 64 / 4 * 4 + 5 * 65536 * 8);
}

/* With member lattices the load stages slabs, work space and accumulators
 * (the opacity filter four channels, the tent one): the peak is the runtime
 * plus the larger of the load and the frames; the opacity filter's two
 * tables (4096 floats each for 16-bit data) and its span bounds (two per
 * span between entries) are in the tables part; a time
 * series holds the next step's load beside the frames. */
static void interleaved_peak(void **state) {
    (void)state;
    ivr_volume_info v = volume(64, IVR_U16);
    ivr_layout lay;
    make_layout(&v, 4, 2, 32, 32, &lay);
    for (int r = 0; r < 4; r++) {
        memory_model m = model(&v, &lay, r), o = model_with(&v, &lay, r, FILTER_OPACITY);
        assert_true(m.part[MEMORY_LOAD] > 0);
        assert_true(o.part[MEMORY_LOAD] > m.part[MEMORY_LOAD]);
        assert_int_equal(o.part[MEMORY_TABLE], m.part[MEMORY_TABLE] + 2 * 4096 * 4 + 2 * 4095 * 4);
        uint64_t largest = m.phase[MEMORY_LOADING] > m.phase[MEMORY_FRAMES]
                               ? m.phase[MEMORY_LOADING]
                               : m.phase[MEMORY_FRAMES];
        assert_int_equal(m.peak, MEMORY_RUNTIME_BYTES + largest);
        range_request range = {0};
        memory_request req = {.info = &v,
                              .lay = &lay,
                              .filter = FILTER_TENT,
                              .range = &range,
                              .composite = COMPOSITE_AUTO,
                              .series = 1,
                              .gradients = 0};
        memory_model s;
        ivr_err err = {0};
        assert_int_equal(memory_model_rank(&req, r, &s, &err), 0);
        assert_int_equal(s.phase[MEMORY_FRAMES],
                         m.phase[MEMORY_FRAMES] + m.phase[MEMORY_LOADING] + m.part[MEMORY_GRID]);
    }
}

/* --gradients packed: a shaded 8-bit brick's frames also hold its packed
 * gradients, gradient_bytes of the held lattice (4 bytes a voxel); other
 * types are shaded by sampling and hold nothing more. */
static void packed_gradients(void **state) {
    (void)state;
    for (int t = 0; t < 2; t++) {
        ivr_volume_info v = volume(64, t == 0 ? IVR_U8 : IVR_U16);
        ivr_layout lay;
        make_layout(&v, 2, 1, 32, 32, &lay);
        range_request range = {0};
        memory_request req = {.info = &v,
                              .lay = &lay,
                              .filter = FILTER_TENT,
                              .range = &range,
                              .composite = COMPOSITE_AUTO,
                              .series = 0,
                              .gradients = 1};
        memory_model m, plain = model(&v, &lay, 1);
        ivr_err err = {0};
        assert_int_equal(memory_model_rank(&req, 1, &m, &err), 0);
        ivr_member member;
        layout_member(&lay, layout_group_of(&lay, 1), layout_local_of(&lay, 1), &member);
        const size_t dims[3] = {(size_t)member.held_dims[0], (size_t)member.held_dims[1],
                                (size_t)member.held_dims[2]};
        uint64_t want = t == 0 ? 4 * (uint64_t)dims[0] * dims[1] * dims[2] : 0;
        assert_int_equal(gradient_bytes(dims), 4 * dims[0] * dims[1] * dims[2]);
        assert_int_equal(m.part[MEMORY_GRADIENTS], want);
        assert_int_equal(plain.part[MEMORY_GRADIENTS], 0);
        assert_int_equal(m.phase[MEMORY_FRAMES], plain.phase[MEMORY_FRAMES] + want);
    }
}

/* The group exchange's filter state is a band of rows (host/load/load.h): at
 * N = 8, i = 3 on 512^3 uint8 with the opacity filter every rank's load
 * staging is the slab (at most V/4), the z accumulators of all 8 lattices
 * over its band (4 slots x 4 channels x 4 bytes a point of 1/8 of a held
 * plane, 256 held planes: V/4), the X pass of one plane of the band and
 * the taps: under 0.6 V. Finishing whole planes of every lattice it was
 * 2.5 V. */
static void exchange_staging_by_band(void **state) {
    (void)state;
    ivr_volume_info v = volume(512, IVR_U8);
    ivr_layout lay;
    make_layout(&v, 8, 3, 256, 256, &lay);
    for (int r = 0; r < 8; r++) {
        memory_model m = model_with(&v, &lay, r, FILTER_OPACITY);
        assert_true(m.part[MEMORY_LOAD] > m.part[MEMORY_VOLUME] / 4);
        assert_true(m.part[MEMORY_LOAD] < m.part[MEMORY_VOLUME] * 6 / 10);
    }
}

/* gather_init on one rank allocates what gather_buffer_bytes says. */
static void gather_as_allocated(void **state) {
    (void)state;
    ivr_pixel_lattice lat = {{1, 1}, {0, 0}, {0, 0}};
    gather_ctx g;
    ivr_err err = {0};
    assert_int_equal(gather_init(&g, MPI_COMM_SELF, 40, 24, &lat, 1, &err), 0);
    assert_int_equal(gather_held_bytes(&g), gather_buffer_bytes(0, 1, 40, 24, &lat, 1));
    gather_free(&g);
    assert_int_equal(gather_held_bytes(&g), 0);
}

int main(int argc, char **argv) {
    MPI_Init(&argc, &argv);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(one_rank_by_hand),
        cmocka_unit_test(ranks_differ),
        cmocka_unit_test(range_scan),
        cmocka_unit_test(interleaved_peak),
        cmocka_unit_test(gather_as_allocated),
        cmocka_unit_test(packed_gradients),
        cmocka_unit_test(exchange_staging_by_band),
    };
    int failed = cmocka_run_group_tests(tests, setup, NULL);
    MPI_Finalize();
    return failed;
}
