/* Generate -> write -> read back with Teem: same voxels and the header ivr
 * expects (raw encoding, 3D-right-handed space, diagonal directions, space
 * origin), attached and detached. Generators are deterministic and hold
 * what they promise. */
#include "cv_test_util.h"

#include <math.h>
#include <teem/nrrd.h>

#include "cv_generate.h"
#include "cv_quant.h"
#include "cv_read.h"
#include "cv_write.h"

static const double PI = 3.14159265358979323846;

static void generate_as(const char *name, const int dims[3], cv_type type, cv_volume *vol) {
    assert_int_equal(cv_generate(name, dims, vol, NULL), 0);
    cv_window win = {CV_WINDOW_DEFAULT, 0, 0};
    double applied[2];
    assert_int_equal(cv_convert(vol, type, &win, applied, NULL), 0);
}

/* Loads path with Teem and compares everything with vol. */
static void check_with_teem(const char *path, const cv_volume *vol, int nrrd_type) {
    Nrrd *n = nrrdNew();
    if (nrrdLoad(n, path, NULL) != 0) {
        char *msg = biffGetDone(NRRD);
        fail_msg("Teem cannot load %s: %s", path, msg);
    }
    assert_int_equal(n->type, nrrd_type);
    assert_int_equal(n->dim, 3);
    assert_int_equal(n->space, nrrdSpace3DRightHanded);
    for (int a = 0; a < 3; a++) {
        assert_int_equal(n->axis[a].size, vol->dims[a]);
        for (int w = 0; w < 3; w++)
            assert_float_equal(n->axis[a].spaceDirection[w], a == w ? vol->spacing[a] : 0, 1e-15);
        assert_float_equal(n->spaceOrigin[a], vol->origin[a], 1e-15);
    }
    size_t count = nrrdElementNumber(n);
    for (size_t i = 0; i < count; i++)
        if (nrrdDLookup[n->type](n->data, i) != vol->data[i])
            fail_msg("voxel %zu: %g in the file, %g in memory", i, nrrdDLookup[n->type](n->data, i),
                     vol->data[i]);
    nrrdNuke(n);
}

static void test_roundtrip_each_generator(void **state) {
    (void)state;
    const int dims[3] = {16, 12, 9};
    const char *const *names = cv_generator_names();
    for (int g = 0; names[g]; g++) {
        cv_volume vol;
        generate_as(names[g], dims, CV_UINT8, &vol);
        char file[64];
        snprintf(file, sizeof file, "%s.nrrd", names[g]);
        ivr_err err = {0};
        assert_int_equal(cv_write_nrrd(cvt_path(file), &vol, 0, &err), 0);
        check_with_teem(cvt_path(file), &vol, nrrdTypeUChar);
        /* ivr-convert reads its own output back unchanged, too. */
        cv_volume back;
        assert_int_equal(cv_read(cvt_path(file), NULL, &back, &err), 0);
        assert_memory_equal(back.data, vol.data, 16 * 12 * 9 * sizeof(float));
        assert_int_equal(back.type, CV_UINT8);
        cv_volume_free(&back);
        cv_volume_free(&vol);
    }
}

/* Values exact in each output type: float with fractions, uint16 above
 * 255, int16 below 0. Written detached. */
static void test_roundtrip_types_detached(void **state) {
    (void)state;
    const int dims[3] = {7, 6, 5};
    const cv_type types[3] = {CV_FLOAT, CV_UINT16, CV_INT16};
    const int nrrd_types[3] = {nrrdTypeFloat, nrrdTypeUShort, nrrdTypeShort};
    const double scale[3] = {0.25, 300, -200}, offset[3] = {-3.5, 0, 100};
    for (int t = 0; t < 3; t++) {
        cv_volume vol;
        cvt_ramp(&vol, dims, scale[t], 2 * scale[t], 3 * scale[t], offset[t]);
        vol.type = types[t];
        vol.spacing[2] = 0.25;
        vol.origin[1] = -12.5;
        char file[32], raw[32];
        snprintf(file, sizeof file, "typed%d.nrrd", t);
        snprintf(raw, sizeof raw, "typed%d.raw", t);
        ivr_err err = {0};
        assert_int_equal(cv_write_nrrd(cvt_path(file), &vol, 1, &err), 0);
        assert_true(cvt_exists(cvt_path(raw)));
        check_with_teem(cvt_path(file), &vol, nrrd_types[t]);
        cv_volume_free(&vol);
    }
    assert_int_equal(cvt_count_prefix(".typed"), 0); /* no temporary left */
}

