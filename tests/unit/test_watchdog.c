/* Unit tests for the adaptive limit of host/base/watchdog.c (watchdog_limit):
 * the first WATCHDOG_RUNS runs of a stage keep the limit given; later runs
 * get max(30 s, 20 x the slowest earlier run), never more than the limit
 * given; a limit the user gave (not adaptive) is kept for every run. The
 * watchdog ending a job with the adaptive limit is in tests/mpi/watchdog.sh. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include "base/watchdog.h"

static void test_first_runs_keep_the_limit(void **state) {
    (void)state;
    for (int runs = 0; runs < WATCHDOG_RUNS; runs++)
        assert_true(watchdog_limit(300, 1, runs, 0.1) == 300);
    assert_int_equal(WATCHDOG_RUNS, 3);
}

static void test_later_runs_adapt(void **state) {
    (void)state;
    assert_true(watchdog_limit(300, 1, 3, 0.1) == 30);   /* the floor: 20 x 0.1 s is 2 s */
    assert_true(watchdog_limit(300, 1, 50, 0.0) == 30);  /* instant stages too */
    assert_true(watchdog_limit(300, 1, 3, 1.5) == 30);   /* 20 x 1.5 s = 30 s exactly */
    assert_true(watchdog_limit(300, 1, 4, 2.0) == 40);   /* 20 x the slowest */
    assert_true(watchdog_limit(300, 1, 9, 14.0) == 280); /* still under the limit given */
    assert_true(watchdog_limit(300, 1, 3, 20.0) == 300); /* never more than it */
    assert_true(watchdog_limit(10, 1, 3, 0.1) == 10);    /* nor the floor above it */
}

static void test_given_limit_is_kept(void **state) {
    (void)state;
    assert_true(watchdog_limit(5, 0, 100, 0.01) == 5);
    assert_true(watchdog_limit(600, 0, 100, 0.01) == 600);
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_first_runs_keep_the_limit),
        cmocka_unit_test(test_later_runs_adapt),
        cmocka_unit_test(test_given_limit_is_kept),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
