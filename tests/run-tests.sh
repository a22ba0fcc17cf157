#!/bin/sh
# Runs every test against one build variant (build/opt or build/asan):
# the cmocka programs, then the end-to-end and MPI scripts. Each program has
# a time limit so that a deadlock fails instead of hanging CI. Prints
# "N passed, M failed" and exits non-zero if anything failed.
set -u
BUILD=${1:?usage: run-tests.sh BUILD_DIR}
export IVR_BUILD="$BUILD"
export IVR="$BUILD/ivr"
export LSAN_OPTIONS="suppressions=$(pwd)/tests/lsan.supp:print_suppressions=0"
# fast_unwind_on_malloc=0: leaks inside OpenMPI plugins that are unloaded
# before the leak check would otherwise show as "unknown module" frames that
# the suppressions cannot name.
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:fast_unwind_on_malloc=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
export OMPI_MCA_btl="self,vader" OMPI_MCA_rmaps_base_oversubscribe=1
export POCL_CACHE_DIR="${POCL_CACHE_DIR:-$(pwd)/build/pocl-cache}"
export IVR_TMP="$(pwd)/$BUILD/test-tmp"
rm -rf "$IVR_TMP" && mkdir -p "$IVR_TMP"
passed=0
failed=0
failures=""
run() { # name, time limit, command...
    name=$1
    limit=$2
    shift 2
    log="$IVR_TMP/$(echo "$name" | tr '/' '_').log"
    ok=0
    timeout "$limit" "$@" >"$log" 2>&1 && ok=1
    # LeakSanitizer's own tracer occasionally crashes on a loaded machine
    # ("LeakSanitizer has encountered a fatal error"): a tool failure, not a
    # test's, so that one case is run once more.
    if [ "$ok" -eq 0 ] && grep -q "LeakSanitizer has encountered a fatal error" "$log"; then
        echo "RETRY $name (LeakSanitizer's tracer crashed)"
        timeout "$limit" "$@" >"$log" 2>&1 && ok=1
    fi
    if [ "$ok" -eq 1 ]; then
        passed=$((passed + 1))
        echo "PASS $name"
    else
        failed=$((failed + 1))
        failures="$failures $name"
        echo "FAIL $name (log: $log)"
        tail -n 30 "$log" | sed 's/^/    /'
    fi
}
for t in "$BUILD"/tests/*/test_*; do
    [ -x "$t" ] || continue
    case "$t" in *.o | *.d) continue ;; esac
    run "${t#"$BUILD"/}" 600 "$t"
done
# The scripts run many MPI processes. LeakSanitizer's stop-the-world tracer
# crashes in them now and then on a loaded machine (signal 11 in the tracer,
# not in ivr), so they keep ASan's and UBSan's error checks but not its leak
# check; leaks are checked by the programs above and by `make valgrind`.
SCRIPT_ASAN_OPTIONS="$ASAN_OPTIONS:detect_leaks=0"
for s in tests/e2e/*.sh tests/mpi/*.sh tests/tools/*.sh; do
    [ -f "$s" ] || continue
    run "$s" 900 env ASAN_OPTIONS="$SCRIPT_ASAN_OPTIONS" sh "$s"
done
# The emulated-cluster tests (tests/cluster: fake nodes in network
# namespaces) run where this machine can create namespaces (root, or
# unprivileged user namespaces); elsewhere they are skipped, saying why.
skipped=0
cluster_skip=$(sh -c '. tests/cluster/cluster.sh && { cluster_probe || echo "$cluster_reason"; }')
for s in tests/cluster/*.sh; do
    [ "$s" != tests/cluster/cluster.sh ] || continue
    if [ -n "$cluster_skip" ]; then
        skipped=$((skipped + 1))
        echo "SKIP $s (cluster tests skipped: cannot create network namespaces: $cluster_skip)"
        continue
    fi
    run "$s" 300 env ASAN_OPTIONS="$SCRIPT_ASAN_OPTIONS" sh "$s"
done
# The browser test (tests/serve) exits 77, saying why, where chromium,
# chromium-driver or python3-selenium is missing, and the Slurm test
# (tests/slurm) where Slurm cannot run here: a skip, not a failure.
for s in tests/serve/*.sh tests/slurm/*.sh; do
    [ -f "$s" ] || continue
    log="$IVR_TMP/$(echo "$s" | tr '/' '_').log"
    rc=0
    timeout 180 env ASAN_OPTIONS="$SCRIPT_ASAN_OPTIONS" sh "$s" >"$log" 2>&1 || rc=$?
    if [ "$rc" -eq 77 ]; then
        skipped=$((skipped + 1))
        echo "SKIP $s ($(grep -m1 '^SKIP:' "$log" | sed 's/^SKIP: //'))"
    elif [ "$rc" -eq 0 ]; then
        passed=$((passed + 1))
        echo "PASS $s"
    else
        failed=$((failed + 1))
        failures="$failures $s"
        echo "FAIL $s (log: $log)"
        tail -n 30 "$log" | sed 's/^/    /'
    fi
done
summary="$passed passed, $failed failed"
[ "$skipped" -eq 0 ] || summary="$summary, $skipped skipped"
echo "$summary"
[ "$failed" -eq 0 ] || { echo "failed:$failures"; exit 1; }
