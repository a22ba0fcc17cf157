#!/bin/sh
# `make bench-memory`: memory per rank against the memory model (README:
# Memory per rank; docs/design.md: Memory). A benchmark, never a test: the
# figures depend on the machine, its libraries and its load.
#
# Part 1: N = 8 ranks on one node, the skull at 512^3 (uint8; set
# BENCH_MEMORY_TYPES="uint8 uint16 float" for the others), 256^2, i = 0..3:
# the peak resident memory per rank (largest rank) above a 16^3 run of the
# same type, in units of S/N (median of BENCH_MEMORY_RUNS, default 3), next
# to the model's peak and the private peak (peak RSS less the file-backed
# pages: the libraries' code, shared by the ranks of a node).
#
# Part 2 (make bench-memory-1024, or BENCH_MEMORY_LARGE=1): a 1024^3 uint8
# skull (1 GiB; ivr-convert holds it as float while generating it, 4 GiB,
# and takes minutes) in BENCH_MEMORY_TMP (default /tmp), rendered on 8
# ranks with --mem-limit 200M at i = 0..3 (load and total seconds); the
# volume is deleted afterwards unless BENCH_MEMORY_KEEP=1.
set -eu
OUT=${BENCH_OUT:-build/bench-memory}
RUNS=${BENCH_MEMORY_RUNS:-3}
TYPES=${BENCH_MEMORY_TYPES:-uint8}
# --filter for the runs (ivr's default, opacity, when empty)
FILTER=${BENCH_MEMORY_FILTER:+--filter $BENCH_MEMORY_FILTER}
LARGE=${BENCH_MEMORY_LARGE:-0}
BIG_DIR=${BENCH_MEMORY_TMP:-/tmp}
mkdir -p "$OUT"
if [ "$(id -u)" -eq 0 ]; then
    export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
fi
# --bind-to none: 8 ranks share the node's cores.
MPI="mpirun --oversubscribe --bind-to none --mca btl self,vader -np 8"
json() { python3 -c "import json,sys; s=json.load(open(sys.argv[1])); print($2)" "$1"; }
median() { sort -n | awk '{ v[NR] = $1 } END { print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'; }
MiB=1048576

echo "ivr memory benchmark on $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg)"
sh tools/cpu-isa.sh ./ivr
echo "Open MPI $(ompi_info --version 2>/dev/null | sed -n 's/^Open MPI v//p'), \
io_ompio_bytes_per_agg ${OMPI_MCA_io_ompio_bytes_per_agg:-1048576 (ivr's)}"

