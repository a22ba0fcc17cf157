#!/bin/sh
# The library (include/ivr.h; docs/library.md), through its users:
# - the heat mini-app (examples/c/heat.c) renders its field in situ from
#   ghost-layered blocks; its last frame equals, byte for byte, the ivr
#   program's render of the same field dumped as NRRD, with the same flags
#   and ranks: decompositions 1 x 1 x 1, 2 x 3 x 1, seven slabs of unequal
#   thickness with one rank holding nothing, at i = 0 and i = 1;
# - tests/mpi/library_check.c: every bad block, grid, type and flag fails
#   on every rank with one message naming it and writes nothing; a session
#   that changes camera, transfer function, size and values gives the
#   images of fresh sessions; ivr_wanted_block's boxes tile the grid and
#   render as slabs do; 1000 sessions made and destroyed, which under
#   AddressSanitizer must leak nothing (LeakSanitizer on for that run).
# About 25 s (normal build), 90 s under AddressSanitizer (fewer cases).
set -eu
NAME=library
. tests/lib/mpi.sh
HEAT="$B/examples/c/heat"
CHECK="$B/tests/mpi/library_check"
FLAGS="--size 120x96 --view 35,25"

# insitu NAME NP HEAT-ARGS... -- IVR-FLAGS...: the mini-app's last frame
# against the program's render of its dump.
insitu() {
    name=$1 np=$2
    shift 2
    mkdir -p "$T/$name"
    timeout 300 $MPI -np "$np" "$HEAT" --steps 6 --every 3 --frames "$T/$name/f_%02d.png" \
        --dump "$T/$name/field.nrrd" "$@" > "$T/$name.log" 2>&1 ||
        { cat "$T/$name.log"; fail "$name: the mini-app"; }
    grep -q '^step 6: render' "$T/$name.log" || { cat "$T/$name.log"; fail "$name: no step line"; }
    [ -s "$T/$name/f_03.png" ] || fail "$name: no frame of step 3"
    while [ "$1" != "--" ]; do shift; done
    shift
    timeout 300 $MPI -np "$np" "$IVR" "$T/$name/field.nrrd" "$@" -o "$T/$name/post.png" \
        > "$T/$name.post.log" 2>&1 || { cat "$T/$name.post.log"; fail "$name: ivr post hoc"; }
    cmp -s "$T/$name/f_06.png" "$T/$name/post.png" ||
        fail "$name: the in-situ frame differs from the program's render of the same field"
    echo "$name: in situ = post hoc, byte for byte"
}
insitu one 1 -- $FLAGS
insitu slabs7 7 --z-planes 2,9,0,5,7,3,10 -- $FLAGS
if ! sampled; then
    insitu cart6 6 --decomp 2x3x1 -- $FLAGS
    insitu cart6_i1 6 --decomp 2x3x1 -- $FLAGS -i 1
fi
insitu slabs4_i1 4 --z-planes 0,12,20,4 -- $FLAGS -i 1 --tf hot

# check MODE NP ARG: library_check's own assertions.
check() {
    timeout 300 $MPI -np "$2" "$CHECK" "$1" "$3" > "$T/check_$1.log" 2>&1 ||
        { cat "$T/check_$1.log"; fail "library_check $1"; }
    grep '^ok:' "$T/check_$1.log"
}
check errors 3 "$T"
[ -z "$(find "$T" -name 'never*')" ] || fail "a refused render left a file"
check changes 4 "$T"
check wanted 4 "$T"
cmp -s "$T/wanted.png" "$T/cut.png" || fail "the wanted blocks render otherwise than slabs"
echo "wanted blocks: the slabs' image, byte for byte"
if sampled; then # LeakSanitizer on (with full stacks, which the suppressions of
    # tests/lsan.supp need): a session must free all it took. A crash of
    # LeakSanitizer's own tracer with no leak report says nothing of ivr
    # (docs/design.md: Testing; seen twice in a row in one CI run), so it is
    # tried up to three times; a leak report fails at once.
    for try in 1 2 3; do
        rc=0
        ASAN_OPTIONS="$ASAN_OPTIONS:detect_leaks=1:fast_unwind_on_malloc=0" timeout 300 \
            $MPI -np 2 "$CHECK" churn 1000 > "$T/check_churn.log" 2>&1 || rc=$?
        [ "$rc" -ne 0 ] && grep -q 'Tracer caught signal' "$T/check_churn.log" &&
            ! grep -q 'detected memory leaks' "$T/check_churn.log" && [ "$try" -lt 3 ] || break
        echo "note: LeakSanitizer's tracer crashed (no leak reported); churn again"
    done
    [ "$rc" -eq 0 ] || { cat "$T/check_churn.log"; fail "library_check churn"; }
    grep '^ok:' "$T/check_churn.log"
else
    check churn 2 1000
fi
echo "library: every check holds"
