#!/bin/sh
# `make bench`: single-rank speed. A 256^3 uint8 Marschner-Lobb volume at
# 1024x1024, orthographic, step 0.5, early termination off and a faint
# transfer function so that nearly every sample is taken: median ms per frame
# and samples per second over frames 2..6 (frame 1 is the warm-up), shaded
# (sampled and packed gradients) and unshaded, and for the slice renderer; the kernel build cold (empty PoCL cache) and warm; and a
# frame of the Colin27 MRI with its preset, when `make datasets` has made it.
# Then the load: load, upload and time to first frame on one rank for the
# skull at 256^3 and 512^3, and on 8 ranks (512^3) the load at i = 0..3,
# the median of BENCH_LOAD_RUNS runs (default 3) with bytes read per rank.
# First the roofline (build/opt/ivr-roofline, docs/benchmarks.md: Roofline):
# the best a sample can cost on this OpenCL device, on all its threads and
# on one, a plain packet loop on one core, and one core's read and copy
# bandwidth; each ray-casting figure is then also printed as a fraction of
# the best sample, ivr on one PoCL thread (512x512) against the packet
# loop, and each load's bytes per second against read and copy.
# A benchmark, never a test: figures depend on the machine and its load.
set -eu
OUT=${BENCH_OUT:-build/bench}
mkdir -p "$OUT"
if [ "$(id -u)" -eq 0 ]; then
    export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
fi
# --bind-to none: Open MPI would bind a lone rank to one core.
MPI="mpirun --bind-to none --mca btl self,vader -np 1"
VOL="$OUT/marschner-lobb-256.nrrd"
[ -f "$VOL" ] || ./ivr-convert --generate marschner-lobb:256 "$VOL" > /dev/null
printf '0 1 1 1 0.004\n255 1 0.9 0.8 0.02\n' > "$OUT/faint.tf"

median() { sort -n | awk '{ v[NR] = $1 } END { print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'; }

# frames 2..6 of a progress log: "frame k/F: S s, ... (render R s, N samples)"
frames() { sed -n 's/^frame \([0-9]*\)\/[0-9]*: \([0-9.]*\) s.*render \([0-9.]*\) s, \([0-9]*\) samples.*/\1 \2 \3 \4/p' "$1" | awk '$1 > 1'; }

echo "ivr single-rank benchmark on $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg)"
sh tools/cpu-isa.sh ./ivr
ROOF=${BENCH_ROOFLINE:-build/opt/ivr-roofline}
echo "roofline: every PoCL thread, then one (ivr-roofline; docs/benchmarks.md: Roofline)"
"$ROOF" | tee "$OUT/roofline.txt"
POCL_MAX_PTHREAD_COUNT=1 "$ROOF" --only gather,composite | grep -v 'load average\|cpu:' |
    sed 's/^roofline /roofline one thread: /' | tee "$OUT/roofline-1.txt"
# FIGURE of a roofline file: its number; ratio A B: A / B to 3 digits.
roof() { sed -n "s/^roofline\( one thread:\)* $2: \([0-9.]*\) .*/\2/p" "$1" | head -n 1; }
ratio() { awk -v a="$1" -v b="$2" 'BEGIN { if (a == "" || b == "" || b == 0) print "-"; else printf "%.3g", a / b }'; }
best=$(roof "$OUT/roofline.txt" composite)
best1=$(roof "$OUT/roofline-1.txt" composite)
packet=$(roof "$OUT/roofline.txt" packet)
packet_float=$(roof "$OUT/roofline.txt" packet-float)
read_bw=$(roof "$OUT/roofline.txt" read)
copy_bw=$(roof "$OUT/roofline.txt" copy)
cold=$(mktemp -d)
POCL_CACHE_DIR="$cold" $MPI ./ivr "$VOL" --size 64x64 --stats "$OUT/cold.json" -o "$OUT/cold.png" > /dev/null
POCL_CACHE_DIR="$cold" $MPI ./ivr "$VOL" --size 64x64 --stats "$OUT/warm.json" -o "$OUT/warm.png" > /dev/null
rm -rf "$cold"
stage() { sed -n "/\"$2\"/,/}/s/.*\"max\":[^0-9]*\([0-9.e-]*\).*/\1/p" "$1" | head -n 1; }
printf 'kernel build + upload: cold %.3f s, warm %.3f s\n' "$(stage "$OUT/cold.json" upload)" \
    "$(stage "$OUT/warm.json" upload)"
printf '%-28s %12s %12s %14s %12s\n' "256^3 uint8, 1024x1024" "ms/frame" "render ms" "M samples/s" \
    "of best"
# Shaded with either gradient mode (--gradients), and the slice renderer
# (--renderer slices, unlit) on the same volume and view.
for shade in --no-shade --shade "--shade --gradients packed" "--renderer slices"; do
    $MPI ./ivr "$VOL" --size 1024x1024 --tf "$OUT/faint.tf" --ert 1 --frames 6 --orbit 0 \
        $shade -o "$OUT/frame.png" > "$OUT/log$shade.txt"
    f=$(frames "$OUT/log$shade.txt" | awk '{ print $2 * 1000 }' | median)
    r=$(frames "$OUT/log$shade.txt" | awk '{ print $3 * 1000 }' | median)
    rate=$(frames "$OUT/log$shade.txt" | awk '{ print $4 / $3 / 1e6 }' | median)
    samples=$(frames "$OUT/log$shade.txt" | awk 'NR == 1 { print $4 }')
    printf '%-28s %12.1f %12.1f %14.1f %12s   (%s samples a frame)\n' "${shade#--}" "$f" "$r" \
        "$rate" "$(ratio "$rate" "$best")" "$samples"
