/* End to end: a small generated volume is written as NRRD, rendered by the
 * ivr binary ($IVR) and compared with the C reference renderer's image of
 * the same view: max channel difference ≤ 2/255, for orthographic and
 * perspective, shaded and not. Also every bad input gets one message and a
 * non-zero exit, and leaves no image.
 * The reference shares three pieces with ivr: the camera (camera_setup), the
 * transfer function's table (tf_load, tf_table_build) and the RGB8
 * conversion (gather_convert). Sharing them is safe because each is held to
 * exact values on its own: the default camera, its rays and framing by
 * tests/unit/test_camera.c, the evaluation and opacity correction by
 * tests/unit/test_tf.c, the conversion's rounding and clamping on chosen
 * pixels by tests/mpi/composite_check.c. What this test checks on its own is
 * everything between them: sampling, shading, compositing along the ray. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cjson/cJSON.h>
#include <cmocka.h>

#include "plan/camera.h"
#include "output/gather.h"
#include "output/image.h"
#include "reference.h"
#include "input/tf.h"

enum { NX = 45, NY = 38, NZ = 31 };
static char dir[512], volume[600];
static uint8_t voxels[NX * NY * NZ];

static const char *ivr_binary(void) {
    const char *p = getenv("IVR");
    return p ? p : "./ivr";
}

/* A shell with a hollow core and a denser blob: values 0..255. */
static uint8_t field(int x, int y, int z) {
    double dx = (x - 22.0) / 20, dy = (y - 18.5) / 16, dz = (z - 15.0) / 13;
    double r = sqrt(dx * dx + dy * dy + dz * dz);
    double v = 255 * exp(-pow((r - 0.7) / 0.15, 2)) +
               200 * exp(-(pow(x - 28.0, 2) + pow(y - 15.0, 2) + pow(z - 14.0, 2)) / 30);
    return (uint8_t)(v > 255 ? 255 : v);
}

static void write_file(const char *path, const char *text) {
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    fputs(text, f);
    fclose(f);
}

static int setup(void **state) {
    (void)state;
    const char *tmp = getenv("IVR_TMP");
    snprintf(dir, sizeof dir, "%s/e2e-XXXXXX", tmp ? tmp : "/tmp");
    if (!mkdtemp(dir))
        return -1;
    snprintf(volume, sizeof volume, "%s/vol.nrrd", dir);
    FILE *f = fopen(volume, "wb");
    fprintf(f,
            "NRRD0004\ntype: uint8\ndimension: 3\nsizes: %d %d %d\n"
            "spacings: 1 1.2 0.9\nencoding: raw\n\n",
            NX, NY, NZ);
    for (int z = 0, i = 0; z < NZ; z++)
        for (int y = 0; y < NY; y++)
            for (int x = 0; x < NX; x++, i++)
                voxels[i] = field(x, y, z);
    fwrite(voxels, 1, sizeof voxels, f);
    fclose(f);
    char tf[600];
    snprintf(tf, sizeof tf, "%s/test.tf", dir);
    write_file(tf, "0 0 0 0 0\n40 0.2 0.4 1 0\n120 1 0.6 0.2 0.08\n255 1 1 1 0.4\n");
    return 0;
}

static int run_ivr(const char *args, char *out, size_t outsize) {
    char cmd[8192];
    snprintf(cmd, sizeof cmd, "mpirun -np 1 %s %s %s > %s/out.txt 2>&1", ivr_binary(), volume, args,
             dir);
    int rc = system(cmd);
    char path[700];
    snprintf(path, sizeof path, "%s/out.txt", dir);
    FILE *f = fopen(path, "r");
    size_t n = f ? fread(out, 1, outsize - 1, f) : 0;
    out[n] = 0;
    if (f)
        fclose(f);
    return rc;
}

