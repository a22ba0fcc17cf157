/* The access token's check of --serve (host/front/serve_token.c): only the exact
 * token passes; a token wrong in any one character, its last included, or
 * of any other length, or none at all, is refused. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "front/serve.h"

static const char token[] = "0123456789abcdef0123456789abcdef";

static void test_exact_token_passes(void **state) {
    (void)state;
    assert_int_equal(SERVE_TOKEN_CHARS, strlen(token));
    char copy[sizeof token];
    memcpy(copy, token, sizeof token);
    assert_true(serve_token_matches(token, copy));
}

/* Each position in turn, the first and the last included. */
static void test_one_wrong_character_is_refused(void **state) {
    (void)state;
    for (int i = 0; i < SERVE_TOKEN_CHARS; i++) {
        char given[sizeof token];
        memcpy(given, token, sizeof token);
        given[i] = given[i] == 'f' ? 'e' : 'f';
        if (serve_token_matches(token, given))
            fail_msg("a token wrong only at character %d was accepted", i);
    }
}

static void test_other_lengths_are_refused(void **state) {
    (void)state;
    char given[2 * sizeof token];
    assert_false(serve_token_matches(token, NULL));
    assert_false(serve_token_matches(token, ""));
    memcpy(given, token, SERVE_TOKEN_CHARS - 1); /* 31 characters, a prefix */
    given[SERVE_TOKEN_CHARS - 1] = '\0';
    assert_false(serve_token_matches(token, given));
    memcpy(given, token, SERVE_TOKEN_CHARS); /* 33: the token and one more */
    given[SERVE_TOKEN_CHARS] = '0';
    given[SERVE_TOKEN_CHARS + 1] = '\0';
    assert_false(serve_token_matches(token, given));
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_exact_token_passes),
        cmocka_unit_test(test_one_wrong_character_is_refused),
        cmocka_unit_test(test_other_lengths_are_refused),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
