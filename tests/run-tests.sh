#!/bin/sh
# Runs every test against one build variant (build/opt or build/asan):
# the cmocka programs, then the end-to-end and MPI scripts. Each program has
# a time limit so that a deadlock fails instead of hanging CI. Prints
# "N passed, M failed" and exits non-zero if anything failed.
#   sh tests/run-tests.sh BUILD_DIR             every test
#   sh tests/run-tests.sh BUILD_DIR TEST...     those (tests/unit/test_volume,
#                                               tests/mpi/errors.sh, ...)
#   sh tests/run-tests.sh BUILD_DIR --quick     the cmocka programs only
set -u
BUILD=${1:?usage: run-tests.sh BUILD_DIR [--quick | TEST...]}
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
skipped=0
failures=""
skips=""
# run NAME LIMIT COMMAND...: a PASS on exit 0. Exit 77 is a skip only when
# the log says why on a "SKIP: reason" line; anything else, a timeout
# included, is a FAIL.
run() {
    name=$1
    limit=$2
    shift 2
    log="$IVR_TMP/$(echo "$name" | tr '/' '_').log"
    rc=0
    t0=$(date +%s)
    timeout "$limit" "$@" >"$log" 2>&1 || rc=$?
    # LeakSanitizer's own tracer occasionally crashes on a loaded machine
    # ("LeakSanitizer has encountered a fatal error"): a tool failure, not a
    # test's, so that one case is run once more.
    if [ "$rc" -ne 0 ] && grep -q "LeakSanitizer has encountered a fatal error" "$log"; then
        echo "RETRY $name (LeakSanitizer's tracer crashed)"
        rc=0
        timeout "$limit" "$@" >"$log" 2>&1 || rc=$?
    fi
    reason=$(grep -m1 '^SKIP:' "$log" | sed 's/^SKIP: //')
    took="$(($(date +%s) - t0)) s"
    if [ "$rc" -eq 0 ]; then
        passed=$((passed + 1))
        echo "PASS $name ($took)"
    elif [ "$rc" -eq 77 ] && [ -n "$reason" ]; then
        skip "$name" "$reason"
    else
        failed=$((failed + 1))
        failures="$failures $name"
        why="exit $rc"
        [ "$rc" -ne 124 ] || why="no exit within $limit s"
        [ "$rc" -ne 77 ] || why="exit 77 without a SKIP: line"
        echo "FAIL $name ($why after $took; log: $log)"
        tail -n 30 "$log" | sed 's/^/    /'
    fi
}
skip() { # NAME REASON
    skipped=$((skipped + 1))
    skips="$skips $1"
    echo "SKIP $1 ($2)"
}
# The scripts run many MPI processes. LeakSanitizer's stop-the-world tracer
# crashes in them now and then on a loaded machine (signal 11 in the tracer,
# not in ivr), so they keep ASan's and UBSan's error checks but not its leak
# check; leaks are checked by the programs above and by `make valgrind`.
# Without the leak check, slow unwinding on every malloc (which gives the
# leak reports whole stacks) buys nothing and costs most of an ASan rank's
# CPU: fast unwinding cut a 4-rank ivr run from 4.4 to 0.7 s of user time.
SCRIPT_ASAN_OPTIONS="$ASAN_OPTIONS:detect_leaks=0:fast_unwind_on_malloc=1"
# The emulated-cluster tests (tests/cluster: fake nodes in network
# namespaces) run where this machine can create namespaces (root, or
# unprivileged user namespaces); elsewhere they are skipped, saying why.
cluster_skip=""
cluster_probed=0
run_one() { # TEST: a cmocka program tests/KIND/test_NAME or a script tests/KIND/NAME.sh
    case $1 in
    tests/cluster/*.sh)
        if [ "$cluster_probed" -eq 0 ]; then
            cluster_skip=$(sh -c '. tests/cluster/cluster.sh && { cluster_probe || echo "$cluster_reason"; }')
            cluster_probed=1
        fi
        if [ -n "$cluster_skip" ]; then
            skip "$1" "cluster tests skipped: cannot create network namespaces: $cluster_skip"
        else
            run "$1" 300 env ASAN_OPTIONS="$SCRIPT_ASAN_OPTIONS" sh "$1"
        fi
        ;;
    # The browser tests exit 77, saying why, where chromium, chromium-driver
    # or python3-selenium is missing, and the Slurm test where Slurm cannot
    # run here.
    tests/serve/*.sh | tests/slurm/*.sh) run "$1" 180 env ASAN_OPTIONS="$SCRIPT_ASAN_OPTIONS" sh "$1" ;;
    *.sh) run "$1" 900 env ASAN_OPTIONS="$SCRIPT_ASAN_OPTIONS" sh "$1" ;;
    tests/*/test_*) run "$1" 600 "$BUILD/$1" ;;
    *) echo "run-tests.sh: '$1' is neither tests/KIND/test_NAME nor tests/KIND/NAME.sh" >&2; exit 2 ;;
    esac
}
# Every test, or those named after BUILD_DIR (`--quick`: the cmocka programs
# alone, for the edit loop).
all_programs() {
    for t in "$BUILD"/tests/*/test_*; do
        [ -x "$t" ] || continue
        case "$t" in *.o | *.d) continue ;; esac
        echo "${t#"$BUILD"/}"
    done
}
all_scripts() {
    for s in tests/lint/*.sh tests/e2e/*.sh tests/mpi/*.sh tests/tools/*.sh tests/python/*.sh tests/cluster/*.sh tests/serve/*.sh tests/slurm/*.sh; do
        [ -f "$s" ] && [ "$s" != tests/cluster/cluster.sh ] && echo "$s"
    done
}
shift
if [ "${1:-}" = --quick ]; then
    set -- $(all_programs)
elif [ "$#" -eq 0 ]; then
    set -- $(all_programs) $(all_scripts)
fi
for t in "$@"; do
    run_one "$t"
done
# The closing line counts the skips, and the next one names them: a run that
# skipped something says so where it ends.
summary="$passed passed, $failed failed"
[ "$skipped" -eq 0 ] || summary="$summary, $skipped skipped"
echo "$summary"
[ "$skipped" -eq 0 ] || echo "skipped:$skips"
[ "$failed" -eq 0 ] || { echo "failed:$failures"; exit 1; }
