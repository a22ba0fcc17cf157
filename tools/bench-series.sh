#!/bin/sh
# `make bench-series`: a time series of BENCH_SERIES_STEPS (default 6)
# shock-series steps of BENCH_SERIES_SIDE^3 uint8 (default 256) at
# BENCH_SERIES_IMAGE (default 512x512), on each of BENCH_SERIES_RANKS
# (default "2 4") ranks: steps per second with the reader thread (--prefetch
# on) against the sum of the separate load and frame times of the same steps
# (--prefetch off, which loads each step in the main thread after the
# previous step's frame), BENCH_SERIES_RUNS runs of each (default 3),
# alternated so that a change in the machine's load hits both alike. Steps
# after the first count (the first step's load and kernel build are not
# overlapped by design). Per step, from --stats (series.per_step, the
# slowest rank): L = load, F = wall - load of the off run (upload, render,
# composite, gather, write), W = wall of the on run; the load hidden is
# (L + F - W) / L, and the statistics' own load_hidden_percent (the part of
# the load the main thread did not wait for) beside it. Medians over the
# steps of a run, then over the pairs of runs (each pair's figure printed
# too). A benchmark, never a test: figures depend on the machine and its
# load. On a CPU device the reader and the renderer share the cores: with
# every core rendering, a load that is computation (page-cache copies,
# filtering) cannot be hidden, only one that waits (on a file system, on
# peers); POCL_MAX_PTHREAD_COUNT=1 BENCH_SERIES_RANKS=1 leaves a core free
# for the reader, to show the overlap itself.
set -eu
OUT=${BENCH_OUT:-build/bench-series}
STEPS=${BENCH_SERIES_STEPS:-6}
SIDE=${BENCH_SERIES_SIDE:-256}
IMAGE=${BENCH_SERIES_IMAGE:-512x512}
RANKS=${BENCH_SERIES_RANKS:-2 4}
RUNS=${BENCH_SERIES_RUNS:-3}
mkdir -p "$OUT"
if [ "$(id -u)" -eq 0 ]; then
    export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
fi
MPI="mpirun --oversubscribe --bind-to none --mca btl self,vader"
last=$(printf '%s/shock_%04d.nrrd' "$OUT/s$SIDE" $((STEPS - 1)))
if [ ! -f "$last" ]; then
    mkdir -p "$OUT/s$SIDE"
    ./ivr-convert --generate "shock-series:$SIDE:$STEPS" "$OUT/s$SIDE/shock_%04d.nrrd" > /dev/null
fi
echo "ivr time-series benchmark: $STEPS steps of ${SIDE}^3 uint8 at $IMAGE, $(nproc) cores"
sh tools/cpu-isa.sh ./ivr
echo "load average at start: $(cut -d' ' -f1-3 /proc/loadavg)"
run() { # N MODE RUN
    $MPI -np "$1" ./ivr "$OUT/s$SIDE/shock_%04d.nrrd" --steps 0:$((STEPS - 1)) --size "$IMAGE" \
        --tf hot --prefetch "$2" -o "$OUT/frame.png" --stats "$OUT/n$1-$2-$3.json" > "$OUT/n$1-$2-$3.log"
}
printf '%-6s %8s %8s %8s %8s | %10s %10s | %8s %8s\n' ranks "load s" "frame s" "sum s" "step s" \
    "seq st/s" "overlap" "hidden" "stats"
for n in $RANKS; do
    for r in $(seq 1 "$RUNS"); do
        run "$n" off "$r"
        run "$n" on "$r"
    done
    python3 - "$OUT" "$n" "$RUNS" <<'PY'
import json, statistics, sys
out, n, runs = sys.argv[1], sys.argv[2], int(sys.argv[3])
med = statistics.median
def series(mode, r):
    return json.load(open("%s/n%s-%s-%d.json" % (out, n, mode, r)))["series"]
rows = []  # per pair of runs (off, then on): medians over the steps after the first
for r in range(1, runs + 1):
    off, on = series("off", r)["per_step"][1:], series("on", r)["per_step"][1:]
    L = med([p["load"]["max"] for p in off])
    F = med([p["wall"]["max"] - p["load"]["max"] for p in off])
    W = med([p["wall"]["max"] for p in on])
    rows.append((L, F, W, 100 * (L + F - W) / L, series("on", r)["load_hidden_percent"]))
L, F, W, H, S = (med([row[k] for row in rows]) for k in range(5))
hs = [row[3] for row in rows]
print("%-6s %8.3f %8.3f %8.3f %8.3f | %10.3f %10.3f | %7.0f%% %7.0f%%   (hidden per pair: %s)" % (
    n, L, F, L + F, W, 1 / (L + F), 1 / W, H, S, " ".join("%.0f%%" % h for h in hs)))
PY
done
echo "(load s, frame s: one step loaded, then drawn, in the main thread (--prefetch off); sum s:"
echo " their sum; step s: a step with the reader thread; seq st/s and overlap: steps per second"
echo " without and with it; hidden: (sum - step) / load; stats: load_hidden_percent of --stats)"
echo "load average at end: $(cut -d' ' -f1-3 /proc/loadavg)"
