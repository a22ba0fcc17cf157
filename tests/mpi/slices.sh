#!/bin/sh
# The slice renderer plugs into the same pipeline: i = 0 on N = 2 and 4
# gives the N = 1 image (≤ 1/255), bricks drawing every plane once, and the
# statistics name the renderer.
set -eu
NAME=slices
. tests/lib/mpi.sh
python3 tests/mpi/make_volume.py "$T/vol.nrrd" 61 48 40 1 1.2 0.8
printf '0 0 0 0 0\n50 0.3 0.5 1 0\n120 1 0.6 0.3 0.06\n255 1 1 0.9 0.5\n' > "$T/tf"
for view in "--view 30,25" "--view 120,-40 --fov 35"; do
    for n in 1 2 4; do
        timeout 300 $MPI -np $n "$B/ivr" "$T/vol.nrrd" --renderer slices --size 96x80 --tf "$T/tf" \
            $view --stats "$T/s$n.json" -o "$T/s$n.png" > "$T/log" 2>&1 || { cat "$T/log"; exit 1; }
    done
    for n in 2 4; do
        "$B/ivr-compare" "$T/s1.png" "$T/s$n.png" --max-diff 1 ||
            { echo "FAIL: slices N=$n differs from N=1 ($view)"; exit 1; }
    done
done
grep -q '"renderer":.*"slices"' "$T/s4.json" || { echo "FAIL: statistics do not name the renderer"; exit 1; }
echo "slices: N = 2, 4 equal N = 1"