if [ "$LARGE" != 1 ]; then
    echo "N = 8, 512^3, 256^2, filter ${BENCH_MEMORY_FILTER:-opacity (default)}: peak RSS of the largest rank above a 16^3 run, in S/N (median of $RUNS)"
    printf '%-7s %2s %10s %10s %8s %12s %12s %14s\n' type i "RSS MB" "16^3 MB" "x S/N" "model MiB" \
        "staging MiB" "private MiB"
    for type in $TYPES; do
        bytes=1
        [ "$type" = uint16 ] && bytes=2
        [ "$type" = float ] && bytes=4
        sn=$((512 * 512 * 512 * bytes / 8))
        vol="$OUT/skull-512-$type.nrrd" tiny="$OUT/skull-16-$type.nrrd"
        [ -f "$vol" ] || ./ivr-convert --generate skull:512 --type "$type" "$vol" > /dev/null
        [ -f "$tiny" ] || ./ivr-convert --generate skull:16 --type "$type" "$tiny" > /dev/null
        # one run of each first, on one rank: the kernel build for the type
        # fills the PoCL cache (8 ranks building at once on a cold cache once
        # failed with CL_BUILD_PROGRAM_FAILURE on a loaded machine)
        ./ivr "$tiny" --size 64x64 -o "$OUT/warm.png" > /dev/null
        for i in 0 1 2 3; do
            : > "$OUT/runs.txt"
            for r in $(seq "$RUNS"); do
                $MPI ./ivr "$tiny" -i "$i" $FILTER --size 256x256 -o "$OUT/t.png" --stats "$OUT/t.json" > /dev/null
                $MPI ./ivr "$vol" -i "$i" $FILTER --size 256x256 -o "$OUT/v.png" --stats "$OUT/v.json" > /dev/null
                v=$(json "$OUT/v.json" "s['peak_rss_bytes_per_rank']['max']")
                t=$(json "$OUT/t.json" "s['peak_rss_bytes_per_rank']['max']")
                m=$(json "$OUT/v.json" "s['memory_model_bytes_per_rank']['peak']['max']")
                p=$(json "$OUT/v.json" "s['peak_rss_bytes_per_rank']['max'] - s['file_backed_rss_bytes_per_rank']['max']")
                g=$(json "$OUT/v.json" "s['load_staging_bytes_per_rank']['max']")
                echo "$v $t $m $p $g" >> "$OUT/runs.txt"
            done
            ratio=$(awk -v sn="$sn" '{ print ($1 - $2) / sn }' "$OUT/runs.txt" | median)
            printf '%-7s %2d %10.1f %10.1f %8.2f %12.1f %12.1f %14.1f\n' "$type" "$i" \
                "$(cut -d' ' -f1 "$OUT/runs.txt" | median | awk '{ print $1 / 1e6 }')" \
                "$(cut -d' ' -f2 "$OUT/runs.txt" | median | awk '{ print $1 / 1e6 }')" "$ratio" \
                "$(cut -d' ' -f3 "$OUT/runs.txt" | median | awk -v m=$MiB '{ print $1 / m }')" \
                "$(cut -d' ' -f5 "$OUT/runs.txt" | median | awk -v m=$MiB '{ print $1 / m }')" \
                "$(cut -d' ' -f4 "$OUT/runs.txt" | median | awk -v m=$MiB '{ print $1 / m }')"
        done
    done
else
    big="$BIG_DIR/ivr-bench-skull-1024.nrrd"
    if [ ! -f "$big" ]; then
        echo "generating $big (1 GiB)"
        ./ivr-convert --generate skull:1024 "$big" > /dev/null
    fi
    echo "N = 8, 1024^3 uint8 (S/N = 128 MiB), 256^2, filter ${BENCH_MEMORY_FILTER:-opacity (default)}, --mem-limit 200M (209715200 bytes)"
    printf '%2s %8s %8s %12s %12s %14s %14s\n' i "load s" "total s" "model MiB" "RSS MiB" \
        "file MiB" "private MiB"
    for i in 0 1 2 3; do
        if $MPI ./ivr "$big" -i "$i" $FILTER --size 256x256 --mem-limit 200M -o "$OUT/big.png" \
            --stats "$OUT/big.json" > "$OUT/big.log" 2>&1; then
            printf '%2d %8.2f %8.2f %12.1f %12.1f %14.1f %14.1f\n' "$i" \
                "$(json "$OUT/big.json" "s['stages']['load']['max']")" \
                "$(json "$OUT/big.json" "s['stages']['total']['max']")" \
                "$(json "$OUT/big.json" "s['memory_model_bytes_per_rank']['peak']['max'] / $MiB")" \
                "$(json "$OUT/big.json" "s['peak_rss_bytes_per_rank']['max'] / $MiB")" \
                "$(json "$OUT/big.json" "s['file_backed_rss_bytes_per_rank']['max'] / $MiB")" \
                "$(json "$OUT/big.json" "(s['peak_rss_bytes_per_rank']['max'] - s['file_backed_rss_bytes_per_rank']['max']) / $MiB")"
        else
            echo "i = $i: $(grep -m1 '^ivr:' "$OUT/big.log" || tail -n 3 "$OUT/big.log")"
        fi
    done
    $MPI ./ivr "$big" --size 256x256 --mem-limit 150M -o "$OUT/big.png" > "$OUT/refused.log" 2>&1 || true
    echo "at --mem-limit 150M: $(grep -m1 '^ivr:' "$OUT/refused.log" || echo 'not refused')"
    [ "${BENCH_MEMORY_KEEP:-0}" = 1 ] || rm -f "$big"
fi
echo "load average at the end $(cut -d' ' -f1-3 /proc/loadavg)"