/* The detached header names its data relative to itself. */
static void test_detached_header_is_relative(void **state) {
    (void)state;
    const int dims[3] = {4, 4, 4};
    cv_volume vol;
    generate_as("skull", dims, CV_UINT8, &vol);
    assert_int_equal(cv_write_nrrd(cvt_path("rel.nhdr"), &vol, 0, NULL), 0);
    FILE *f = fopen(cvt_path("rel.nhdr"), "r");
    assert_non_null(f);
    char line[256];
    int found = 0;
    while (fgets(line, sizeof line, f))
        found |= strcmp(line, "data file: ./rel.raw\n") == 0 ||
                 strcmp(line, "data file: rel.raw\n") == 0;
    fclose(f);
    assert_true(found);
    char name[256];
    cv_write_data_name("some/dir/x.nrrd", name, sizeof name);
    assert_string_equal(name, "some/dir/x.raw");
    cv_volume_free(&vol);
}

static void test_generators_deterministic(void **state) {
    (void)state;
    const int dims[3] = {10, 11, 12};
    const char *const *names = cv_generator_names();
    for (int g = 0; names[g]; g++) {
        cv_volume a, b;
        assert_int_equal(cv_generate(names[g], dims, &a, NULL), 0);
        assert_int_equal(cv_generate(names[g], dims, &b, NULL), 0);
        assert_memory_equal(a.data, b.data, 10 * 11 * 12 * sizeof(float));
        for (int i = 0; i < 10 * 11 * 12; i++)
            assert_true(a.data[i] >= 0 && a.data[i] <= 1);
        cv_volume_free(&a);
        cv_volume_free(&b);
    }
    cv_volume v;
    ivr_err err = {0};
    assert_int_equal(cv_generate("teapot", dims, &v, &err), -1);
    assert_non_null(strstr(err.msg, "unknown generator teapot"));
}

/* Marschner-Lobb on [-1,1]^3: the centre voxel holds rho(0,0,0) = 0.6 and
 * the top centre rho(0,0,1) = 0.2. */
static void test_marschner_lobb_values(void **state) {
    (void)state;
    assert_float_equal(cv_marschner_lobb(0, 0, 0), 0.6, 1e-12);
    assert_float_equal(cv_marschner_lobb(0, 0, 1), 0.2, 1e-12);
    assert_float_equal(cv_marschner_lobb(1, 0, -1),
                       (2 + 0.25 * (1 + cos(12 * PI * cos(PI / 2)))) / 2.5, 1e-12);
    const int dims[3] = {17, 17, 17};
    cv_volume vol;
    assert_int_equal(cv_generate("marschner-lobb", dims, &vol, NULL), 0);
    assert_float_equal(vol.origin[0], -1, 1e-15);
    assert_float_equal(vol.spacing[2], 0.125, 1e-15);
    assert_float_equal(vol.data[8 + 17 * (8 + 17 * 8)], 0.6, 1e-6);
    assert_float_equal(vol.data[8 + 17 * (8 + 17 * 16)], 0.2, 1e-6);
    cv_volume_free(&vol);
}

/* The skull holds air, soft tissue and bone in about the right places. */
static void test_skull_tissues(void **state) {
    (void)state;
    const int dims[3] = {65, 65, 65};
    cv_volume vol;
    assert_int_equal(cv_generate("skull", dims, &vol, NULL), 0);
    float corner = vol.data[0];
    float top_bone = 0, brain = vol.data[32 + 65 * (32 + 65 * 40)];
    for (int z = 40; z < 65; z++) /* along +z from the centre we cross the cranium */
        top_bone = fmaxf(top_bone, vol.data[32 + 65 * (30 + 65 * z)]);
    assert_true(corner == 0);
    assert_true(top_bone > 0.95f);
    assert_true(brain > 0.3f && brain < 0.5f);
    cv_volume_free(&vol);
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_roundtrip_each_generator),
        cmocka_unit_test(test_roundtrip_types_detached),
        cmocka_unit_test(test_detached_header_is_relative),
        cmocka_unit_test(test_generators_deterministic),
        cmocka_unit_test(test_marschner_lobb_values),
        cmocka_unit_test(test_skull_tissues),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