/* The reference image of the same view through tests/kernel/reference.c. */
static uint8_t *reference_image(const camera_request *req, int w, int h, int shade) {
    render_brick b = {{NX, NY, NZ}, {0, 0, 0}, {1, 1.2, 0.9}, {0, 0, 0}, {0}, IVR_U8, voxels};
    for (int a = 0; a < 3; a++)
        b.box_hi[a] = (b.dims[a] - 1) * b.spacing[a];
    ivr_camera cam;
    ivr_err err;
    double lo[3] = {0, 0, 0};
    assert_int_equal(camera_setup(req, lo, b.box_hi, w, h, &cam, &err), 0);
    tf_function tf;
    char tfpath[600];
    snprintf(tfpath, sizeof tfpath, "%s/test.tf", dir);
    assert_int_equal(tf_load(tfpath, 0, 255, &tf, &err), 0);
    render_settings s = {.step = 0.5 * 0.9,
                         .ert = 0.99,
                         .shade = shade,
                         REF_VTK_SHADING,
                         .renderer = RENDER_RAYCAST,
                         .gradients = GRADIENT_SAMPLED};
    tf_table t;
    assert_int_equal(tf_table_build(&tf, 0, 255, 256, s.step, 0.9, &t, &err), 0);
    render_pixels p = {{{1, 1}, {0, 0}, {w, h}}, {0, 0, w, h}};
    float *rgba = malloc(16 * (size_t)w * h);
    uint64_t samples;
    ref_render(&b, &t, &cam, &p, &s, rgba, &samples);
    uint8_t *rgb = malloc(3 * (size_t)w * h);
    float bg[3] = {0.1f, 0.2f, 0.3f};
    ivr_rect all = {0, 0, w, h};
    gather_convert(rgba, w, all, bg, rgb);
    free(rgba);
    tf_table_free(&t);
    return rgb;
}

/* The --stats file at path, parsed (the caller deletes it). */
static cJSON *read_json(const char *path) {
    FILE *fp = fopen(path, "r");
    assert_non_null(fp);
    static char text[1 << 16];
    size_t n = fread(text, 1, sizeof text - 1, fp);
    text[n] = 0;
    fclose(fp);
    cJSON *s = cJSON_Parse(text);
    assert_non_null(s);
    return s;
}

static void compare_view(const char *flags, const camera_request *req, int shade) {
    enum { W = 120, H = 96 };
    char args[2048], out[8192], png[700];
    snprintf(png, sizeof png, "%s/img.png", dir);
    snprintf(args, sizeof args, "--size %dx%d --tf %s/test.tf --bg 0.1,0.2,0.3 %s %s -o %s", W, H,
             dir, shade ? "--shade" : "--no-shade", flags, png);
    assert_int_equal(run_ivr(args, out, sizeof out), 0);
    uint8_t *got, *want = reference_image(req, W, H, shade);
    int w, h;
    ivr_err err;
    assert_int_equal(image_read_png(png, &got, &w, &h, &err), 0);
    assert_int_equal(w, W);
    assert_int_equal(h, H);
    int worst = 0, lit = 0;
    for (int i = 0; i < 3 * W * H; i++) {
        int d = abs((int)got[i] - want[i]);
        worst = d > worst ? d : worst;
        lit += got[i] > 100;
    }
    if (worst > 2)
        fail_msg("'%s' shade %d: max channel difference %d/255", flags, shade, worst);
    assert_true(lit > 100); /* the volume is really in the picture */
    free(got);
    free(want);
    remove(png);
}

static void test_against_reference(void **state) {
    (void)state;
    for (int shade = 0; shade < 2; shade++) {
        camera_request ortho = {0};
        ortho.zoom = 1.3;
        ortho.has_view = 1;
        ortho.azimuth = 25;
        ortho.elevation = 35;
        compare_view("--view 25,35 --zoom 1.3", &ortho, shade);
        camera_request persp = ortho;
        persp.perspective = 1;
        persp.fov_deg = 40;
        compare_view("--view 25,35 --zoom 1.3 --fov 40", &persp, shade);
    }
    /* Packed gradients: the same reference (the same gradient to rounding). */
    camera_request persp = {0};
    persp.zoom = 1.3;
    persp.has_view = 1;
    persp.azimuth = 25;
    persp.elevation = 35;
    persp.perspective = 1;
    persp.fov_deg = 40;
    compare_view("--view 25,35 --zoom 1.3 --fov 40 --gradients packed", &persp, 1);
}

/* Bad inputs: a clear message naming the problem, exit status non-zero, no image. */
static void expect_failure(const char *args, const char *words) {
    char out[8192], png[700], full[4096];
    snprintf(png, sizeof png, "%s/bad.png", dir);
    snprintf(full, sizeof full, "%s -o %s", args, png);
    int rc = run_ivr(full, out, sizeof out);
    if (rc == 0 || !strstr(out, words))
        fail_msg("'%s': exit %d, output '%s' (expected '%s')", args, rc, out, words);
    struct stat st;
    assert_int_not_equal(stat(png, &st), 0);
}

