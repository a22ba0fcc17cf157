#!/bin/sh
# The load stage on 1, 2, 4 and 8 ranks (tests/mpi/load_check.c): MPI-IO
# reads, tent filter and streaming against a serial reference, and failures
# that must not hang. Each run has a time limit so a deadlock fails.
# Needs IVR_BUILD (build/opt or build/asan) and IVR_TMP from run-tests.sh.
set -eu
BUILD=${IVR_BUILD:-build/opt}
PROG="$BUILD/tests/mpi/load_check"
TMP=${IVR_TMP:-/tmp}/load
# The out-of-memory check asks for petabytes: let the sanitizer's malloc
# return NULL as the real one does instead of aborting.
export ASAN_OPTIONS="${ASAN_OPTIONS:-}:allocator_may_return_null=1:fast_unwind_on_malloc=0"
[ -x "$PROG" ] || { echo "missing $PROG (make $PROG)"; exit 1; }
for n in 1 2 4 8; do
    rm -rf "$TMP/np$n" && mkdir -p "$TMP/np$n"
    echo "== mpirun -np $n $PROG"
    timeout 120 mpirun --oversubscribe -np "$n" "$PROG" "$TMP/np$n"
done
rm -rf "$TMP"
