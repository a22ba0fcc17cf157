/* The message helpers of host/base/error.c: errors as values, the shell word of
 * printed commands, and the useful line of a Teem error chain. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "base/error.h"

static void test_fail_and_prefix(void **state) {
    (void)state;
    ivr_err err = {0};
    assert_int_equal(ivr_fail(&err, "bad %d", 7), -1);
    assert_string_equal(err.msg, "bad 7");
    assert_int_equal(ivr_fail_prefix(&err, "reading %s", "x.nrrd"), -1);
    assert_string_equal(err.msg, "reading x.nrrd: bad 7");
    assert_int_equal(ivr_fail(NULL, "ignored"), -1);
}

/* Safe words stay as they are; anything a shell would split or expand is
 * single-quoted, a quote inside written '\''; nothing overruns the buffer. */
static void test_shell_word(void **state) {
    (void)state;
    char out[64];
    assert_string_equal(ivr_shell_word("data/ct-1.nrrd", out, sizeof out), "data/ct-1.nrrd");
    assert_string_equal(ivr_shell_word("my scan.nii", out, sizeof out), "'my scan.nii'");
    assert_string_equal(ivr_shell_word("it's", out, sizeof out), "'it'\\''s'");
    assert_string_equal(ivr_shell_word("$HOME/*", out, sizeof out), "'$HOME/*'");
    assert_string_equal(ivr_shell_word("", out, sizeof out), "''");
    char small[8];
    ivr_shell_word("a very long name", small, sizeof small);
    assert_true(strlen(small) < sizeof small);
}

static void test_teem_message(void **state) {
    (void)state;
    char chain[] = "[nrrd] nrrdLoad: trouble reading \"x\"\n"
                   "[nrrd] _nrrdReadNrrd: couldn't parse field\n"
                   "[nrrd] _nrrdReadSizes: sizes must be positive\n";
    assert_string_equal(ivr_teem_message(chain, "none"), "sizes must be positive");
    char one[] = "plain text";
    assert_string_equal(ivr_teem_message(one, "none"), "plain text");
    char blank[] = "\n \n";
    assert_string_equal(ivr_teem_message(blank, "none"), "none");
    assert_string_equal(ivr_teem_message(NULL, "none"), "none");
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_fail_and_prefix),
        cmocka_unit_test(test_shell_word),
        cmocka_unit_test(test_teem_message),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
