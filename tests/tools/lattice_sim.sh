#!/bin/sh
# tools/ivr-lattice-sim (docs/paper.md: Member-lattice filters beyond the
# paper) on a generated 40^3 volume with a one-voxel-thin opaque plate off
# the even lattice, a thin plate and a soft ball (where the opacity filter
# rescues points), 96x96, unshaded:
# - at i = 1 (N = 2) and i = 2 (N = 4) it exits 0 and its check rows, the
#   simulated rect/lsq and rect/none lattices (and at i = 1, with an opacity
#   candidate, rect/opacity) against ivr's own images, are
#   80 dB or more (measured: identical images on this scene, AMD EPYC with
#   AVX-512; 71.6 to 101 dB on the volumes of docs/paper.md; the stand-in is
#   exact for linear reconstruction but for float rounding, which on another
#   machine may flip a value; a wrong pixel pattern or face rule measured
#   25-37 dB, a broken lsq tap 31.5-35.6 dB);
# - its rect/tent/linear image matches ivr --filter tent to 80 dB too, a check
#   of the third filter it reimplements;
# - the staggered lattice holds what it says: at i = 1 the stand-in of member
#   m with filter none equals the voxels exactly where x + y + z + m is even,
#   and the two members' stand-ins together hold every voxel;
# - with --converged (at i = 1) every image row also has a PSNR against the
#   converged image (one rank, step 1/32), i = 0 included, and i = 0 is
#   nearer to it than the member lattices but not identical (a column
#   against i = 0 itself would read inf);
# - a malformed candidate exits 1 with a message naming it.
set -u
NAME=lattice-sim
. tests/lib/tools.sh
VOL="$DIR/vol.nrrd"
python3 tests/mpi/make_volume.py "$VOL" 40 40 40 --scene plate
printf '0 0 0 0 0\n60 0 0 0 0\n120 0.3 0.6 0.9 0.05\n180 0.9 0.5 0.3 0.3\n255 1 0.9 0.6 0.9\n' \
    >"$DIR/tf"

for i in $(pick "1 2" "1"); do # ASan (tests/lib/sample.sh): i = 1
    out="$DIR/i$i"
    candidates=rect/tent/linear,staggered/lsq/linear expect=2 conv=""
    [ "$i" -eq 2 ] || candidates=$candidates,staggered/opacity/linear expect=3 conv=--converged
    if ! $PY tools/ivr-lattice-sim "$VOL" -i "$i" --size 96x96 --build "$BUILD" --out-dir "$out" \
        --candidates "$candidates" $conv -- --tf "$DIR/tf" --view 30,25 >"$out.md" 2>"$out.err"; then
        fail "ivr-lattice-sim -i $i exited non-zero: $(cat "$out.err")"
        continue
    fi
    checks=$(grep -c '^| check: ' "$out.md")
    [ "$checks" -eq "$expect" ] || fail "-i $i: $checks check rows, expected $expect"
    low=$(awk -F'|' '/^\| check: / && $3 !~ /inf/ && $3 + 0 < 80 { print $2 $3 }' "$out.md")
    [ -z "$low" ] || fail "-i $i: a check row under 80 dB: $low"
    grep -q '^| staggered/lsq/linear | [0-9]' "$out.md" || fail "-i $i: no staggered/lsq/linear row"
    if [ -n "$conv" ]; then
        # i = 0's converged PSNR above every lattice row's (column 5)
        awk -F'|' '/^\| i = 0 \|/ { t = $5 ~ /inf/ ? 1e9 : $5 + 0; n++ }
            /^\| (ivr --filter|rect\/|staggered\/)/ { m++; if ($5 !~ /[0-9]/) bad = 1
                else if ($5 + 0 > best) best = $5 + 0 }
            END { exit !(n == 1 && m >= 6 && !bad && t > best && t < 90) }' "$out.md" ||
            fail "-i $i --converged: rows against the converged image missing or wrong: $(cat "$out.md")"
    fi
    mpirun --oversubscribe -np $((1 << i)) "$BUILD/ivr" "$VOL" --tf "$DIR/tf" --view 30,25 \
        --size 96x96 --no-shade -i "$i" --filter tent -o "$out/ivr-tent.png" >/dev/null 2>&1 ||
        fail "ivr --filter tent -i $i failed"
    db=$("$BUILD/ivr-compare" "$out/ivr-tent.png" "$out/sim-rect-tent-linear.png" |
        sed -n 's/^PSNR \([^ ]*\) dB.*/\1/p')
    awk -v d="$db" 'BEGIN { exit !(d == "inf" || d + 0 >= 80) }' ||
        fail "-i $i: rect/tent/linear is $db dB from ivr --filter tent (< 80)"
    echo "ok: -i $i checks $(awk -F'|' '/^\| check: / { printf "%s", $3 }' "$out.md") dB, tent $db dB"
done

$PY - "$VOL" <<'EOF' || fail "the staggered lattice does not hold the voxels it should"
import importlib.machinery, importlib.util, sys
import numpy as np
sys.dont_write_bytecode = True
loader = importlib.machinery.SourceFileLoader("sim", "tools/ivr-lattice-sim")
spec = importlib.util.spec_from_loader("sim", loader)
sim = importlib.util.module_from_spec(spec)
loader.exec_module(sim)
_, kind, v = sim.read_nrrd(sys.argv[1])
z, y, x = np.indices(v.shape)
covered = np.zeros(v.shape, bool)
for m in (0, 1):
    s = sim.stand_in(v, kind, [m, 0, 0], [2, 1, 1], ("staggered", "none", "linear"))
    held = (x + y + z + m) % 2 == 0
    assert np.array_equal(s[held], v[held]), "member %d differs at its own voxels" % m
    covered |= held
assert covered.all()
print("ok: staggered members hold the voxels with x + y + z + m even, together all")
EOF

if $PY tools/ivr-lattice-sim "$VOL" -i 1 --build "$BUILD" --out-dir "$DIR/bad" \
    --candidates rect/median/linear >/dev/null 2>"$DIR/bad.err"; then
    fail "a malformed candidate was accepted"
fi
grep -q "candidate 'rect/median/linear' is not LATTICE/FILTER/RECON" "$DIR/bad.err" ||
    fail "no clear message for a malformed candidate: $(cat "$DIR/bad.err")"

[ "$fails" -eq 0 ] || exit 1
echo "lattice-sim: all checks passed"
