#!/bin/sh
# Compositing and gathering on 1, 2, 4 and 8 ranks (tests/mpi/composite_check.c):
# binary swap against the serial and tree composites, use_bbox on and off
# bit-identical, exact byte counts, pixel-interleaved gather and rearrange,
# RGB8 rounding. Each run has a time limit so a deadlock fails.
# Needs IVR_BUILD (build/opt or build/asan) from run-tests.sh.
set -eu
BUILD=${IVR_BUILD:-build/opt}
PROG="$BUILD/tests/mpi/composite_check"
# Slow unwinding gives LeakSanitizer whole stacks through libmpi, so that
# tests/lsan.supp matches what OpenMPI's components keep (fast unwinding
# stops in unloaded components and names no library).
export ASAN_OPTIONS="${ASAN_OPTIONS:-}:fast_unwind_on_malloc=0"
[ -x "$PROG" ] || { echo "missing $PROG (make $PROG)"; exit 1; }
for n in 1 2 4 8; do
    echo "== mpirun -np $n $PROG"
    timeout 120 mpirun --oversubscribe -np "$n" "$PROG"
done
