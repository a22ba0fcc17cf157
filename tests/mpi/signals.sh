#!/bin/sh
# Stopping a run on a signal (host/base/stop.h): SIGTERM, SIGINT, SIGUSR1 or
# SIGXCPU sent to every rank (what Slurm's scancel and time limits do) at
# random moments (a random frame and millisecond) of a 3-rank orbit end it
# with a non-zero status (128 + the signal) and one message naming the
# last complete frame; no NAME.tmp.PID is left, the frames written are
# exactly 0 .. K-1 and byte-identical to an uninterrupted run's;
# --first-frame K, as the message says, continues the orbit, and is itself
# stopped, 20 times in all (5 under AddressSanitizer), until every frame
# equals the uninterrupted run's. The same for a time series stopped once,
# and for SIGTERM sent to mpirun, which passes it on to the ranks (SIGCONT,
# SIGTERM a second later, SIGKILL a second after that: --mca
# odls_base_sigkill_timeout) and shows no more output. --first-frame past
# the last frame, with a movie or with --serve is refused. The moments are
# random (printed); the checks hold wherever one lands.
set -eu
NAME=signals
. tests/lib/mpi.sh
CONVERT="$B/ivr-convert"
python3 tests/mpi/make_volume.py "$T/vol.nrrd" 40 36 30
"$CONVERT" --generate shock-series:30x26x24:3 "$T/s_%d.nrrd" > /dev/null
FRAMES=150
ARGS="--size 160x128 --frames $FRAMES --orbit 360"
STOPS=20 # stops of the orbit; 5 under AddressSanitizer, whose launches are slow
case "$B" in *asan*) STOPS=5 ;; esac
SERIES="$T/s_%d.nrrd --steps 0:2 --size 160x128 --frames 60 --orbit 90"
random_in() { # LO HI: a random number in [LO, HI]
    r=$(od -An -N2 -tu2 /dev/urandom | tr -d ' ')
    echo $(($1 + r % ($2 - $1 + 1)))
}
# wait_for LOG PATTERN MS: until a line of LOG matches PATTERN (at most 60
# s), then MS milliseconds more: a random moment within the frame after it.
wait_for() {
    w=0
    while [ "$w" -lt 600 ] && ! grep -q "$2" "$1" 2> /dev/null; do
        sleep 0.1
        w=$((w + 1))
    done
    sleep "$(echo "$3" | awk '{print $1 / 1000}')"
}
# ---- uninterrupted references ----
mkdir -p "$T/ref" "$T/sref"
timeout 300 $MPI -np 3 "$IVR" "$T/vol.nrrd" $ARGS -o "$T/ref/f.png" > "$T/ref.log" 2>&1 ||
    { cat "$T/ref.log"; fail "the uninterrupted orbit"; }
timeout 300 $MPI -np 3 "$IVR" $SERIES -o "$T/sref/f.png" > "$T/sref.log" 2>&1 ||
    { cat "$T/sref.log"; fail "the uninterrupted series"; }

