#!/bin/sh
# make bench-vtk: ivr's frame time against VTK's CPU ray caster
# (vtkFixedPointVolumeRayCastMapper) on the same frame: the Colin27 MRI
# (datasets/mri-brain.nrrd) with the flags of datasets/mri-brain.args, at
# 1024x1024, shaded, on this machine's cores.
#
#   ivr  one rank, `mpirun -np 1 --bind-to none` so that its PoCL threads get
#        every core (Open MPI binds a lone rank to one core by default),
#        --frames 6: the median of frames 2..6 of its progress lines
#        (a frame includes compositing, conversion and the PNG write), and the
#        render stage and CPU seconds of --stats divided by 6; a 1-frame run
#        made first warms PoCL's kernel cache (a rebuilt kernel compiles on
#        the first frame) and the file cache, so that all 6 frames are warm
#   VTK  tools/bench-vtk.py under xvfb-run (Debian's VTK needs an X display
#        for its OpenGL context, even though the mapper casts rays on the
#        CPU): one warm-up render, then BENCH_VTK_RUNS timed renders, median
#
# Both images go to BENCH_VTK_OUT (ivr.png, vtk.png) with ivr-compare's
# PSNR/SSIM between them; the table is also written to summary.txt there.
# Installs python3-vtk9, python3-numpy, xvfb and xauth if they are missing
# (sudo when not root), and the datasets if the MRI is missing.
#
# Environment: BENCH_VTK_OUT (build/bench-vtk), BENCH_VTK_SIZE (1024x1024),
# BENCH_VTK_RUNS (5), BENCH_VTK_FRAMES (6), BENCH_VTK_DATASET (mri-brain),
# BENCH_VTK_PYTHON (/usr/bin/python3, Debian's, which has the vtk module),
# BENCH_VTK_SHADE (1; 0 renders both unshaded: ivr --no-shade, VTK ShadeOff),
# BENCH_VTK_IVR_FLAGS (more ivr flags, e.g. "--gradients packed").
set -eu
cd "$(dirname "$0")/.."

OUT=${BENCH_VTK_OUT:-build/bench-vtk}
SIZE=${BENCH_VTK_SIZE:-1024x1024}
RUNS=${BENCH_VTK_RUNS:-5}
FRAMES=${BENCH_VTK_FRAMES:-6}
NAME=${BENCH_VTK_DATASET:-mri-brain}
PY=${BENCH_VTK_PYTHON:-/usr/bin/python3}
SHADE=--shade
[ "${BENCH_VTK_SHADE:-1}" = 0 ] && SHADE=--no-shade
VOLUME=datasets/$NAME.nrrd
ARGS=datasets/$NAME.args

die() { echo "bench-vtk: $*" >&2; exit 1; }

for tool in ./ivr ./ivr-compare; do
    [ -x "$tool" ] || die "$tool is missing (make ivr ivr-compare)"
done
[ "$FRAMES" -ge 2 ] || die "BENCH_VTK_FRAMES must be at least 2 (frame 1 is the warm-up)"

# ---- what the VTK side needs ----
missing=""
for p in python3-vtk9 python3-numpy xvfb xauth; do
    dpkg -s "$p" >/dev/null 2>&1 || missing="$missing $p"
done
if [ -n "$missing" ]; then
    SUDO=""
    [ "$(id -u)" -eq 0 ] || SUDO=sudo
    echo "bench-vtk: installing$missing"
    $SUDO apt-get update -q
    $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $missing
fi
"$PY" -c 'import vtkmodules.vtkRenderingVolume, numpy' 2>/dev/null ||
    die "$PY cannot import vtk and numpy (set BENCH_VTK_PYTHON to Debian's /usr/bin/python3)"

if [ ! -f "$VOLUME" ]; then
    [ "$NAME" = mri-brain ] || die "$VOLUME is missing"
    [ -x ./ivr-convert ] || die "$VOLUME is missing and so is ./ivr-convert (make datasets)"
    sh tools/install-datasets.sh
fi
[ -f "$ARGS" ] || die "$ARGS is missing"

mkdir -p "$OUT"
rm -f "$OUT"/ivr.png "$OUT"/ivr_[0-9][0-9][0-9][0-9].png "$OUT"/vtk.png "$OUT"/ivr.json \
    "$OUT"/vtk.json "$OUT"/ivr-warm.log "$OUT"/ivr.log "$OUT"/vtk.log "$OUT"/compare.txt "$OUT"/summary.txt

if [ "$(id -u)" -eq 0 ]; then
    export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
fi
load_start=$(cut -d' ' -f1-3 /proc/loadavg)
echo "bench-vtk: $VOLUME at $SIZE $SHADE, $(nproc) cores, load average $load_start"
machine=$(sh tools/cpu-isa.sh ./ivr)
echo "bench-vtk: $machine"

