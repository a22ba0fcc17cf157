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
cold=$(mktemp -d)
POCL_CACHE_DIR="$cold" $MPI ./ivr "$VOL" --size 64x64 --stats "$OUT/cold.json" -o "$OUT/cold.png" > /dev/null
POCL_CACHE_DIR="$cold" $MPI ./ivr "$VOL" --size 64x64 --stats "$OUT/warm.json" -o "$OUT/warm.png" > /dev/null
rm -rf "$cold"
stage() { sed -n "/\"$2\"/,/}/s/.*\"max\":[^0-9]*\([0-9.e-]*\).*/\1/p" "$1" | head -n 1; }
printf 'kernel build + upload: cold %.3f s, warm %.3f s\n' "$(stage "$OUT/cold.json" upload)" \
    "$(stage "$OUT/warm.json" upload)"
printf '%-28s %12s %12s %14s\n' "256^3 uint8, 1024x1024" "ms/frame" "render ms" "M samples/s"
# Shaded with either gradient mode (--gradients), and the slice renderer
# (--renderer slices, unlit) on the same volume and view.
for shade in --no-shade --shade "--shade --gradients packed" "--renderer slices"; do
    $MPI ./ivr "$VOL" --size 1024x1024 --tf "$OUT/faint.tf" --ert 1 --frames 6 --orbit 0 \
        $shade -o "$OUT/frame.png" > "$OUT/log$shade.txt"
    f=$(frames "$OUT/log$shade.txt" | awk '{ print $2 * 1000 }' | median)
    r=$(frames "$OUT/log$shade.txt" | awk '{ print $3 * 1000 }' | median)
    rate=$(frames "$OUT/log$shade.txt" | awk '{ print $4 / $3 / 1e6 }' | median)
    samples=$(frames "$OUT/log$shade.txt" | awk 'NR == 1 { print $4 }')
    printf '%-28s %12.1f %12.1f %14.1f   (%s samples a frame)\n' "${shade#--}" "$f" "$r" "$rate" \
        "$samples"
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
printf '%-28s %10s %10s %14s %16s\n' "skull, one rank, 64x64" "load s" "upload s" "first frame s" \
    "bytes read"
for n in 256 512; do
    vol="$OUT/skull-$n.nrrd"
    [ -f "$vol" ] || ./ivr-convert --generate "skull:$n" "$vol" > /dev/null
    $MPI ./ivr "$vol" --size 64x64 --stats "$OUT/first-$n.json" -o "$OUT/first.png" > /dev/null
    f="$OUT/first-$n.json"
    printf '%-28s %10.3f %10.3f %14.3f %16s\n' "$n^3 uint8" "$(jget "$f" load max)" \
        "$(jget "$f" upload max)" "$(jget "$f" total max)" "$(jget "$f" bytes_read_per_rank max)"
done
# The load stage at every i on 8 ranks: every member of a group reads its
# share of the group's box once (host/load/load.h), so bytes read per rank stay
# about S/8 whatever i is.
MPI8="mpirun --oversubscribe --bind-to none --mca btl self,vader -np 8"
RUNS=${BENCH_LOAD_RUNS:-3}
printf '%-28s %10s %22s   %s\n' "skull 512^3, N=8, 64x64" "load s" "bytes read per rank" \
    "(load s of each run)"
for i in 0 1 2 3; do
    runs=""
    for r in $(seq "$RUNS"); do
        f="$OUT/load8-$i-$r.json"
        $MPI8 ./ivr "$OUT/skull-512.nrrd" -i "$i" --size 64x64 --stats "$f" -o "$OUT/load8.png" \
            > /dev/null
        runs="$runs $(jget "$f" load max)"
    done
    f="$OUT/load8-$i-1.json"
    printf '%-28s %10.3f %22s   (%s )\n' "i=$i" "$(echo "$runs" | tr ' ' '\n' | sed '/^$/d' | median)" \
        "$(jget "$f" bytes_read_per_rank min)..$(jget "$f" bytes_read_per_rank max)" "$runs"
done