# stopped OUT LOG RC: checks a stopped run's folder and message; sets K,
# the first frame missing (FRAMES when the signal came after the last).
stopped() {
    out=$1 log=$2 rc=$3 frames=$4 ref=$5
    if [ "$rc" -eq 0 ]; then # the signal came after the last agreement
        K=$frames
        return 0
    fi
    n=$(grep -c '^ivr:' "$log" || true)
    [ "$n" -eq 1 ] || { cat "$log"; fail "$out: $n ivr messages, not one"; }
    grep -q '^ivr: stopped by SIG' "$log" || { cat "$log"; fail "$out: no stop message"; }
    case "$rc" in 143 | 130 | 138 | 152) ;; *) cat "$log"; fail "$out: exit status $rc" ;; esac
    if grep -q 'continue with --first-frame' "$log"; then
        K=$(sed -n 's/.*continue with --first-frame \([0-9]*\).*/\1/p' "$log")
    else
        K=$frames
        grep -q 'every frame is complete' "$log" || { cat "$log"; fail "$out: no frame named"; }
    fi
    left=$(find "$out" -name '*.tmp.*' | head -1)
    [ -z "$left" ] || fail "$out: a temporary file was left: $left"
    have=$(find "$out" -name 'f_*.png' | wc -l)
    [ "$have" -eq "$K" ] || fail "$out: $have frames written, the message says $K"
    if [ "$K" -gt 0 ]; then
        [ "$K" -lt 2 ] || grep -q "the last: $out/f_$(printf %04d $((K - 1))).png" "$log" ||
            { cat "$log"; fail "$out: the message does not name frame $((K - 1))"; }
    fi
    for f in "$out"/f_*.png; do
        [ -e "$f" ] || continue
        cmp -s "$f" "$ref/${f##*/}" || fail "$f: not the uninterrupted run's frame (partial?)"
    done
}
# resume OUT LOG K: --first-frame K completes the frames (none left: K is
# the number of frames), and every frame equals the uninterrupted run's.
resumed() {
    out=$1 log=$2 k=$3 ref=$4
    shift 4
    if [ "$k" -lt "$(ls "$ref" | wc -l)" ]; then
        timeout 300 $MPI -np 3 "$IVR" "$@" --first-frame "$k" -o "$out/f.png" > "$log" 2>&1 ||
            { cat "$log"; fail "$out: the run resumed at $k"; }
    fi
    for f in "$ref"/f_*.png; do
        cmp -s "$f" "$out/${f##*/}" || fail "$out: resumed at $k, ${f##*/} differs from one run"
    done
}
# ---- the orbit, stopped at random moments by a signal to every rank ----
# Each stop costs one launch: the run stopped is continued, with the
# --first-frame K its message names, by the next run, which is stopped in
# turn, a random 1 to 4 frames (and 0 to 20 ms) after its first frame (not
# sooner: PoCL takes SIGUSR1 and SIGXCPU while the device opens, and a
# signal then is lost). Within 20 frames of the end the chain is run to the
# end unstopped, its frames compared with the uninterrupted run's, and a
# new chain begins at frame 0 in a new folder. Two such chains run side
# by side, 10 stops each (a launch spends part of its time waiting).
# stops NAME COUNT: COUNT stops of chains NAME.1, NAME.2, ... then the last
# chain run to the end; the signals go round TERM INT USR1 XCPU.
stops() {
    name=$1 want=$2 chain=0 stops=0 signals=0 K=$FRAMES
    while [ "$stops" -lt "$want" ] && [ "$signals" -lt $((want + 10)) ]; do
        if [ "$K" -ge "$FRAMES" ]; then
            chain=$((chain + 1)) K=0 link=0
            out="$T/$name.$chain"
            mkdir -p "$out"
        fi
        sig=$(echo TERM INT USR1 XCPU | cut -d' ' -f$((signals % 4 + 1)))
        signals=$((signals + 1)) link=$((link + 1))
        log="$out.$link.log"
        first=$K
        $MPI -np 3 "$IVR" "$T/vol.nrrd" $ARGS --first-frame "$first" -o "$out/f.png" > "$log" 2>&1 &
        mpirun_pid=$!
        at=$((first + $(random_in 1 4))) ms=$(random_in 0 20)
        wait_for "$log" "^frame $at/" "$ms"
        ranks=$(pgrep -P "$mpirun_pid" || true)
        [ -z "$ranks" ] || kill -s "$sig" $ranks 2> /dev/null || true
        rc=0
        wait "$mpirun_pid" || rc=$?
        stopped "$out" "$log" "$rc" "$FRAMES" "$T/ref"
        [ "$rc" -eq 0 ] || stops=$((stops + 1))
        [ "$K" -ge "$first" ] || fail "$log: the stop names frame $K, before the run's first, $first"
        echo "$name.$chain, run $link (from frame $first): SIG$sig ${ms} ms after frame $at: status $rc, frames 0..$((K - 1)) complete"
        if [ "$K" -ge $((FRAMES - 20)) ]; then
            resumed "$out" "$out.end.log" "$K" "$T/ref" "$T/vol.nrrd" $ARGS
            K=$FRAMES
        fi
    done
    [ "$stops" -eq "$want" ] || fail "$name: $stops stops in $signals signals"
    [ "$K" -ge "$FRAMES" ] || resumed "$out" "$out.end.log" "$K" "$T/ref" "$T/vol.nrrd" $ARGS
}
if [ "$STOPS" -ge 10 ]; then
    (stops a $((STOPS / 2))) > "$T/a.out" 2>&1 &
    a=$!
    (stops b $((STOPS - STOPS / 2))) > "$T/b.out" 2>&1 &
    b=$!
    rc_a=0 rc_b=0
    wait "$a" || rc_a=$?
    wait "$b" || rc_b=$?
    cat "$T/a.out" "$T/b.out"
    [ "$rc_a" -eq 0 ] && [ "$rc_b" -eq 0 ] || exit 1
