#!/bin/sh
# The warning before rendering when a member's lattice is coarser than the
# pixels it feeds (docs/running.md: When interleaving pays): a 33x41x25 volume at
# 512x512 with -i 1 gets it, on rank 0 only, with the figures and what to
# do; the same volume at 64x64, at -i 0 or with --volume-interleave off,
# and a 96^3 volume at 192x192 -i 1 (2 pixels a point), do not.
set -eu
NAME=interleave-advice
. tests/lib/mpi.sh
python3 tests/mpi/make_volume.py "$T/small.nrrd" 33 41 25 > /dev/null
python3 tests/mpi/make_volume.py "$T/big.nrrd" 96 96 96 > /dev/null
run() { # LOG VOLUME N args...
    log=$1 vol=$2 n=$3
    shift 3
    timeout 300 $MPI -np "$n" "$IVR" "$vol" -o "$log.png" "$@" > "$log.out" 2> "$log.err" ||
        { cat "$log.err"; fail "ivr $vol -np $n $*"; }
}
run "$T/warn" "$T/small.nrrd" 2 -i 1 --size 512x512
want="warning: -i 1 on this 33x41x25 volume at 512x512: each member renders 256x512 pixels from a lattice of 17x41x25 points, 12.5 pixels across per lattice point"
grep -qF "$want" "$T/warn.err" || { cat "$T/warn.err"; fail "no warning at 512x512 -i 1"; }
grep -qF "use -i 0, or an image of at most 82x82 at -i 1" "$T/warn.err" || { cat "$T/warn.err"; fail "the warning does not say what to do"; }
[ "$(grep -c '^warning: -i' "$T/warn.err")" -eq 1 ] || fail "the warning is not printed once (rank 0)"
run "$T/small64" "$T/small.nrrd" 2 -i 1 --size 64x64
run "$T/i0" "$T/small.nrrd" 2 -i 0 --size 512x512
run "$T/off" "$T/small.nrrd" 2 -i 1 --size 512x512 --volume-interleave off
run "$T/big" "$T/big.nrrd" 2 -i 1 --size 192x192
run "$T/small82" "$T/small.nrrd" 2 -i 1 --size 82x82 # the size the warning suggests
for case in small64 i0 off big small82; do
    ! grep -q '^warning: -i' "$T/$case.err" || { cat "$T/$case.err"; fail "$case: a warning where the lattice is fine enough"; }
done
echo "interleave-advice: the warning where the lattice is coarse, none elsewhere"
