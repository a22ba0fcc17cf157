#!/bin/sh
# The stage watchdog (--stage-timeout): a rank that stops answering without
# dying (IVR_INJECT_FAILURE=STAGE:RANK:hang, read only for tests) would keep
# every peer waiting in MPI forever. With --stage-timeout 2 the job ends
# non-zero long before the hung rank wakes (an hour), with one message that
# names the driver's stage that stalled, and leaves no image (a rank hanging
# while it writes the image stalls the "gather" stage, which includes the
# write). Without the flag, a stage that ran quickly 3 times gets 30 s, not
# 300. A run that does not stall is untouched; the flag's values are
# checked.
set -eu
NAME=watchdog
. tests/lib/mpi.sh
python3 tests/mpi/make_volume.py "$T/vol.nrrd" 40 36 30
# A run that does not stall is untouched by a limit, over many stages; it
# also compiles the kernels into PoCL's cache, so that no stage below waits
# on the compiler.
timeout 300 $MPI -np 4 "$B/ivr" "$T/vol.nrrd" -i 1 --size 64x48 --frames 3 --orbit 90 \
    --stage-timeout 60 -o "$T/ok.png" > "$T/ok.log" 2>&1 || { cat "$T/ok.log"; fail "run with a limit"; }
[ -e "$T/ok_0002.png" ] || fail "run with a limit wrote no last frame"
# The ASan build (tests/lib/sample.sh: pick) hangs a rank in render and write,
# and leaves the adaptive limit's 30 s wait to the normal build.
for spec in $(pick "render:2:render load:3:load device:1:device write:0:gather" \
    "render:2:render write:0:gather"); do
    inject=${spec%:*}
    stage=${spec##*:}
    if IVR_INJECT_FAILURE="$inject:hang" timeout 120 $MPI -np 4 "$B/ivr" "$T/vol.nrrd" -i 1 \
        --size 64x48 --stage-timeout 5 -o "$T/out.png" > "$T/$stage.log" 2>&1; then
        fail "a rank hanging at $inject did not fail the run"
    else
        status=$?
    fi
    [ "$status" -ne 124 ] || { cat "$T/$stage.log"; fail "a rank hanging at $inject hung the job"; }
    n=$(grep -c '^ivr:' "$T/$stage.log" || true)
    [ "$n" -eq 1 ] || { cat "$T/$stage.log"; fail "$stage: $n messages instead of one"; }
    grep -q "^ivr: rank 0: stage '$stage' exceeded 5 s" "$T/$stage.log" ||
        { cat "$T/$stage.log"; fail "$stage: wrong message"; }
    [ ! -e "$T/out.png" ] || fail "$stage: a stalled run left an image"
    echo "rank hanging at $inject: the watchdog ended the job in '$stage' (status $status), one message"
done
if ! sampled; then
# Without --stage-timeout the limit adapts (host/base/watchdog.h): a rank that
# hangs in the fifth frame's render, after four quick frames, ends the job
# at the adaptive 30 s (the floor) in 'render' (whose agreement the others
# wait in), not at the 300 s default.
if IVR_INJECT_FAILURE="render:2:hang:4" timeout 150 $MPI -np 4 "$B/ivr" "$T/vol.nrrd" -i 1 \
    --size 64x48 --frames 8 --orbit 90 -o "$T/adapt.png" > "$T/adapt.log" 2>&1; then
    fail "a rank hanging at the fifth render did not fail the run"
else
    status=$?
fi
[ "$status" -ne 124 ] || { cat "$T/adapt.log"; fail "the adaptive limit did not end the job"; }
[ "$(grep -c '^ivr:' "$T/adapt.log" || true)" -eq 1 ] || { cat "$T/adapt.log"; fail "adaptive: not one message"; }
grep -q "^ivr: rank 0: stage 'render' exceeded 30 s (the adaptive limit; a peer" "$T/adapt.log" ||
    { cat "$T/adapt.log"; fail "adaptive: wrong message"; }
[ -e "$T/adapt_0003.png" ] && [ ! -e "$T/adapt_0004.png" ] ||
    fail "adaptive: frames 0-3 should be written, frame 4 not"
echo "rank hanging in the fifth frame, no --stage-timeout: the adaptive 30 s limit ended the job"
fi
for bad in -1 abc 2e7; do
    if timeout 60 $MPI -np 2 "$B/ivr" "$T/vol.nrrd" --stage-timeout "$bad" -o "$T/bad.png" \
        > "$T/bad.log" 2>&1; then
        fail "--stage-timeout $bad accepted"
    fi
    grep -q "^ivr: --stage-timeout: " "$T/bad.log" || { cat "$T/bad.log"; fail "--stage-timeout $bad message"; }
done
echo "watchdog: all checks passed"
