#!/bin/sh
# `make bench-hdf5`: the load stage of a 512^3 float volume read as NRRD
# (MPI-IO), as a contiguous HDF5 dataset and as a chunked one (64^3 chunks +
# deflate), through parallel HDF5, on 1, 2, 4 and 8 ranks in the same run
# (docs/benchmarks.md, "HDF5 load"). A benchmark, never a test: the figures
# depend on the disk, the page cache (warm here: every file is read once
# before timing) and the machine's load. Each figure is the median of 3
# runs of `stages.load.max` of --stats: the slowest rank's load, value-range
# scan included. Goal: contiguous HDF5 <= 1.2x NRRD. BENCH_HDF5_RUNS
# (default 3, odd) runs per figure; BENCH_HDF5_CHUNKED=0 leaves out the
# chunked file (its runs take 10x the others'). Usage:
#   sh tools/bench-hdf5.sh [SIDE]   (default 512; scratch in
#   BENCH_HDF5_TMP, default /tmp, needs 3 x SIDE^3 x 4 bytes free; removed at
#   the end)
set -eu
SIDE=${1:-512}
IVR=${IVR:-./ivr}
BASE=${BENCH_HDF5_TMP:-/tmp}
RANKS=${BENCH_HDF5_RANKS:-1 2 4 8}
RUNS=${BENCH_HDF5_RUNS:-3}
CHUNKED=${BENCH_HDF5_CHUNKED:-1}
case $RUNS in *[!0-9]* | '' | 0 | *[02468]) echo "bench-hdf5: BENCH_HDF5_RUNS must be an odd count"; exit 1 ;; esac
PY=/usr/bin/python3
case $IVR in /*) ;; *) IVR="$(pwd)/${IVR#./}" ;; esac
[ -x "$IVR" ] || { echo "bench-hdf5: no $IVR (make ivr)"; exit 1; }
$PY -c 'import h5py' 2>/dev/null || { echo "bench-hdf5: needs h5py (Debian python3-h5py)"; exit 1; }
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
MPI="mpirun --oversubscribe --bind-to none --mca btl self,vader"
sh tools/cpu-isa.sh "$IVR"
echo "ivr HDF5 load benchmark, ${SIDE}^3 float, load average $(cut -d' ' -f1-3 /proc/loadavg)"
need_kb=$((3 * SIDE * SIDE * SIDE * 4 / 1024 + 65536))
free_kb=$(df -Pk "$BASE" | awk 'NR == 2 { print $4 }')
echo "scratch $BASE: $((free_kb / 1048576)) GiB free, $((need_kb / 1048576 + 1)) GiB needed"
if [ "$free_kb" -lt "$need_kb" ]; then
    echo "bench-hdf5: skipped, too little free space in $BASE (set BENCH_HDF5_TMP)"
    exit 0
fi
DIR=$(mktemp -d "$BASE/ivr-bench-hdf5.XXXXXX")
trap 'rm -rf "$DIR"' EXIT INT TERM

# The same field three times, written slab by slab (64 planes at a time):
# a smooth blob plus noise, so that deflate has real work.
$PY - "$DIR" "$SIDE" <<'PYEOF'
import sys
import h5py
import numpy as np
out, n = sys.argv[1], int(sys.argv[2])
rng = np.random.default_rng(1)
x = np.linspace(-1, 1, n, dtype=np.float32)
chunk = min(64, n)
with open(out + "/v.nrrd", "wb") as nrrd, h5py.File(out + "/c.h5", "w") as fc, \
        h5py.File(out + "/k.h5", "w") as fk:
    nrrd.write(("NRRD0004\ntype: float\ndimension: 3\nsizes: %d %d %d\nencoding: raw\n"
                "endian: little\n\n" % (n, n, n)).encode())
    dc = fc.create_dataset("density", (n, n, n), dtype="<f4")
    dk = fk.create_dataset("density", (n, n, n), dtype="<f4", chunks=(chunk,) * 3,
                           compression="gzip", compression_opts=4)
    for z0 in range(0, n, chunk):
        z = x[z0:z0 + chunk][:, None, None]
        slab = np.exp(-4 * (x[None, None, :] ** 2 + x[None, :, None] ** 2 + z ** 2))
        slab = (slab + 0.05 * rng.standard_normal(slab.shape)).astype("<f4")
        nrrd.write(slab.tobytes())
        dc[z0:z0 + chunk] = slab
        dk[z0:z0 + chunk] = slab
PYEOF
cat "$DIR"/v.nrrd "$DIR"/c.h5 "$DIR"/k.h5 >/dev/null
ls -l "$DIR" | awk 'NR > 1 { printf "  %s %.1f MiB\n", $NF, $5 / 1048576 }'

load_of() { # STATS.json -> the slowest rank's load seconds
    $PY -c 'import json, sys; print(json.load(open(sys.argv[1]))["stages"]["load"]["max"])' "$1"
}
run() { # N VOLUME -> load seconds of one run
    $MPI -np "$1" "$IVR" "$2" --size 32x32 --tf grey -o "$DIR/x.png" --stats "$DIR/s.json" \
        >"$DIR/run.log" 2>&1 || { cat "$DIR/run.log"; exit 1; }
    load_of "$DIR/s.json"
}
median() { printf '%s\n' "$@" | sort -g | sed -n "$(($# / 2 + 1))p"; }

printf '%-6s %10s %12s %12s %10s %10s\n' ranks "NRRD s" "HDF5 cont s" "chunked s" "cont/NRRD" \
    "chunk/NRRD"
for n in $RANKS; do
    a= b= c=
    for _ in $(seq "$RUNS"); do # the formats interleaved, so that a load swing hits them alike
        a="$a $(run "$n" "$DIR/v.nrrd")"
        b="$b $(run "$n" "$DIR/c.h5:/density")"
        [ "$CHUNKED" = 0 ] || c="$c $(run "$n" "$DIR/k.h5:/density")"
    done
    ma=$(median $a) mb=$(median $b) mc=$([ -z "$c" ] || median $c)
    awk -v n="$n" -v a="$ma" -v b="$mb" -v c="$mc" 'BEGIN {
        if (c == "") printf "%-6d %10.3f %12.3f %12s %9.2fx %10s\n", n, a, b, "-", b / a, "-"
        else printf "%-6d %10.3f %12.3f %12.3f %9.2fx %9.2fx\n", n, a, b, c, b / a, c / a }'
done
echo "median of $RUNS runs of stages.load.max (value-range scan included); goal: contiguous <= 1.2x NRRD"
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