static void test_bad_input(void **state) {
    (void)state;
    char tf[700], args[2048];
    expect_failure("--size 0x0", "--size");
    expect_failure("--step -1", "--step");
    expect_failure("--tf no-such-preset-or-file", "no-such-preset-or-file");
    expect_failure("--device 99", "--device 99");
    expect_failure("--device tpu", "--device tpu");
    snprintf(tf, sizeof tf, "%s/bad.tf", dir);
    write_file(tf, "0 0 0 0 0\n200 1 1 1 0.5\n100 1 1 1 0.5\n");
    snprintf(args, sizeof args, "--tf %s", tf);
    expect_failure(args, "bad.tf:3");
    write_file(tf, "0 0 0 0 0\n200 1 1 1 1.5\n");
    expect_failure(args, "bad.tf:2");
    write_file(tf, "0 zero 0 0 0\n");
    expect_failure(args, "bad.tf:1");
}

/* Runs ivr on ARGS (a shell word list) and asserts that it refused on its
 * own: a non-zero exit that is not timeout's 124, and a message holding
 * WORDS. */
static void assert_refused(const char *args, const char *words) {
    char cmd[4096], log[700];
    snprintf(log, sizeof log, "%s/refused.txt", dir);
    snprintf(cmd, sizeof cmd, "timeout 60 mpirun -np 1 %s %s > %s 2>&1", ivr_binary(), args, log);
    int rc = system(cmd);
    assert_true(WIFEXITED(rc));
    if (WEXITSTATUS(rc) == 0 || WEXITSTATUS(rc) == 124)
        fail_msg("ivr %s: exit %d, not a refusal", args, WEXITSTATUS(rc));
    snprintf(cmd, sizeof cmd, "grep -q -- '%s' %s", words, log);
    if (system(cmd) != 0)
        fail_msg("ivr %s: no message holding '%s'", args, words);
}

static void test_bad_volume(void **state) {
    (void)state;
    char path[700], args[4096], png[700];
    snprintf(path, sizeof path, "%s/gz.nrrd", dir);
    write_file(path, "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: gzip\n\n");
    snprintf(png, sizeof png, "%s/bad.png", dir);
    snprintf(args, sizeof args, "%s -o %s", path, png);
    assert_refused(args, "ivr-convert");
    snprintf(args, sizeof args, "%s/missing.nrrd -o %s", dir, png);
    assert_refused(args, "missing.nrrd");
    struct stat st;
    assert_int_not_equal(stat(png, &st), 0);
    /* The output must never overwrite an input: the volume's name is refused
     * as a PNG name already; a transfer function could have one. */
    snprintf(args, sizeof args, "%s -o %s", volume, volume);
    assert_refused(args, "PNG images only");
    char tf[700];
    snprintf(tf, sizeof tf, "%s/tf.png", dir);
    write_file(tf, "0 0 0 0 0\n255 1 1 1 0.4\n");
    snprintf(args, sizeof args, "%s --tf %s -o %s", volume, tf, tf);
    assert_refused(args, "overwrite");
}

