/* ivr-convert's command line: what each flag sets, how --type changes
 * meaning for raw input, and the mistakes it refuses with a message. */
#include "cv_test_util.h"

#include "cv_options.h"

/* Parses a NULL-terminated argument list (argv[0] added). */
static int parse(cv_options *opt, ivr_err *err, const char *const *args) {
    char *argv[32] = {"ivr-convert"};
    int argc = 1;
    while (args[argc - 1])
        argv[argc] = (char *)args[argc - 1], argc++;
    return cv_options_parse(argc, argv, opt, err);
}

static void expect_error(const char *const *args, const char *want) {
    cv_options opt;
    ivr_err err = {0};
    assert_int_equal(parse(&opt, &err, args), -1);
    if (!strstr(err.msg, want))
        fail_msg("message \"%s\" lacks \"%s\"", err.msg, want);
}

static void test_convert_with_operations(void **state) {
    (void)state;
    const char *args[] = {"in.nii.gz",  "out.nrrd",       "--type",     "uint8",  "--window=10,200",
                          "--crop",     "1,2,3,40,50,60", "--permute",  "2,0,1",  "--flip",
                          "x",          "--flip",         "z",          "--flip", "x",
                          "--resample", "64,64,32",       "--detached", NULL};
    cv_options opt;
    ivr_err err = {0};
    assert_int_equal(parse(&opt, &err, args), 0);
    assert_string_equal(opt.input, "in.nii.gz");
    assert_string_equal(opt.output, "out.nrrd");
    assert_true(opt.has_out_type && opt.out_type == CV_UINT8);
    assert_false(opt.raw);
    assert_int_equal(opt.window.mode, CV_WINDOW_VALUES);
    assert_float_equal(opt.window.lo, 10, 0);
    assert_float_equal(opt.window.hi, 200, 0);
    assert_true(opt.has_crop && opt.crop[0] == 1 && opt.crop[5] == 60);
    assert_true(opt.has_permute && opt.permute[0] == 2 && opt.permute[2] == 1);
    assert_int_equal(opt.flip[0], 0); /* flipped twice */
    assert_int_equal(opt.flip[2], 1);
    assert_true(opt.has_resample && opt.resample[2] == 32);
    assert_true(opt.detached);
    assert_int_equal(opt.oblique, CV_OBLIQUE_AUTO); /* the default */
}

static void test_oblique_modes(void **state) {
    (void)state;
    cv_options opt;
    ivr_err err = {0};
    const char *nearest[] = {"in.nii", "out.nrrd", "--oblique", "nearest", NULL};
    assert_int_equal(parse(&opt, &err, nearest), 0);
    assert_int_equal(opt.oblique, CV_OBLIQUE_NEAREST);
    const char *resample[] = {"in.nii", "out.nrrd", "--oblique=resample", NULL};
    assert_int_equal(parse(&opt, &err, resample), 0);
    assert_int_equal(opt.oblique, CV_OBLIQUE_RESAMPLE);
    const char *refuse[] = {"in.mrc", "out.nrrd", "--oblique", "refuse", NULL};
    assert_int_equal(parse(&opt, &err, refuse), 0);
    assert_int_equal(opt.oblique, CV_OBLIQUE_REFUSE);
    expect_error((const char *[]){"a", "b", "--oblique", "yes", NULL},
                 "refuse, nearest or resample");
    expect_error((const char *[]){"a", "b", "--oblique", NULL}, "--oblique needs a value");
}

static void test_raw_type_is_the_files(void **state) {
    (void)state;
    const char *args[] = {"ct.raw",    "ct.nrrd",      "--dims",     "512,512,100", "--type",
                          "int16",     "--endian",     "big",        "--skip",      "1024",
                          "--spacing", "0.5,0.5,1.25", "--out-type", "uint8",       NULL};
    cv_options opt;
    ivr_err err = {0};
    assert_int_equal(parse(&opt, &err, args), 0);
    assert_true(opt.raw);
    assert_int_equal(opt.raw_params.type, CV_INT16);
    assert_int_equal(opt.raw_params.dims[2], 100);
    assert_int_equal(opt.raw_params.big_endian, 1);
    assert_int_equal(opt.raw_params.skip, 1024);
    assert_float_equal(opt.spacing[2], 1.25, 0);
    assert_true(opt.has_out_type && opt.out_type == CV_UINT8);
}

