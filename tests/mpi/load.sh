#!/bin/sh
# The load stage on 1, 2, 4 and 8 ranks (tests/mpi/load_check.c): MPI-IO
# reads, the group exchange, the filters and streaming against a serial
# reference and the per-member path, bit for bit, and failures that must
# not hang. Each run has a time limit so a deadlock fails.
# Needs IVR_BUILD (build/opt or build/asan) and IVR_TMP from run-tests.sh.
# Under AddressSanitizer (build/asan) the 8-rank run checks the fixed
# "quick" sample (uint8 and float, every i, every filter, volume
# interleaving on, one-plane slabs, then the failures): the full matrix
# there takes over a minute on two cores; 1, 2 and 4 ranks run in full.
set -eu
BUILD=${IVR_BUILD:-build/opt}
PROG="$BUILD/tests/mpi/load_check"
TMP=${IVR_TMP:-/tmp}/load
# The out-of-memory check asks for petabytes: let the sanitizer's malloc
# return NULL as the real one does instead of aborting.
export ASAN_OPTIONS="${ASAN_OPTIONS:-}:allocator_may_return_null=1"
[ -x "$PROG" ] || { echo "missing $PROG (make $PROG)"; exit 1; }
for n in 1 2 4 8; do
    sample=""
    case "$BUILD" in *asan*) [ "$n" -eq 8 ] && sample=quick ;; esac
    rm -rf "$TMP/np$n" && mkdir -p "$TMP/np$n"
    echo "== mpirun -np $n $PROG $sample"
    timeout 120 mpirun --oversubscribe -np "$n" "$PROG" "$TMP/np$n" $sample
done
rm -rf "$TMP"
