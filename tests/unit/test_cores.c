/* Unit tests for host/base/cores.c and the arithmetic of host/base/node.c: Linux cpu
 * lists parsed and written back, bad lists refused, sets intersected and
 * counted; the PoCL thread share of a rank; and which launch environments
 * count as Open MPI's default binding (the only binding ivr replaces). The
 * bindings themselves, under taskset and mpirun, are in
 * tests/mpi/binding.sh. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include "base/cores.h"
#include "base/node.h"

#include <stdlib.h>
#include <string.h>

static core_set parsed(const char *list) {
    core_set set;
    if (core_set_parse(list, &set) != 0)
        fail_msg("'%s' refused", list);
    return set;
}

static void round_trip(const char *list, const char *written, int count) {
    core_set set = parsed(list);
    char text[NODE_CORES_TEXT];
    core_set_format(&set, text, sizeof text);
    assert_string_equal(text, written);
    assert_int_equal(core_set_count(&set), count);
}

static void test_lists_round_trip(void **state) {
    (void)state;
    round_trip("0", "0", 1);
    round_trip("0-1\n", "0-1", 2);
    round_trip("3,0-1", "0-1,3", 3);
    round_trip("0,1,2,5-7,9", "0-2,5-7,9", 7);
    round_trip("1023", "1023", 1);
    round_trip("", "", 0);
    round_trip("0-1023", "0-1023", 1024);
}

static void test_bad_lists_refused(void **state) {
    (void)state;
    const char *bad[] = {"a",    "1-",     "-1",  "3-1", "0,",  ",0",
                         "1024", "0-1024", "0;1", "0 1", "1,,2"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        core_set set;
        if (core_set_parse(bad[i], &set) == 0)
            fail_msg("'%s' accepted", bad[i]);
    }
}

static void test_long_list_truncated(void **state) {
    (void)state;
    core_set set = parsed("0,2,4,6,8,10,12,14,16,18,20,22,24,26,28,30,32,34,36,38");
    char text[16];
    core_set_format(&set, text, sizeof text);
    assert_string_equal(text, "0,2,4,6,8,10..."); /* 15 characters and the end */
}

static void test_intersection(void **state) {
    (void)state;
    core_set a = parsed("0-7,64-65"), b = parsed("6-70");
    core_set_and(&a, &b);
    char text[NODE_CORES_TEXT];
    core_set_format(&a, text, sizeof text);
    assert_string_equal(text, "6-7,64-65");
}

/* min(cores bound, node cores / ranks on the node), at least one. */
static void test_thread_share(void **state) {
    (void)state;
    assert_int_equal(node_thread_count(1, 2, 1), 1);  /* srun -c 1 alone on a 2-core node */
    assert_int_equal(node_thread_count(2, 2, 1), 2);  /* unbound, alone */
    assert_int_equal(node_thread_count(8, 8, 2), 4);  /* two unbound ranks share 8 */
    assert_int_equal(node_thread_count(4, 64, 2), 4); /* bound to 4 of a big node */
    assert_int_equal(node_thread_count(2, 2, 8), 1);  /* oversubscribed */
    assert_int_equal(node_thread_count(0, 0, 1), 1);
}

static const char *const OMPI_VARS[] = {
    "OMPI_MCA_orte_bound_at_launch", "OMPI_MCA_hwloc_base_binding_policy",
    "OMPI_MCA_rmaps_base_mapping_policy", "OMPI_MCA_rmaps_base_cpus_per_rank",
    "OMPI_MCA_rmaps_base_cpus_per_proc"};

static void launch_env(const char *policy_var, const char *value) {
    for (size_t i = 0; i < sizeof OMPI_VARS / sizeof OMPI_VARS[0]; i++)
        unsetenv(OMPI_VARS[i]);
    setenv("OMPI_MCA_orte_bound_at_launch", "1", 1);
    if (policy_var)
        setenv(policy_var, value, 1);
}

/* mpirun exports the binding policy a user asked for; its default leaves
 * only "bound at launch". */
static void test_default_binding(void **state) {
    (void)state;
    launch_env(NULL, NULL);
    assert_int_equal(node_default_binding(), 1);
    launch_env("OMPI_MCA_rmaps_base_mapping_policy", "slot"); /* --map-by slot: no PE= */
    assert_int_equal(node_default_binding(), 1);
    launch_env("OMPI_MCA_hwloc_base_binding_policy", "core"); /* --bind-to core */
    assert_int_equal(node_default_binding(), 0);
    launch_env("OMPI_MCA_rmaps_base_mapping_policy", "ppr:1:node:PE=1");
    assert_int_equal(node_default_binding(), 0);
    launch_env("OMPI_MCA_rmaps_base_cpus_per_rank", "1");
    assert_int_equal(node_default_binding(), 0);
    unsetenv("OMPI_MCA_orte_bound_at_launch"); /* srun, a singleton, --bind-to none */
    assert_int_equal(node_default_binding(), 0);
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_lists_round_trip),    cmocka_unit_test(test_bad_lists_refused),
        cmocka_unit_test(test_long_list_truncated), cmocka_unit_test(test_intersection),
        cmocka_unit_test(test_thread_share),        cmocka_unit_test(test_default_binding),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
