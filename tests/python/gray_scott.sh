#!/bin/sh
# The Python mini-app (examples/python/gray_scott.py, docs/library.md:
# Python): a 32^3 Gray-Scott run of 6 steps rendered in situ every 3 on 3
# ranks (3 x 1 x 1 blocks) and on 4 (2 x 2 x 1) writes its frames as PNG
# (each a real, non-black image) and prints each frame's render share; the
# field it dumps is the same on both rank counts, byte for byte, and the ivr
# program renders that dump to the last frame, bit for bit.
# About 10 s. Normal build only: the layer loads build/opt/libivr.so.
set -eu
NAME=python-gray-scott
. tests/lib/mpi.sh
if sampled; then
    echo "SKIP: the Python layer loads the opt build's libivr.so into /usr/bin/python3 (an ASan library would need libasan preloaded into the interpreter); tests/python runs in the normal build"
    exit 77
fi
[ -f "$B/libivr.so" ] || fail "no $B/libivr.so: run make lib"
export IVR_LIBRARY="$(pwd)/$B/libivr.so"
flags="--size 96x80 --view 30,20 --tf hot"
for n in 3 4; do
    timeout 120 $MPI -np $n /usr/bin/python3 examples/python/gray_scott.py --n 32 --steps 6 --every 3 \
        --size 96x80 --view 30,20 --tf hot --out "$T/frames$n" --dump "$T/v$n.nrrd" > "$T/run$n.log" 2>&1 ||
        { cat "$T/run$n.log"; fail "gray_scott.py on $n ranks"; }
    cat "$T/run$n.log"
    [ "$(grep -c '^step [36]: render [0-9.]* s, [0-9]* % of the' "$T/run$n.log")" -eq 2 ] ||
        fail "$n ranks: not one render-share line for each of steps 3 and 6"
    grep -q '^render share of the run' "$T/run$n.log" || fail "$n ranks: no closing render share"
    for s in 0003 0006; do
        png="$T/frames$n/frame_$s.png"
        [ -s "$png" ] || fail "$n ranks: no frame $png"
        python3 - "$png" <<'PY' || fail "$n ranks: $png is not a 96x80 PNG with a lit picture"
import sys
sys.path.insert(0, "tests/lib")
from png_pixels import rgb_rows
w, h, rows = rgb_rows(sys.argv[1])
lit = sum(1 for row in rows for p in row if max(p) > 16)
print(f"{sys.argv[1]}: {w}x{h}, {lit} lit pixels")
sys.exit(0 if (w, h) == (96, 80) and lit > 200 else 1)
PY
    done
done
cmp "$T/v3.nrrd" "$T/v4.nrrd" || fail "the field on 3 ranks is not the field on 4"
timeout 120 $MPI -np 4 "$IVR" "$T/v4.nrrd" $flags -o "$T/posthoc.png" > "$T/posthoc.log" 2>&1 ||
    { cat "$T/posthoc.log"; fail "ivr $T/v4.nrrd $flags"; }
$CMP "$T/posthoc.png" "$T/frames4/frame_0006.png" --max-diff 0 || fail "the last frame is not the post hoc image of its dump"
echo "ok: frames, render shares, the same field on 3 and 4 ranks, the last frame is the dump's post hoc image"
