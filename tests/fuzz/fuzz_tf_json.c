/* libFuzzer target: host/input/tf.c tf_parse_paraview_json() over two data
 * ranges, then the checks every caller relies on (ascending values, colour
 * and opacity in [0,1], inside the data range) and a table built from it. */
#include <math.h>

#include "fuzz_common.h"
#include "input/tf.h"

static tf_function g_tf; /* ~160 KiB: off the stack */

static void fuzz_check_tf(const tf_function *tf, double lo, double hi) {
    FUZZ_CHECK(tf->count >= 1 && tf->count <= TF_MAX_POINTS);
    for (int i = 0; i < tf->count; i++) {
        const tf_point *p = &tf->points[i];
        FUZZ_CHECK(p->value >= lo && p->value <= hi);
        FUZZ_CHECK(i == 0 || p->value >= p[-1].value);
        for (int c = 0; c < 4; c++) {
            FUZZ_CHECK(p->rgba[c] >= 0.0 && p->rgba[c] <= 1.0);
        }
    }
}

static void fuzz_one(const char *text, double lo, double hi) {
    ivr_err err = {.msg = ""};
    int rc = tf_parse_paraview_json(text, "fuzz.json", lo, hi, &g_tf, &err);
    if (rc != 0) {
        fuzz_check_failure(rc, &err);
        FUZZ_CHECK(g_tf.count == 0);
        return;
    }
    fuzz_check_tf(&g_tf, lo, hi);
    tf_table table;
    rc = tf_table_build(&g_tf, lo, hi, 16, 0.5, 1.0, &table, &err);
    FUZZ_CHECK(rc == 0);
    for (int i = 0; i < 4 * table.entries; i++) {
        FUZZ_CHECK(table.rgba[i] >= 0.0f && table.rgba[i] <= 1.0f);
    }
    tf_table_free(&table);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    char *text = fuzz_cstr(data, size);
    fuzz_one(text, 0.0, 255.0);
    fuzz_one(text, -1024.5, 3071.25);
    free(text);
    return 0;
}