else
    stops a "$STOPS"
fi
echo "the orbit: $STOPS stops, no temporary file left, the continued frames equal one run's"

# ---- SIGTERM to mpirun, which passes it to the ranks ----
# (larger frames, so that the orbit outlasts mpirun's second before it
# passes SIGTERM on; its own reference)
BIG="--size 480x384 --frames 40 --orbit 360"
mkdir -p "$T/bigref"
timeout 300 $MPI -np 3 "$IVR" "$T/vol.nrrd" $BIG -o "$T/bigref/f.png" > "$T/bigref.log" 2>&1 ||
    { cat "$T/bigref.log"; fail "the uninterrupted large orbit"; }
out="$T/mpirun"
mkdir -p "$out"
$MPI -np 3 "$IVR" "$T/vol.nrrd" $BIG -o "$out/f.png" > "$out.log" 2>&1 &
mpirun_pid=$!
wait_for "$out.log" "^frame 2/" 0
kill -s TERM "$mpirun_pid"
rc=0
wait "$mpirun_pid" || rc=$?
[ "$rc" -ne 0 ] || fail "SIGTERM to mpirun: status 0"
# mpirun shows no output of the ranks once it is ending the job: the files
# tell what was done.
K=$(find "$out" -name 'f_*.png' | wc -l)
[ -z "$(find "$out" -name '*.tmp.*')" ] || fail "SIGTERM to mpirun: a temporary file was left"
for f in "$out"/f_*.png; do
    cmp -s "$f" "$T/bigref/${f##*/}" || fail "SIGTERM to mpirun: $f is not one run's frame"
done
[ "$K" -lt 40 ] || fail "SIGTERM to mpirun: the orbit was not stopped"
[ "$K" -eq 0 ] || [ -e "$out/f_$(printf %04d $((K - 1))).png" ] ||
    fail "SIGTERM to mpirun: the frames have a gap"
resumed "$out" "$out.resume.log" "$K" "$T/bigref" "$T/vol.nrrd" $BIG
echo "SIGTERM to mpirun: status $rc, frames 0..$((K - 1)) complete, resumed equal"

# ---- a series, stopped once and resumed ----
out="$T/series"
mkdir -p "$out"
$MPI -np 3 "$IVR" $SERIES -o "$out/f.png" > "$out.log" 2>&1 &
mpirun_pid=$!
ms=$(random_in 0 100)
wait_for "$out.log" "^step 0 (" "$ms"
ranks=$(pgrep -P "$mpirun_pid" || true)
[ -z "$ranks" ] || kill -s TERM $ranks 2> /dev/null || true
rc=0
wait "$mpirun_pid" || rc=$?
stopped "$out" "$out.log" "$rc" 60 "$T/sref"
resumed "$out" "$out.resume.log" "$K" "$T/sref" $SERIES
echo "the series: SIGTERM ${ms} ms after step 0: status $rc, frames 0..$((K - 1)); resumed equal"

# ---- refusals ----
refused() { # WORDS args...
    words=$1
    shift
    if timeout 60 $MPI -np 2 "$IVR" "$@" > "$T/bad.log" 2>&1; then fail "accepted: $*"; fi
    [ "$(grep -c '^ivr:' "$T/bad.log")" -eq 1 ] || { cat "$T/bad.log"; fail "not one message: $*"; }
    grep -q -- "$words" "$T/bad.log" || { cat "$T/bad.log"; fail "message lacks '$words': $*"; }
}
refused "past the last frame" "$T/vol.nrrd" --frames 4 --first-frame 4 -o "$T/bad.png"
refused "past the last frame" "$T/vol.nrrd" --first-frame 1 -o "$T/bad.png"
refused "past the series' last frame" $SERIES --first-frame 60 -o "$T/bad.png"
refused "a movie" "$T/vol.nrrd" --frames 4 --first-frame 1 -o "$T/bad.mp4"
refused "--first-frame is for writing images" "$T/vol.nrrd" --serve 0 --first-frame 1
echo "--first-frame past the end, with a movie and with --serve: refused"
