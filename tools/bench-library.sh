#!/bin/sh
# `make bench-library`: the library's in-situ path (docs/library.md) on the
# heat mini-app (examples/c/heat.c), SIDE^3 float on 2, 4 and 8 ranks: per
# rendered step, rank 0's redistribution seconds (value-range scan
# included) against the ivr program's load of the same field from NRRD
# (--stats stages.load.max, scan included), and the render's share of the
# step (render / (render + the solver's steps since the last frame)). The
# first frame (device, kernels) is left out; each figure is the median of
# the later frames, and the NRRD load the median of 3 runs. A benchmark,
# never a test: the figures depend on the machine's load. Usage:
#   sh tools/bench-library.sh [SIDE]   (default 192)
set -eu
SIDE=${1:-192}
RANKS=${BENCH_LIBRARY_RANKS:-2 4 8}
B=${IVR_BUILD:-build/opt}
HEAT="$(pwd)/$B/examples/c/heat" IVR="$(pwd)/$B/ivr"
PY=/usr/bin/python3
[ -x "$HEAT" ] && [ -x "$IVR" ] || { echo "bench-library: make examples ivr first"; exit 1; }
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
MPI="mpirun --oversubscribe --bind-to none --mca btl self,vader"
DIR=$(mktemp -d "${TMPDIR:-/tmp}/ivr-bench-library.XXXXXX")
trap 'rm -rf "$DIR"' EXIT INT TERM
sh tools/cpu-isa.sh "$IVR"
echo "ivr library benchmark: heat ${SIDE}^3 float, 512x512 frames every 5 steps," \
    "load average $(cut -d' ' -f1-3 /proc/loadavg)"
FLAGS="--size 512x512 --tf hot"
median() { printf '%s\n' "$@" | sort -g | awk '{ v[NR] = $1 } END { print v[int((NR + 1) / 2)] }'; }
printf '%-6s %16s %12s %10s %14s\n' ranks "redistribute s" "NRRD load s" "ratio" "render share"
for n in $RANKS; do
    $MPI -np "$n" "$HEAT" --grid "$SIDE,$SIDE,$SIDE" --steps 20 --every 5 \
        --frames "$DIR/f_%04d.png" --dump "$DIR/field.nrrd" -- $FLAGS > "$DIR/heat.log" 2>&1 ||
        { cat "$DIR/heat.log"; exit 1; }
    later=$(grep '^step' "$DIR/heat.log" | sed 1d)
    redis=$(median $(echo "$later" | sed 's/.*(redistribution \([0-9.]*\) s).*/\1/'))
    share=$(median $(echo "$later" | sed 's/.* = \([0-9]*\) %.*/\1/'))
    loads=
    for _ in 1 2 3; do
        $MPI -np "$n" "$IVR" "$DIR/field.nrrd" $FLAGS -o "$DIR/post.png" --stats "$DIR/s.json" \
            > "$DIR/post.log" 2>&1 || { cat "$DIR/post.log"; exit 1; }
        loads="$loads $($PY -c 'import json,sys; print(json.load(open(sys.argv[1]))["stages"]["load"]["max"])' "$DIR/s.json")"
    done
    load=$(median $loads)
    awk -v n="$n" -v r="$redis" -v l="$load" -v s="$share" 'BEGIN {
        printf "%-6d %16.3f %12.3f %9.2fx %13d%%\n", n, r, l, r / l, s }'
done
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
