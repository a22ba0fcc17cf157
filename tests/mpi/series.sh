#!/bin/sh
# Time series (docs/design.md: Time series): every frame of a series equals
# the single-volume render of its step with the same N, i, camera and
# range (--ert 1, exact: --max-diff 0), with the reader thread and without
# it (--prefetch off), from a pattern and from a .txt list, one frame a step
# and an orbit of two frames a step; the range is the first step's. A step
# whose header differs, a missing step and a truncated step end every rank
# with one message naming the step, the earlier frames written and intact,
# nothing after them. A movie (-o .mp4) streams exactly the PNG frames'
# pixels to the encoder (a stand-in that keeps its input; a real ffmpeg
# too when installed), no movie is left by a failed run, and a missing
# encoder is named. Bad --steps, patterns, --frames, --prefetch and --fps
# are refused. The ASan build runs a sample (N = 2 only; see below).
# Needs $IVR_BUILD and $IVR_TMP; run by tests/run-tests.sh.
set -eu
NAME=series
. tests/lib/mpi.sh
CONVERT="$B/ivr-convert"
STEPS=5
"$CONVERT" --generate shock-series:33x30x28:$STEPS "$T/u8_%02d.nrrd" > /dev/null
"$CONVERT" --generate shock-series:30x26x24:3 "$T/f_%d.nrrd" --type float > /dev/null
# --tf grey: a preset that does not depend on the step's histogram, so that
# a step rendered alone has the series' transfer function (the default,
# auto, is the first step's in a series: checked below).
COMMON="--size 56x48 --ert 1 --view 30,20 --tf grey"
CONFIGS="2 0|4 1|4 2"
case "$B" in *asan*) CONFIGS="2 1" ;; esac # ASan: one configuration, the group exchange

run_ivr() { # N LOG args...: ivr on N ranks, its output in LOG; fails the test if ivr does
    n=$1 log=$2
    shift 2
    timeout 300 $MPI -np "$n" "$IVR" "$@" > "$log" 2>&1 || { cat "$log"; fail "ivr -np $n $*"; }
}
refused() { # N LOG WORDS args...: ivr must fail with exactly one message holding WORDS
    n=$1 log=$2 words=$3
    shift 3
    refuses 120 "$log" $MPI -np "$n" "$IVR" "$@"
    [ "$(grep -c '^ivr:' "$log")" -eq 1 ] || { cat "$log"; fail "not one message: $*"; }
    grep -q -- "$words" "$log" || { cat "$log"; fail "message lacks '$words': $*"; }
}
same() { # A.png B.png what
    $CMP "$1" "$2" --max-diff 0 > /dev/null || fail "$3: $1 differs from $2"
}