static void test_stats_and_frames(void **state) {
    (void)state;
    char args[2048], out[8192], path[700];
    snprintf(args, sizeof args,
             "--size 64x48 --frames 3 --orbit 90 --stats %s/s.json -o %s/orbit.png", dir, dir);
    assert_int_equal(run_ivr(args, out, sizeof out), 0);
    assert_non_null(strstr(out, "frame 3/3"));
    for (int f = 0; f < 3; f++) {
        struct stat st;
        snprintf(path, sizeof path, "%s/orbit_%04d.png", dir, f);
        assert_int_equal(stat(path, &st), 0);
    }
    snprintf(path, sizeof path, "%s/s.json", dir);
    cJSON *s = read_json(path);
    assert_int_equal(cJSON_GetObjectItem(s, "ranks")->valueint, 1);
    assert_int_equal(cJSON_GetObjectItem(s, "frames")->valueint, 3);
    assert_int_equal(cJSON_GetArrayItem(cJSON_GetObjectItem(s, "image"), 0)->valueint, 64);
    const char *stages[] = {"load",   "render",    "composite", "convert",
                            "gather", "rearrange", "total"};
    cJSON *st = cJSON_GetObjectItem(s, "stages");
    for (size_t k = 0; k < sizeof stages / sizeof stages[0]; k++) {
        cJSON *one = cJSON_GetObjectItem(st, stages[k]);
        if (!one || !cJSON_GetObjectItem(one, "max"))
            fail_msg("stats lack stages.%s", stages[k]);
    }
    /* The one rank holds every voxel; 3 frames took samples. */
    assert_int_equal(
        cJSON_GetObjectItem(cJSON_GetObjectItem(s, "voxels_per_rank"), "max")->valuedouble,
        NX * NY * NZ);
    assert_true(cJSON_GetObjectItem(s, "samples")->valuedouble > 0);
    assert_non_null(cJSON_GetObjectItem(cJSON_GetObjectItem(s, "bytes_sent"), "composite"));
    assert_non_null(cJSON_GetObjectItem(s, "load_imbalance"));
    /* One group composites nothing, and the statistics say so. */
    assert_string_equal(cJSON_GetObjectItem(s, "composite")->valuestring, "none");
    cJSON *sent = cJSON_GetObjectItem(cJSON_GetObjectItem(s, "bytes_sent"), "composite");
    assert_string_equal(cJSON_GetObjectItem(sent, "bound_model")->valuestring, "none");
    /* The first image comes after the load and before the run ends. */
    double first = cJSON_GetObjectItem(s, "first_frame_seconds")->valuedouble;
    double total = cJSON_GetObjectItem(cJSON_GetObjectItem(st, "total"), "max")->valuedouble;
    double load = cJSON_GetObjectItem(cJSON_GetObjectItem(st, "load"), "max")->valuedouble;
    assert_true(first > load && first <= total);
    assert_non_null(strstr(out, "first frame "));
    /* Sampled gradients by default, on all 3 shaded frames. */
    cJSON *g = cJSON_GetObjectItem(s, "gradients");
    assert_string_equal(cJSON_GetObjectItem(g, "asked")->valuestring, "sampled");
    assert_string_equal(cJSON_GetObjectItem(g, "ran")->valuestring, "sampled");
    assert_int_equal(cJSON_GetObjectItem(g, "frames_sampled")->valueint, 3);
    assert_null(cJSON_GetObjectItem(g, "refused"));
    cJSON_Delete(s);
}

/* Reads the "gradients" object of a run's --stats as "ASKED RAN REFUSED",
 * and the memory model's peak (one rank). */
static double gradients_of_run(const char *flags, char *got, size_t size) {
    char args[2048], out[8192], path[700];
    snprintf(path, sizeof path, "%s/g.json", dir);
    snprintf(args, sizeof args, "--size 32x32 %s --stats %s -o %s/g.png", flags, path, dir);
    assert_int_equal(run_ivr(args, out, sizeof out), 0);
    cJSON *s = read_json(path);
    cJSON *g = cJSON_GetObjectItem(s, "gradients"), *refused = cJSON_GetObjectItem(g, "refused");
    snprintf(got, size, "%s %s %s", cJSON_GetObjectItem(g, "asked")->valuestring,
             cJSON_GetObjectItem(g, "ran")->valuestring, refused ? refused->valuestring : "-");
    cJSON *model = cJSON_GetObjectItem(s, "memory_model_bytes_per_rank");
    double peak = cJSON_GetObjectItem(cJSON_GetObjectItem(model, "peak"), "max")->valuedouble;
    cJSON_Delete(s);
    return peak;
}

/* --gradients packed: used where the memory model with them stays within
 * --mem-limit (the model then counts them); one byte less and the frame is
 * shaded by sampling, the statistics saying why, the model without them. */
static void test_stats_gradients(void **state) {
    (void)state;
    char got[256], flags[256];
    double sampled = gradients_of_run("", got, sizeof got);
    assert_string_equal(got, "sampled sampled -");
    double packed = gradients_of_run("--gradients packed", got, sizeof got);
    assert_string_equal(got, "packed packed -");
    assert_true(packed == sampled + 4.0 * NX * NY * NZ); /* one rank holds every voxel */
    snprintf(flags, sizeof flags, "--gradients packed --mem-limit %.0f", packed);
    assert_true(gradients_of_run(flags, got, sizeof got) == packed);
    assert_string_equal(got, "packed packed -");
    snprintf(flags, sizeof flags, "--gradients packed --mem-limit %.0f", packed - 1);
    assert_true(gradients_of_run(flags, got, sizeof got) == sampled);
    assert_string_equal(got, "packed sampled brick and gradients above --mem-limit");
    gradients_of_run("--no-shade", got, sizeof got);
    assert_string_equal(got, "sampled none -");
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_against_reference), cmocka_unit_test(test_bad_input),
        cmocka_unit_test(test_bad_volume),        cmocka_unit_test(test_stats_and_frames),
        cmocka_unit_test(test_stats_gradients),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
