/* libFuzzer target: host/input/tf.c tf_parse_text(), then, for an accepted
 * function, the checks every caller relies on (ascending values, colour and
 * opacity in [0,1]) and a table built from it. */
#include <math.h>

#include "fuzz_common.h"
#include "input/tf.h"

static tf_function g_tf; /* ~160 KiB: off the stack */

static void fuzz_check_tf(const tf_function *tf) {
    FUZZ_CHECK(tf->count >= 1 && tf->count <= TF_MAX_POINTS);
    for (int i = 0; i < tf->count; i++) {
        const tf_point *p = &tf->points[i];
        FUZZ_CHECK(isfinite(p->value));
        FUZZ_CHECK(i == 0 || p->value >= p[-1].value);
        for (int c = 0; c < 4; c++) {
            FUZZ_CHECK(p->rgba[c] >= 0.0 && p->rgba[c] <= 1.0);
        }
    }
}

static void fuzz_table(const tf_function *tf, double lo, double hi) {
    tf_table table;
    ivr_err err = {.msg = ""};
    int rc = tf_table_build(tf, lo, hi, 16, 0.5, 1.0, &table, &err);
    if (rc != 0) {
        fuzz_check_failure(rc, &err);
        return;
    }
    for (int i = 0; i < 4 * table.entries; i++) {
        FUZZ_CHECK(table.rgba[i] >= 0.0f && table.rgba[i] <= 1.0f);
    }
    tf_table_free(&table);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    char *text = fuzz_cstr(data, size);
    ivr_err err = {.msg = ""};
    int rc = tf_parse_text(text, "fuzz.tf", &g_tf, &err);
    free(text);
    if (rc != 0) {
        fuzz_check_failure(rc, &err);
        FUZZ_CHECK(g_tf.count == 0);
        return 0;
    }
    fuzz_check_tf(&g_tf);
    double lo = g_tf.points[0].value, hi = g_tf.points[g_tf.count - 1].value;
    fuzz_table(&g_tf, lo, hi > lo ? hi : lo + 1.0);
    return 0;
}
