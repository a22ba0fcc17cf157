#!/bin/sh
# `make bench-convert`: ivr-convert's memory and speed on a 1024^3 uint8 raw
# dump (1 GiB) and a 512^3 float one (docs/benchmarks.md, "Converter"). A
# benchmark, never a test: the figures depend on the disk, the page cache
# and the machine's load. Times `cp` of each file, then
#   raw -> NRRD (streamed, slab by slab),
#   raw -> detached header (the dump named in place: a header only),
#   float -> uint8 NRRD with --window auto (three passes: two counting the
#   values for the percentiles, one converting),
# and prints the wall time, the throughput against cp of the same file and
# the peak resident memory of each (/usr/bin/time's maximum RSS). Goals:
# peak <= 256 MiB + one slab, throughput >= 0.5x cp. BENCH_CONVERT_WHOLE=1
# adds the whole-volume path (IVR_CONVERT_SLAB_PLANES=0; ~5 GB resident).
# Scratch files go to BENCH_CONVERT_TMP (default /tmp), need 4 GB free and
# are removed at the end.
set -eu
CONVERT=${IVR_CONVERT:-./ivr-convert}
BASE=${BENCH_CONVERT_TMP:-/tmp}
WHOLE=${BENCH_CONVERT_WHOLE:-0}
PY=/usr/bin/python3
case $CONVERT in /*) ;; *) CONVERT="$(pwd)/$CONVERT" ;; esac
[ -x "$CONVERT" ] || { echo "bench-convert: no $CONVERT (make ivr-convert)"; exit 1; }
[ -x /usr/bin/time ] || { echo "bench-convert: needs /usr/bin/time (Debian package time)"; exit 1; }
free_kb=$(df -Pk "$BASE" | awk 'NR == 2 { print $4 }')
echo "ivr-convert benchmark on $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg)"
echo "scratch $BASE: $((free_kb / 1048576)) GiB free"
if [ "$free_kb" -lt $((4 * 1048576)) ]; then
    echo "bench-convert: skipped, fewer than 4 GiB free in $BASE (set BENCH_CONVERT_TMP)"
    exit 0
fi
DIR=$(mktemp -d "$BASE/ivr-bench-convert.XXXXXX")
trap 'rm -rf "$DIR"' EXIT INT TERM
cd "$DIR"

# 1 GiB of a repeated random MiB; 512^3 float: a smooth field plus noise.
$PY - <<'PYEOF'
import os
import numpy as np
rng = np.random.default_rng(1)
mib = rng.integers(0, 256, 1 << 20, dtype=np.uint8).tobytes()
with open('u8.raw', 'wb') as f:
    for _ in range(1024):
        f.write(mib)
x = np.linspace(-1, 1, 512, dtype=np.float32)
with open('f32.raw', 'wb') as f:
    for z in range(512):
        plane = np.exp(-4 * (x[None, :] ** 2 + x[:, None] ** 2 + x[z] ** 2))
        f.write((plane + 0.05 * rng.standard_normal((512, 512))).astype(np.float32).tobytes())
PYEOF
sync

# run NAME BYTES CP_SECONDS COMMAND...: one timed line
run() {
    name=$1 bytes=$2 cp_s=$3
    shift 3
    sync
    /usr/bin/time -f '%e %M' -o time.txt "$@" >run.out 2>run.err || { cat run.err; exit 1; }
    set -- $(tail -n 1 time.txt)
    awk -v n="$name" -v s="$1" -v kb="$2" -v b="$bytes" -v c="$cp_s" 'BEGIN {
        t = s > 0 ? s : 0.01
        rel = sprintf("%.2fx", c / t)
        printf "%-34s %8.2f %9.0f %8s %10.0f\n", n, s, b / 1048576 / t, rel, kb / 1024 }'
}
cp_time() { # FILE -> seconds of cp to a fresh file (page cache warm; the faster of 2)
    cat "$1" >/dev/null
    best=
    for _ in 1 2; do
        sync
        /usr/bin/time -f '%e' -o time.txt cp "$1" copy.raw
        rm -f copy.raw
        t=$(tail -n 1 time.txt)
        best=$(awk -v a="$t" -v b="${best:-$t}" 'BEGIN { print (a < b ? a : b) }')
    done
    echo "$best"
}
U8=$((1 << 30)) F32=$((512 * 512 * 512 * 4))
cp_u8=$(cp_time u8.raw)
printf '%-34s %8s %9s %8s %10s\n' "run" "wall s" "MiB/s" "vs cp" "peak MiB"
printf '%-34s %8.2f %9.0f %8s %10s\n' "cp 1024^3 uint8 (1 GiB)" "$cp_u8" \
    "$(awk -v s="$cp_u8" 'BEGIN { print 1024 / (s > 0 ? s : 0.01) }')" "1.00x" "-"
run "raw -> NRRD, 1024^3 uint8" $U8 "$cp_u8" "$CONVERT" u8.raw u8.nrrd --dims 1024,1024,1024 --type uint8
rm -f u8.nrrd
run "raw -> .nhdr in place" $U8 "$cp_u8" "$CONVERT" u8.raw u8.nhdr --dims 1024,1024,1024 --type uint8
run "raw -> NRRD --detached --window" $U8 "$cp_u8" "$CONVERT" u8.raw w.nrrd --detached \
    --dims 1024,1024,1024 --type uint8 --window 10,240
rm -f w.nrrd w.raw
if [ "$WHOLE" = 1 ]; then
    run "raw -> NRRD, whole volume" $U8 "$cp_u8" env IVR_CONVERT_SLAB_PLANES=0 "$CONVERT" u8.raw \
        u8.nrrd --dims 1024,1024,1024 --type uint8
    rm -f u8.nrrd
fi
rm -f u8.raw u8.nhdr
cp_f32=$(cp_time f32.raw)
printf '%-34s %8.2f %9.0f %8s %10s\n' "cp 512^3 float (512 MiB)" "$cp_f32" \
    "$(awk -v s="$cp_f32" 'BEGIN { print 512 / (s > 0 ? s : 0.01) }')" "1.00x" "-"
run "float -> uint8 --window auto" $F32 "$cp_f32" "$CONVERT" f32.raw f.nrrd --dims 512,512,512 \
    --type float --window auto
sed -n 's/.*window /window /p' run.out
if [ "$WHOLE" = 1 ]; then
    rm -f f.nrrd
    run "float --window auto, whole volume" $F32 "$cp_f32" env IVR_CONVERT_SLAB_PLANES=0 \
        "$CONVERT" f32.raw f.nrrd --dims 512,512,512 --type float --window auto
fi
echo "slab: 32 MiB of float voxels (8 planes of 1024^2, 32 of 512^2); goal: peak <= 256 MiB + one slab, >= 0.5x cp"
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