# ---- each frame equals the single-volume render of its step ----
for cfg in $(echo "$CONFIGS" | tr ' |' '_ '); do
    n=${cfg%_*} i=${cfg#*_}
    tag="n${n}i$i"
    run_ivr "$n" "$T/$tag.log" "$T/u8_%02d.nrrd" --steps 0:$((STEPS - 1)) -i "$i" $COMMON \
        -o "$T/$tag.png" --stats "$T/$tag.json"
    for k in $(seq 0 $((STEPS - 1))); do
        run_ivr "$n" "$T/$tag.one.log" "$T/u8_0$k.nrrd" -i "$i" $COMMON -o "$T/${tag}_one_$k.png"
        same "$T/${tag}_one_$k.png" "$T/${tag}_000$k.png" "N=$n i=$i step $k"
    done
    [ "$(grep -c '^step [0-9]* ([0-9]*/5): .* s left$' "$T/$tag.log")" -eq $STEPS ] ||
        { cat "$T/$tag.log"; fail "$tag: not one progress line a step"; }
    echo "N=$n i=$i: the $STEPS frames equal the single-volume renders"
done
# The statistics: steps, frames, prefetch by the reader thread, per step
# and totals; total load at least the steps' loads.
tag=$(echo "$CONFIGS" | cut -d'|' -f1 | tr ' ' '_' | sed 's/^/n/; s/_/i/')
json "$T/$tag.json" "s['series']['steps'] == $STEPS and s['series']['frames_per_step'] == 1 and s['frames'] == $STEPS" | grep -qx True ||
    fail "stats: series steps/frames"
json "$T/$tag.json" "s['series']['prefetch']" | grep -qx thread || fail "stats: prefetch not by the reader thread"
json "$T/$tag.json" "[p['step'] for p in s['series']['per_step']] == list(range($STEPS)) and s['series']['per_step'][3]['path'].endswith('u8_03.nrrd')" | grep -qx True ||
    fail "stats: per_step steps and paths"
json "$T/$tag.json" "all(k in s['series']['total'] for k in ('load','load_hidden','upload','render','composite','gather','write','wall')) and 0 <= s['series']['load_hidden_percent'] <= 100 and s['series']['steps_per_second'] > 0" | grep -qx True ||
    fail "stats: series totals"
json "$T/$tag.json" "all(p['load_hidden']['max'] <= p['load']['max'] + 1e-9 for p in s['series']['per_step'])" | grep -qx True ||
    fail "stats: hidden load above the load"

# --prefetch off: the same frames, loaded in the main thread.
run_ivr 2 "$T/off.log" "$T/u8_%02d.nrrd" --steps 0:$((STEPS - 1)) -i 1 $COMMON --prefetch off \
    -o "$T/off.png" --stats "$T/off.json"
json "$T/off.json" "s['series']['prefetch'] == 'off' and s['series']['total']['load_hidden']['max'] == 0" | grep -qx True ||
    fail "--prefetch off: hidden load or mode"
for k in 0 2 4; do
    [ -e "$T/n2i1_one_$k.png" ] || run_ivr 2 "$T/one.log" "$T/u8_0$k.nrrd" -i 1 $COMMON -o "$T/n2i1_one_$k.png"
    same "$T/n2i1_one_$k.png" "$T/off_000$k.png" "--prefetch off step $k"
done
echo "--prefetch off: the same frames, nothing hidden"

# A .txt list (relative paths from its folder, comments, blank lines),
# --steps picking lines 1..3 of it, with an orbit of two frames a step:
# frame f is frame f of the step's own --frames 6 --orbit 50 render.
mkdir -p "$T/list"
printf '# steps\n../u8_00.nrrd\n\n  ../u8_01.nrrd  \n../u8_02.nrrd\n%s\n../u8_04.nrrd\n' "$T/u8_03.nrrd" > "$T/list/steps.txt"
run_ivr 2 "$T/list.log" "$T/list/steps.txt" --steps 1:3 --frames 6 --orbit 50 $COMMON \
    -o "$T/orbit.png" --stats "$T/orbit.json"
json "$T/orbit.json" "s['series']['frames_per_step'] == 2 and [p['step'] for p in s['series']['per_step']] == [1, 2, 3]" | grep -qx True ||
    fail "list: steps or frames per step"
for k in 1 2 3; do
    run_ivr 2 "$T/one.log" "$T/u8_0$k.nrrd" --frames 6 --orbit 50 $COMMON -o "$T/orbit_one_$k.png"
    for j in 0 1; do
        f=$(((k - 1) * 2 + j))
        same "$T/orbit_one_${k}_000$f.png" "$T/orbit_000$f.png" "orbit frame $f (step $k)"
    done
done
echo "list with --steps 1:3 and --frames 6 --orbit 50: frame f is the step's own orbit frame f"

# The range is the first step's: float steps whose peaks fall from 1 to 0.5.
run_ivr 2 "$T/float.log" "$T/f_%d.nrrd" --steps 0:2 $COMMON --tf hot -o "$T/float.png" --stats "$T/float.json"
lohi=$(json "$T/float.json" "'%r,%r' % (s['volume']['value_range']['lo'], s['volume']['value_range']['hi'])")
run_ivr 2 "$T/one.log" "$T/f_0.nrrd" $COMMON --tf hot -o "$T/float_one_0.png" --stats "$T/float_one_0.json"
[ "$(json "$T/float_one_0.json" "'%r,%r' % (s['volume']['value_range']['lo'], s['volume']['value_range']['hi'])")" = "$lohi" ] ||
    fail "the series' range $lohi is not the first step's"
for k in 0 1 2; do
    run_ivr 2 "$T/one.log" "$T/f_$k.nrrd" $COMMON --tf hot --range "$lohi" -o "$T/float_fixed_$k.png"
    same "$T/float_fixed_$k.png" "$T/float_000$k.png" "float step $k with the first step's range"
done
run_ivr 2 "$T/one.log" "$T/f_2.nrrd" $COMMON --tf hot -o "$T/float_own_2.png"
! $CMP "$T/float_own_2.png" "$T/float_0002.png" --max-diff 1 > /dev/null ||
    fail "the last float step's own range gave the same image (the test cannot tell ranges apart)"
echo "float series: the first step's range ($lohi) in every frame"

# The default transfer function, auto, is placed on the first step's
# histogram and kept: the series' points are step 0's, not step 4's, and
# its first frame is step 0's image.
AUTO="--size 56x48 --ert 1 --view 30,20"
run_ivr 2 "$T/auto.log" "$T/u8_%02d.nrrd" --steps 0:$((STEPS - 1)) $AUTO -o "$T/auto.png" --stats "$T/auto.json"
tf_of() { json "$1" "s['transfer_function']"; }
run_ivr 2 "$T/one.log" "$T/u8_00.nrrd" $AUTO -o "$T/auto_one_0.png" --stats "$T/auto_one_0.json"
run_ivr 2 "$T/one.log" "$T/u8_04.nrrd" $AUTO -o "$T/auto_one_4.png" --stats "$T/auto_one_4.json"
[ "$(tf_of "$T/auto.json")" = "$(tf_of "$T/auto_one_0.json")" ] ||
    fail "the series' auto transfer function is not the first step's: $(tf_of "$T/auto.json")"
[ "$(tf_of "$T/auto_one_4.json")" != "$(tf_of "$T/auto_one_0.json")" ] ||
    fail "steps 0 and 4 have the same auto transfer function (the test cannot tell them apart)"
same "$T/auto_one_0.png" "$T/auto_0000.png" "the auto series' step 0"
echo "auto series: the first step's transfer function in every frame"

# ---- a bad step ends every rank with one message naming it ----
bad_step() { # WHAT: step 3 made bad by the caller in $T/bad_%02d.nrrd
    rm -f "$T"/badf_*.png
    refused 4 "$T/bad.log" "^ivr: step 3: " "$T/bad_%02d.nrrd" --steps 0:4 -i 1 $COMMON -o "$T/badf.png"
    grep -q "$2" "$T/bad.log" || { cat "$T/bad.log"; fail "$1: message lacks '$2'"; }
    for k in 0 1 2; do
        same "$T/n4i1_one_$k.png" "$T/badf_000$k.png" "$1: frame $k before the bad step"
    done
    [ ! -e "$T/badf_0003.png" ] && [ ! -e "$T/badf_0004.png" ] || fail "$1: frames after the bad step"
    ! ls "$T"/*.tmp.* > /dev/null 2>&1 || fail "$1: a temporary file was left"
    echo "$1: one message naming step 3 ($(grep '^ivr:' "$T/bad.log" | cut -c1-90)...), frames 0-2 intact"
}
if [ ! -e "$T/n4i1_one_0.png" ]; then # the ASan sample did not render N = 4, i = 1
    for k in 0 1 2; do run_ivr 4 "$T/one.log" "$T/u8_0$k.nrrd" -i 1 $COMMON -o "$T/n4i1_one_$k.png"; done
fi
for k in 0 1 2 3 4; do cp "$T/u8_0$k.nrrd" "$T/bad_0$k.nrrd"; done
"$CONVERT" --generate shock-series:33x30x29:1 "$T/other_%d.nrrd" > /dev/null
cp "$T/other_0.nrrd" "$T/bad_03.nrrd"
bad_step "a step of other dims" "dims 33x30x29, not the first step's 33x30x28"
rm "$T/bad_03.nrrd"
bad_step "a missing step" "bad_03.nrrd: cannot open"
head -c 20000 "$T/u8_03.nrrd" > "$T/bad_03.nrrd"
bad_step "a truncated step" "bad_03.nrrd: truncated"
cp "$T/u8_03.nrrd" "$T/bad_03.nrrd"

# ---- movies ----
# A stand-in encoder that keeps the raw frames: the stream is the PNG frames.
cat > "$T/encoder.sh" <<'EOF'
#!/bin/sh
for last; do :; done
cat > "$last"
EOF
chmod +x "$T/encoder.sh"
export IVR_FFMPEG="$T/encoder.sh"
run_ivr 2 "$T/movie.log" "$T/u8_%02d.nrrd" --steps 0:$((STEPS - 1)) -i 1 $COMMON -o "$T/movie.mp4" --fps 12
python3 - "$T/movie.mp4" "$T/off" $STEPS <<'PY' || fail "the movie's frames are not the PNG frames"
import sys
sys.path.insert(0, "tests/lib")
from png_pixels import rgb_rows
def rgb(path):  # an 8-bit RGB PNG's pixels, row by row
    return bytes(v for row in rgb_rows(path)[2] for px in row for v in px)
raw, stem, steps = open(sys.argv[1], "rb").read(), sys.argv[2], int(sys.argv[3])
want = b"".join(rgb("%s_%04d.png" % (stem, k)) for k in range(steps))
print("movie: %d bytes, %d expected" % (len(raw), len(want)))
sys.exit(0 if raw == want else 1)
PY
echo "movie: the encoder got exactly the $STEPS frames' pixels (those of the PNG frames)"
# A failed series leaves no movie; a missing encoder is named before any work.
cp "$T/other_0.nrrd" "$T/bad_03.nrrd"
refused 2 "$T/movie_bad.log" "^ivr: step 3: " "$T/bad_%02d.nrrd" --steps 0:4 $COMMON -o "$T/bad.mp4"
[ ! -e "$T/bad.mp4" ] && ! ls "$T"/bad.mp4.tmp.* > /dev/null 2>&1 || fail "a failed run left a movie"
export IVR_FFMPEG="$T/no-such-encoder"
refused 2 "$T/noenc.log" "IVR_FFMPEG=$T/no-such-encoder cannot be run" \
    "$T/u8_%02d.nrrd" --steps 0:1 $COMMON -o "$T/none.mp4"
unset IVR_FFMPEG
# Without ffmpeg on PATH: a PATH of /usr/bin's programs less ffmpeg.
mkdir -p "$T/bin"
for f in /usr/bin/*; do [ "${f##*/}" = ffmpeg ] || ln -s "$f" "$T/bin/"; done
refuses 60 "$T/noff.log" env PATH="$T/bin" $MPI -np 1 "$IVR" "$T/u8_00.nrrd" $COMMON -o "$T/none.webm"
grep -q "needs ffmpeg, which is not installed" "$T/noff.log" || { cat "$T/noff.log"; fail "no ffmpeg: message"; }
[ ! -e "$T/none.mp4" ] && [ ! -e "$T/none.webm" ] || fail "a refused movie left a file"
echo "movies: a failed run leaves none; a missing encoder is named"
# ffmpeg is one of ivr's dependencies (make deps installs it), so a real
# movie is always encoded here: a missing encoder fails rather than skip.
command -v ffmpeg > /dev/null && command -v ffprobe > /dev/null ||
    fail "ffmpeg and ffprobe are needed for the real-movie check (make deps installs them)"
run_ivr 2 "$T/ffmpeg.log" "$T/u8_%02d.nrrd" --steps 0:$((STEPS - 1)) $COMMON -o "$T/real.mp4"
frames=$(ffprobe -v error -count_frames -select_streams v:0 -show_entries stream=nb_read_frames -of csv=p=0 "$T/real.mp4")
[ "$frames" -eq $STEPS ] || fail "ffmpeg's movie has $frames frames, not $STEPS"
echo "ffmpeg: real.mp4 has $STEPS frames"

# ---- --serve: the time slider's step is loaded on every rank ----
timeout 120 $MPI -np 2 "$IVR" "$T/u8_%02d.nrrd" --steps 0:$((STEPS - 1)) -i 1 $COMMON \
    --serve 0 > "$T/serve.log" 2>&1 &
served=$!
python3 - "$T/serve.log" "$T/served" <<'PY' || { kill "$served" 2> /dev/null; cat "$T/serve.log"; fail "--serve with a series"; }
import json, re, sys, time, urllib.error, urllib.request
log, out = sys.argv[1], sys.argv[2]
for _ in range(600):
    m = re.search(r"http://127\.0\.0\.1:(\d+)/\?token=(\w+)", open(log).read())
    if m:
        break
    time.sleep(0.1)
port, token = m.group(1), m.group(2)
def ask(path, body=None):
    req = urllib.request.Request("http://127.0.0.1:%s%s" % (port, path), data=body,
                                 headers={"X-Ivr-Token": token})
    try:
        with urllib.request.urlopen(req, timeout=60) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()
status, info = ask("/info")
info = json.loads(info)
assert status == 200 and info["steps"] == 5 and info["step_numbers"] == [0, 1, 2, 3, 4], info
for t in (3, 0):
    status, png = ask("/frame", json.dumps({"time": t}).encode())
    assert status == 200, (status, png)
    open("%s_%d.png" % (out, t), "wb").write(png)
status, msg = ask("/frame", b'{"time": 5}')
assert status == 400 and b"5 steps (0 to 4)" in msg, (status, msg)
ask("/quit", b"")
print("served steps 3 and 0; time 5 refused")
PY
wait "$served" || fail "--serve with a series did not end with status 0"
same "$T/off_0003.png" "$T/served_3.png" "--serve time 3"
same "$T/off_0000.png" "$T/served_0.png" "--serve time 0 (back to the first step)"
echo "--serve: the slider's steps are the batch frames of those steps"

# ---- refused command lines ----
refused 1 "$T/r.log" "LAST is below FIRST" "$T/u8_%02d.nrrd" --steps 4:2
refused 1 "$T/r.log" "needs exactly one step number" "$T/u8.nrrd" --steps 0:2
refused 1 "$T/r.log" "not a multiple of the series' 5 steps" "$T/u8_%02d.nrrd" --steps 0:4 --frames 7
refused 1 "$T/r.log" "--prefetch is for a time series" "$T/u8_00.nrrd" --prefetch off
refused 1 "$T/r.log" "--fps sets a movie's frame rate" "$T/u8_%02d.nrrd" --steps 0:1 --fps 10
refused 1 "$T/r.log" "lists 5 volumes (steps 0 to 4)" "$T/list/steps.txt" --steps 2:5
echo "series: all checks passed"
