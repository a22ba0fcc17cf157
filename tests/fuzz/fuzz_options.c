/* libFuzzer target: host/run/options.c options_parse() on an argv made by
 * splitting the input at NUL and newline bytes (argv[0] is "ivr"); for an
 * accepted command line, the ranges README.md promises, a .png output, and a
 * camera built from it for a unit box, which must fail with a message or be
 * finite. A refused command line leaves nothing to free. */
#include <math.h>
#include <string.h>
#include <strings.h>

#include "fuzz_common.h"
#include "run/options.h"

#define FUZZ_MAX_ARGS 256

static void fuzz_check_options(const ivr_options *o) {
    FUZZ_CHECK(o->width >= 1 && o->width <= 32768 && o->height >= 1 && o->height <= 32768);
    FUZZ_CHECK(o->step > 0 && isfinite(o->step));
    FUZZ_CHECK(o->ert > 0 && o->ert <= 1);
    FUZZ_CHECK(o->frames >= 1 && o->interleave >= 0);
    FUZZ_CHECK(o->output != NULL);
    size_t len = strlen(o->output);
    FUZZ_CHECK(o->help || o->version || o->list_devices ||
               (len >= 4 && strcasecmp(o->output + len - 4, ".png") == 0));
    FUZZ_CHECK(o->mem_limit >= 0); /* not NaN either; +inf means no limit */
    for (int i = 0; i < 3; i++) {
        FUZZ_CHECK(o->bg[i] >= 0 && o->bg[i] <= 1);
    }
}

static void fuzz_check_camera(const ivr_options *o) {
    static const double lo[3] = {0, 0, 0}, hi[3] = {1, 2, 3};
    ivr_camera cam;
    ivr_err err = {.msg = ""};
    int rc = camera_setup(&o->camera, lo, hi, o->width, o->height, &cam, &err);
    if (rc != 0) {
        fuzz_check_failure(rc, &err);
        return;
    }
    for (int i = 0; i < 3; i++) {
        FUZZ_CHECK(isfinite(cam.eye[i]) && isfinite(cam.forward[i]) && isfinite(cam.right[i]) &&
                   isfinite(cam.up[i]));
    }
    FUZZ_CHECK(cam.half_height > 0 && isfinite(cam.half_height));
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    char *text = malloc(size + 1);
    char *argv[FUZZ_MAX_ARGS + 1];
    if (!text) {
        return 0;
    }
    int argc = 0;
    argv[argc++] = "ivr";
    char *start = text;
    for (size_t i = 0; i <= size && argc < FUZZ_MAX_ARGS; i++) {
        if (i == size || data[i] == '\0' || data[i] == '\n') {
            text[i] = '\0';
            argv[argc++] = start;
            start = text + i + 1;
        } else {
            text[i] = (char)data[i];
        }
    }
    argv[argc] = NULL;
    ivr_options opt;
    ivr_err err = {.msg = ""};
    int rc = options_parse(argc, argv, &opt, &err);
    if (rc != 0) {
        fuzz_check_failure(rc, &err);
        FUZZ_CHECK(opt.owned == NULL);
    } else {
        fuzz_check_options(&opt);
        fuzz_check_camera(&opt);
        options_free(&opt);
    }
    free(text);
    return 0;
}
