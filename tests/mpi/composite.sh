#!/bin/sh
# Compositing and gathering on 1 to 8 and 12 ranks (tests/mpi/composite_check.c):
# the radix-k rounds (binary swap on 2, 4, 8; radices 3, 5, 7, 3x2, 2x2x3
# otherwise) against the serial and tree composites, use_bbox on and off
# bit-identical, exact byte counts, pixel-interleaved gather and rearrange,
# RGB8 rounding. Each run has a time limit so a deadlock fails.
# Needs IVR_BUILD (build/opt or build/asan) from run-tests.sh.
set -eu
BUILD=${IVR_BUILD:-build/opt}
PROG="$BUILD/tests/mpi/composite_check"
[ -x "$PROG" ] || { echo "missing $PROG (make $PROG)"; exit 1; }
for n in 1 2 3 4 5 6 7 8 12; do
    echo "== mpirun -np $n $PROG"
    timeout 120 mpirun --oversubscribe -np "$n" "$PROG"
done