# ---- ivr ----
# A one-frame run first warms PoCL's kernel cache and the file cache.
ivr_run() { # FRAMES OUTPUT STATS LOG
    mpirun -np 1 --bind-to none --mca btl self,vader ./ivr "$VOLUME" --args "$ARGS" $SHADE \
        ${BENCH_VTK_IVR_FLAGS:-} --size "$SIZE" --frames "$1" -o "$2" --stats "$3" > "$4" 2>&1 ||
        { cat "$4" >&2; die "ivr failed"; }
}
echo "bench-vtk: ivr, 1 rank, 1 frame, then $FRAMES frames"
ivr_run 1 "$OUT/ivr-warm.png" "$OUT/ivr-warm.json" "$OUT/ivr-warm.log"
rm -f "$OUT/ivr-warm.png" "$OUT/ivr-warm.json"
ivr_run "$FRAMES" "$OUT/ivr.png" "$OUT/ivr.json" "$OUT/ivr.log"
cat "$OUT/ivr.log"
last=$(printf '%s/ivr_%04d.png' "$OUT" $((FRAMES - 1)))
[ -f "$last" ] || die "ivr wrote no $last"
mv "$last" "$OUT/ivr.png"
rm -f "$OUT"/ivr_[0-9][0-9][0-9][0-9].png

# ---- VTK ----
echo "bench-vtk: VTK, 1 warm-up + $RUNS renders"
xvfb-run -a -s "-screen 0 1280x1024x24" "$PY" tools/bench-vtk.py "$VOLUME" --args "$ARGS" \
    --size "$SIZE" --runs "$RUNS" --out "$OUT" $SHADE > "$OUT/vtk.log" 2>&1 ||
    { cat "$OUT/vtk.log" >&2; die "VTK failed"; }
grep -v 'ERR\|WARN' "$OUT/vtk.log" || true
[ -f "$OUT/vtk.png" ] || die "VTK wrote no $OUT/vtk.png"
load_end=$(cut -d' ' -f1-3 /proc/loadavg)

# ---- images ----
./ivr-compare "$OUT/ivr.png" "$OUT/vtk.png" > "$OUT/compare.txt" 2>&1 ||
    { cat "$OUT/compare.txt" >&2; die "ivr-compare failed"; }

# ---- table ----
"$PY" - "$OUT" "$SIZE" "$FRAMES" "$load_start" "$load_end" "$SHADE" "$machine" <<'EOF' | tee "$OUT/summary.txt"
import json, re, statistics, sys
out, size, frames, load_start, load_end, shade, machine = sys.argv[1:]
frames = int(frames)
times = {}
for line in open(f"{out}/ivr.log"):
    m = re.match(r"frame (\d+)/(\d+): ([0-9.]+) s", line)
    if m:
        times[int(m.group(1))] = float(m.group(3))
steady = [times[k] for k in range(2, frames + 1) if k in times]
if len(steady) != frames - 1:
    sys.exit(f"bench-vtk: ivr printed {len(times)} of {frames} frame lines")
ivr = statistics.median(steady)
stats = json.load(open(f"{out}/ivr.json"))
# per frame over the whole (warm) run; the CPU seconds include load and upload
render = stats["stages"]["render"]["mean"] / stats["frames"]
ivr_cpu = stats["cpu_seconds"]["mean"] / stats["frames"]
vtk = json.load(open(f"{out}/vtk.json"))
v = vtk["median_seconds"]
vtk_cpu = vtk["median_cpu_seconds"]
compare = open(f"{out}/compare.txt").read().strip()
rows = [
    ("renderer", "s/frame", "ivr/VTK", "cpu s/frame"),
    (f"VTK {vtk['vtk_version']} FixedPointRayCast, {vtk['threads']} threads", f"{v:.3f}", "1.00",
     f"{vtk_cpu:.3f}"),
    (f"ivr, 1 rank: frame (median of 2..{frames})", f"{ivr:.3f}", f"{ivr / v:.2f}", f"{ivr_cpu:.3f}"),
    (f"ivr, 1 rank: render stage (--stats / {frames})", f"{render:.3f}", f"{render / v:.2f}", ""),
]
w = [max(len(r[i]) for r in rows) for i in range(4)]
print(f"bench-vtk: {stats['volume']['dims'][0]}x{stats['volume']['dims'][1]}x"
      f"{stats['volume']['dims'][2]} {stats['volume']['type']} at {size} {shade}, "
      f"gradients {stats.get('gradients', {}).get('ran', '?')}; load average {load_start} at start, {load_end} at end")
print(machine)
for r in rows:
    print(f"{r[0]:<{w[0]}}  {r[1]:>{w[1]}}  {r[2]:>{w[2]}}  {r[3]:>{w[3]}}")
print(f"VTK: warm-up {vtk['warmup_seconds']:.3f} s, renders "
      + " ".join(f"{s:.3f}" for s in vtk["seconds"])
      + f", GetLastRenderTimeInSeconds median {vtk['median_last_render_time_seconds']:.3f} s")
print(f"ivr: frames " + " ".join(f"{times[k]:.3f}" for k in sorted(times))
      + f"; cpu s/frame: VTK {vtk_cpu / v:.2f} cores busy, ivr {ivr_cpu / ivr:.2f}")
print(f"images {out}/ivr.png vs {out}/vtk.png: {compare}")
EOF