done
# The same on one PoCL thread (one core), smaller so that it stays short:
# against the best sample on one thread and, unlit, the plain packet loops
# (RGBA8 nearest entry; ivr's own float table).
printf '%-28s %14s %12s %14s %14s\n' "one thread, 512x512" "M samples/s" "of best" "of packet loop" \
    "of float loop"
# A run that fails is reported and the benchmark goes on (the slice
# renderer on one PoCL thread has been seen to crash now and then).
for shade in --no-shade --shade "--shade --gradients packed" "--renderer slices"; do
    rc=0
    POCL_MAX_PTHREAD_COUNT=1 $MPI ./ivr "$VOL" --size 512x512 --tf "$OUT/faint.tf" --ert 1 \
        --frames 4 --orbit 0 $shade -o "$OUT/frame.png" > "$OUT/log1$shade.txt" 2>&1 || rc=$?
    if [ "$rc" -ne 0 ]; then
        printf '%-28s %14s   (ivr failed with exit %s: %s)\n' "${shade#--}" - "$rc" \
            "$OUT/log1$shade.txt"
        continue
    fi
    rate=$(frames "$OUT/log1$shade.txt" | awk '{ print $4 / $3 / 1e6 }' | median)
    case "$shade" in
    *--shade*) vs=- vsf=- ;;
    *) vs=$(ratio "$rate" "$packet") vsf=$(ratio "$rate" "$packet_float") ;;
    esac
    printf '%-28s %14.1f %12s %14s %14s\n' "${shade#--}" "$rate" "$(ratio "$rate" "$best1")" "$vs" \
        "$vsf"
done
if [ -f datasets/mri-brain.nrrd ]; then
        $MPI ./ivr datasets/mri-brain.nrrd --args datasets/mri-brain.args --size 1024x1024 \
        --frames 6 --orbit 0 -o "$OUT/mri.png" > "$OUT/log-mri.txt"
    f=$(frames "$OUT/log-mri.txt" | awk '{ print $2 * 1000 }' | median)
    r=$(frames "$OUT/log-mri.txt" | awk '{ print $3 * 1000 }' | median)
    printf '%-28s %12.1f %12.1f   (its preset: skipping and early termination on)\n' \
        "Colin27 MRI 181x217x181" "$f" "$r"
else
    echo "Colin27 MRI: run 'make datasets' first"
fi

# KEY's SUB number in a --stats file: the first SUB after the line naming KEY.
jget() { sed -n "/\"$2\"/,/}/s/.*\"$3\":[^0-9]*\([0-9.e+-]*\).*/\1/p" "$1" | head -n 1; }
printf '%-28s %10s %10s %14s %16s %9s %8s %8s\n' "skull, one rank, 64x64" "load s" "upload s" \
    "first frame s" "bytes read" "GB/s" "of read" "of copy"
for n in 256 512; do
    vol="$OUT/skull-$n.nrrd"
    [ -f "$vol" ] || ./ivr-convert --generate "skull:$n" "$vol" > /dev/null
    $MPI ./ivr "$vol" --size 64x64 --stats "$OUT/first-$n.json" -o "$OUT/first.png" > /dev/null
    f="$OUT/first-$n.json"
    bytes=$(jget "$f" bytes_read_per_rank max)
    gbs=$(ratio "$bytes" "$(jget "$f" load max | awk '{ print $1 * 1e9 }')")
    printf '%-28s %10.3f %10.3f %14.3f %16s %9s %8s %8s\n' "$n^3 uint8" "$(jget "$f" load max)" \
        "$(jget "$f" upload max)" "$(jget "$f" total max)" "$bytes" "$gbs" \
        "$(ratio "$gbs" "$read_bw")" "$(ratio "$gbs" "$copy_bw")"
done
# The load stage at every i on 8 ranks: every member of a group reads its
# share of the group's box once (host/load/load.h), so bytes read per rank stay
# about S/8 whatever i is.
MPI8="mpirun --oversubscribe --bind-to none --mca btl self,vader -np 8"
RUNS=${BENCH_LOAD_RUNS:-3}
# GB/s: the bytes all ranks read over the slowest rank's load, against one
# core's read bandwidth.
printf '%-28s %10s %22s %8s %8s   %s\n' "skull 512^3, N=8, 64x64" "load s" "bytes read per rank" \
    "GB/s" "of read" "(load s of each run)"
for i in 0 1 2 3; do
    runs=""
    for r in $(seq "$RUNS"); do
        f="$OUT/load8-$i-$r.json"
        $MPI8 ./ivr "$OUT/skull-512.nrrd" -i "$i" --size 64x64 --stats "$f" -o "$OUT/load8.png" \
            > /dev/null
        runs="$runs $(jget "$f" load max)"
    done
    f="$OUT/load8-$i-1.json"
    load=$(echo "$runs" | tr ' ' '\n' | sed '/^$/d' | median)
    gbs=$(ratio "$(jget "$f" bytes_read_per_rank total)" "$(echo "$load" | awk '{ print $1 * 1e9 }')")
    printf '%-28s %10.3f %22s %8s %8s   (%s )\n' "i=$i" "$load" \
        "$(jget "$f" bytes_read_per_rank min)..$(jget "$f" bytes_read_per_rank max)" "$gbs" \
        "$(ratio "$gbs" "$read_bw")" "$runs"
done
