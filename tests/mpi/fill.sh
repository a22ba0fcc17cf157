#!/bin/sh
# Missing voxels (docs/design.md: Missing values): a float field with a fill
# value of -2.56e33 in 10 % of its voxels, 3 NaN and 20 outliers of +-1e6
# gets, with --fill, the exact 0.5/99.5 percentiles of the rest (inside
# 180..303) at every N and i, and --stats counts the fill and NaN voxels;
# without --fill the fill value is data (lo is -2.56e33). In the render the
# missing voxels are transparent: a cube inside fill voxels, under a
# transfer function opaque at every value, lights only the cube's pixels
# (without --fill the whole volume's); NaN gives the --fill image bit for
# bit; N = 4 at i = 0 gives N = 1's. 8-bit data refuses --fill. Without
# --fill ivr warns that the low end looks like a fill value, naming the
# --fill to add, which gives the --fill range.
set -eu
NAME=fill
. tests/lib/mpi.sh
VOLS="python3 tests/mpi/fill_volume.py"
run() { # N OUT args...
    n=$1 out=$2
    shift 2
    timeout 300 $MPI -np "$n" "$IVR" --size 64x64 --ert 1 --stats "$out.json" -o "$out.png" "$@" \
        > "$out.log" 2>&1 || { cat "$out.log"; fail "ivr -np $n $*"; }
}
range_of() { json "$1" "' '.join(repr(s['volume']['value_range'][k]) for k in ('lo', 'hi', 'fill', 'nan'))"; }
want=$($VOLS field "$T/field.nrrd" -2.56e33)
run 1 "$T/f1" "$T/field.nrrd" --fill -2.56e33 -v
got=$(range_of "$T/f1.json")
[ "$got" = "$want" ] || fail "--fill: range and counts '$got', want '$want' (lo hi fill nan)"
python3 -c "import sys; lo, hi = map(float, sys.argv[1:3]); sys.exit(0 if 180 <= lo < hi <= 303 else 1)" $got ||
    fail "--fill: range $got is not inside the data's 180..303"
grep -q "missing 4613 voxels (NaN 3, --fill 4610)" "$T/f1.log" || { cat "$T/f1.log"; fail "--stats text lacks the missing count"; }
for cfg in "4 -i 0" "4 -i 2" "2 -i 1 --filter tent"; do
    ! sampled || [ "$cfg" = "4 -i 2" ] || continue # the ASan sample: N = 4, i = 2
    set -- $cfg
    n=$1
    shift
    run "$n" "$T/fn" "$T/field.nrrd" --fill -2.56e33 "$@"
    [ "$(range_of "$T/fn.json")" = "$want" ] || fail "-np $cfg: range $(range_of "$T/fn.json"), N=1 gave $want"
done
run 1 "$T/f0" "$T/field.nrrd"
[ "$(json "$T/f0.json" "s['volume']['value_range']['lo']")" = "-2.559999961150261e+33" ] ||
    fail "without --fill the fill value is not the data's low end"
# ... and ivr says so, with the flag to add, which gives the --fill range.
hint=$(sed -n 's/^warning: --range auto: its low end .* add --fill \([^ ]*\) .*/\1/p' "$T/f0.log")
[ -n "$hint" ] || { cat "$T/f0.log"; fail "no fill-value hint without --fill"; }
run 1 "$T/fh" "$T/field.nrrd" --fill "$hint"
[ "$(range_of "$T/fh.json")" = "$want" ] || fail "the hint's --fill $hint gives $(range_of "$T/fh.json")"
! grep -q "looks like a fill value" "$T/f1.log" "$T/fh.log" || fail "the hint with --fill given"
# ivr-convert --fill writes them as NaN, which ivr finds missing by itself,
# and its --window auto is ivr's range.
"$B/ivr-convert" "$T/field.nrrd" "$T/field_nan.nrrd" --fill -2.56e33 > "$T/conv.log" || fail "ivr-convert --fill"
grep -q "4613 missing voxels (NaN or --fill) written as NaN" "$T/conv.log" || { cat "$T/conv.log"; fail "ivr-convert --fill: message"; }
run 2 "$T/fc" "$T/field_nan.nrrd" -i 1
set -- $want
[ "$(range_of "$T/fc.json")" = "$1 $2 0 4613" ] || fail "ivr on ivr-convert --fill's NaN: $(range_of "$T/fc.json")"
"$B/ivr-convert" "$T/field.nrrd" "$T/field8.nrrd" --fill -2.56e33 --window auto > "$T/conv8.log" || fail "ivr-convert --window auto --fill"
python3 -c "import sys; w = sys.argv[1].split('window ')[1].split(',')[0].split('..'); sys.exit(0 if abs(float(w[0]) - $1) < 1e-5 and abs(float(w[1]) - $2) < 1e-5 else 1)" "$(cat "$T/conv8.log")" ||
    fail "ivr-convert --window auto --fill: $(cat "$T/conv8.log"), ivr's range $1 $2"
echo "fill: range $want with --fill at every N and i, and from ivr-convert --fill's NaN"

# Transparency.
printf '180 1 1 1 1\n303 1 1 1 1\n' > "$T/white.txt"
$VOLS cube "$T/cube.nrrd" -2.56e33
$VOLS cube "$T/cube_nan.nrrd" nan
run 1 "$T/c0" "$T/cube.nrrd" --tf "$T/white.txt" --range 180,303
run 1 "$T/c1" "$T/cube.nrrd" --tf "$T/white.txt" --range 180,303 --fill -2.56e33
run 1 "$T/cn" "$T/cube_nan.nrrd" --tf "$T/white.txt" --range 180,303
run 4 "$T/c4" "$T/cube.nrrd" --tf "$T/white.txt" --range 180,303 --fill -2.56e33 -i 0
lit0=$($VOLS lit "$T/c0.png") lit1=$($VOLS lit "$T/c1.png")
echo "lit pixels: $lit0 without --fill, $lit1 with"
python3 -c "import sys; a, b = map(float, sys.argv[1:]); sys.exit(0 if a > 0.8 and 0.2 < b < 0.3 else 1)" "$lit0" "$lit1" ||
    fail "lit fractions $lit0 (want > 0.8: the fill voxels show) and $lit1 (want the cube's 0.25)"
$CMP "$T/c1.png" "$T/cn.png" --max-diff 0 > /dev/null || fail "NaN voxels do not render as --fill ones"
$CMP "$T/c1.png" "$T/c4.png" --max-diff 1 > /dev/null || fail "N=4 i=0 with --fill differs from N=1"
[ "$(json "$T/cn.json" "s['volume']['value_range']['nan']")" = "28672" ] || fail "NaN count of the cube volume"

# 8-bit data: every value shows; --fill is refused, naming the way out.
python3 tests/mpi/make_volume.py "$T/u8.nrrd" 24 20 16
if $MPI -np 2 "$IVR" "$T/u8.nrrd" --fill 0 -o "$T/u8.png" > "$T/u8.log" 2>&1; then fail "--fill on uint8 accepted"; fi
grep -q "^ivr: --fill 0: this volume is uint8" "$T/u8.log" || { cat "$T/u8.log"; fail "--fill on uint8: message"; }
[ ! -e "$T/u8.png" ] || fail "--fill on uint8 left an image"
for bad in x nan 1e999; do
    if $IVR "$T/cube.nrrd" --fill "$bad" -o "$T/bad.png" > "$T/bad.log" 2>&1; then fail "--fill $bad accepted"; fi
    grep -q -- "--fill" "$T/bad.log" || { cat "$T/bad.log"; fail "--fill $bad: message lacks --fill"; }
done
echo "fill: all checks passed"