static void test_generate_and_info(void **state) {
    (void)state;
    const char *gen[] = {"--generate", "skull:64x32x16", "s.nrrd", "--type", "float", NULL};
    cv_options opt;
    ivr_err err = {0};
    assert_int_equal(parse(&opt, &err, gen), 0);
    assert_true(opt.generate);
    assert_string_equal(opt.generator, "skull");
    assert_int_equal(opt.gen_dims[0], 64);
    assert_int_equal(opt.gen_dims[2], 16);
    assert_null(opt.input);
    assert_string_equal(opt.output, "s.nrrd");
    const char *cube[] = {"--generate", "hipip:32", "--info", NULL};
    assert_int_equal(parse(&opt, &err, cube), 0);
    assert_true(opt.info && opt.gen_dims[1] == 32 && !opt.output);
    const char *info[] = {"in.vtk", "--info", "--window", "auto", NULL};
    assert_int_equal(parse(&opt, &err, info), 0);
    assert_string_equal(opt.input, "in.vtk");
    assert_int_equal(opt.window.mode, CV_WINDOW_AUTO);
    const char *help[] = {"--help", NULL};
    assert_int_equal(parse(&opt, &err, help), 0);
    assert_true(opt.help);
}

static void test_volume_and_array(void **state) {
    (void)state;
    cv_options opt;
    ivr_err err = {0};
    assert_int_equal(parse(&opt, &err, (const char *[]){"in.nii", "o.nrrd", NULL}), 0);
    assert_true(opt.choice.volume == -1 && opt.choice.array == NULL);
    const char *args[] = {"bold.nii.gz", "o.nrrd", "--volume", "17", "--array=density", NULL};
    assert_int_equal(parse(&opt, &err, args), 0);
    assert_true(opt.choice.volume == 17);
    assert_string_equal(opt.choice.array, "density");
    expect_error((const char *[]){"a", "b", "--volume", "-1", NULL},
                 "--volume needs a volume number");
    expect_error((const char *[]){"a", "b", "--volume", "2x", NULL},
                 "--volume needs a volume number");
    expect_error((const char *[]){"a", "b", "--array", "", NULL}, "--array needs the name");
    expect_error((const char *[]){"--generate", "skull:8", "o.nrrd", "--volume", "1", NULL},
                 "not for --generate");
    expect_error(
        (const char *[]){"a", "b", "--dims", "2,2,2", "--type", "uint8", "--array", "x", NULL},
        "not for raw input");
}

static void test_mistakes(void **state) {
    (void)state;
    expect_error((const char *[]){"in.nii", NULL}, "missing OUTPUT.nrrd");
    expect_error((const char *[]){NULL}, "missing INPUT");
    expect_error((const char *[]){"a", "b", "c", NULL}, "too many arguments");
    expect_error((const char *[]){"a", "b", "--bogus", NULL}, "unknown option --bogus");
    expect_error((const char *[]){"a", "b", "--window", NULL}, "--window needs a value");
    expect_error((const char *[]){"a", "b", "--window", "9,3", NULL}, "LO must be below HI");
    expect_error((const char *[]){"a", "b", "--crop", "1,2,3", NULL}, "6 comma-separated");
    expect_error((const char *[]){"a", "b", "--resample", "1.5,2,3", NULL}, "integers");
    expect_error((const char *[]){"a", "b", "--flip", "w", NULL}, "x, y or z");
    expect_error((const char *[]){"a", "b", "--type", "int32", NULL}, "uint8, uint16 or float");
    expect_error((const char *[]){"a", "b", "--type", "quaternion", NULL}, "unknown type");
    expect_error((const char *[]){"a", "b", "--dims", "4,4,4", NULL}, "needs --type");
    expect_error((const char *[]){"a", "b", "--skip", "10", NULL}, "for raw input");
    expect_error((const char *[]){"a", "b", "--endian", "middle", NULL}, "little or big");
    expect_error((const char *[]){"--generate", "skull", "o.nrrd", NULL}, "NAME:SIZE");
    expect_error((const char *[]){"--generate", "skull:0", "o.nrrd", NULL}, "1..65536");
    expect_error((const char *[]){"--generate", "skull:4x4", "o.nrrd", NULL}, "N or NXxNYxNZ");
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_convert_with_operations), cmocka_unit_test(test_oblique_modes),
        cmocka_unit_test(test_raw_type_is_the_files),   cmocka_unit_test(test_generate_and_info),
        cmocka_unit_test(test_volume_and_array),        cmocka_unit_test(test_mistakes),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
