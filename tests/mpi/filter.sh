#!/bin/sh
# Member-lattice filters (host/plan/filter.c; docs/design.md: Volume interleaving)
# on a generated 48^3 uint8 volume with a one-voxel-thin opaque plate at the
# odd plane x = 23 (off the even lattice of every i = 1 member), a thin plate
# along y and a soft ball, unshaded, --ert 1, 128x128:
#   - the default filter is opacity and the statistics name it;
#   - it is deterministic: the same N, i and volume give the same PNG, byte
#     for byte (N = 2, i = 1, twice);
#   - exact invariants: i = 0 on 2 ranks and --volume-interleave off at
#     i = 1 equal one rank within 1/255 (the filter does not act there);
#   - quality: PSNR of i = 1 against i = 0 on 2 ranks (the lattice stride 2
#     along x). Measured: opacity 22.65 dB, none 16.29, tent 13.99 (+6.4 dB
#     over the better); on 8 ranks at i = 3 (normal build only) opacity
#     20.09, none 15.16, tent 11.91 (+4.9 dB). Each bar is the measured
#     figure less 1.5 dB: opacity at least 21.15 / 18.59 dB, and at least
#     max(tent, none) + 4.9 / + 3.4 dB. (lsq alone,
#     the default's base, loses 0.3 dB to none here: the plates are what the
#     opacity rescue is for.)
# Needs $IVR_BUILD (ivr, ivr-compare) and $IVR_TMP; run by tests/run-tests.sh.
set -eu
NAME=filter
. tests/lib/mpi.sh
VOL="$T/plate.nrrd"
python3 tests/mpi/make_volume.py "$VOL" 48 48 48 --scene plate
printf '0 0 0 0 0\n60 0 0 0 0\n120 0.3 0.6 0.9 0.05\n180 0.9 0.5 0.3 0.3\n255 1 0.9 0.6 0.9\n' \
    >"$T/tf"
render() { # N I OUT args...
    n=$1 i=$2 out=$3
    shift 3
    timeout 300 $MPI -np "$n" "$IVR" "$VOL" --tf "$T/tf" --view 30,25 --size 128x128 --no-shade \
        --ert 1 -i "$i" -o "$out" "$@" >"$out.log" 2>&1 || {
        cat "$out.log"
        fail "ivr -np $n -i $i $* failed"
    }
}
psnr() { # A B: the PSNR ivr-compare prints (inf for equal images)
    "$CMP" "$1" "$2" | sed -n 's/^PSNR \([^ ]*\) dB.*/\1/p'
}
within_one_level() { # A B: no channel differs by more than 1/255
    "$CMP" "$1" "$2" | grep -q "max channel difference [01]$"
}

render 1 0 "$T/one.png"
render 2 0 "$T/i0.png" --stats "$T/i0.json"
render 2 1 "$T/i1.png" --stats "$T/i1.json"
render 2 1 "$T/i1-again.png"
[ "$(json "$T/i1.json" "s['filter']")" = opacity ] || fail "the statistics do not name the default filter opacity"
cmp -s "$T/i1.png" "$T/i1-again.png" || fail "two runs of N=2 i=1 gave different images"
echo "ok: default filter opacity, deterministic (N=2 i=1 twice, same bytes)"
within_one_level "$T/one.png" "$T/i0.png" || fail "i=0 on 2 ranks differs from one rank"
render 2 1 "$T/vi-off.png" --volume-interleave off
within_one_level "$T/one.png" "$T/vi-off.png" ||
    fail "--volume-interleave off at i=1 differs from one rank"
echo "ok: i=0 and --volume-interleave off equal one rank within 1/255"

quality() { # N I LEAST MARGIN: the filters at interleave I on N ranks
    qn=$1 qi=$2 least=$3 margin=$4
    render "$qn" 0 "$T/q$qn-0.png"
    for f in tent none; do
        render "$qn" "$qi" "$T/q$qn-$qi-$f.png" --filter "$f"
    done
    render "$qn" "$qi" "$T/q$qn-$qi-opacity.png"
    o=$(psnr "$T/q$qn-0.png" "$T/q$qn-$qi-opacity.png")
    t=$(psnr "$T/q$qn-0.png" "$T/q$qn-$qi-tent.png")
    p=$(psnr "$T/q$qn-0.png" "$T/q$qn-$qi-none.png")
    echo "N=$qn i=$qi PSNR against i=0: opacity $o dB, tent $t dB, none $p dB"
    python3 -c "import sys; o,t,p,l,m=map(float,sys.argv[1:]); sys.exit(0 if o >= l and o >= max(t,p)+m else 1)" \
        "$o" "$t" "$p" "$least" "$margin" ||
        fail "opacity ($o dB) is under $least dB or under max(tent $t, none $p) + $margin dB"
    echo "ok: N=$qn i=$qi opacity >= $least dB and >= max(tent, none) + $margin dB"
}
quality 2 1 21.15 4.9
case "$B" in
*asan*) ;;
*) quality 8 3 18.59 3.4 ;;
esac
echo "filter: all checks passed"
