#!/bin/sh
# ivr-convert end to end: help, generate, info, attached and detached output,
# a conversion with operations, a TIFF stack and a sheared cube grid with
# their notes, HDF5 datasets (3-D, and one volume of a 4-D one), and failures that print one message, exit
# non-zero and leave no output (nor temporary) behind, keeping an old output.
set -u
BIN=${IVR_BUILD:-build/opt}/ivr-convert
DIR=${IVR_TMP:-/tmp}/convert-cli
rm -rf "$DIR" && mkdir -p "$DIR"
fails=0
fail() {
    echo "FAIL: $*"
    fails=$((fails + 1))
}
# expect_fail NAME OUTPUT ARGS...: non-zero exit, one "ivr-convert: " line, no OUTPUT
expect_fail() {
    name=$1
    out=$2
    shift 2
    if "$BIN" "$@" >"$DIR/stdout" 2>"$DIR/stderr"; then
        fail "$name: exit 0"
    fi
    [ "$(wc -l <"$DIR/stderr")" -eq 1 ] || fail "$name: stderr is not one line: $(cat "$DIR/stderr")"
    grep -q '^ivr-convert: ' "$DIR/stderr" || fail "$name: no 'ivr-convert:' message"
    [ ! -e "$out" ] || fail "$name: left $out behind"
    ls -a "$DIR" | grep -q "^\.$(basename "$out")\." && fail "$name: left a temporary folder"
    echo "ok ($name): $(cat "$DIR/stderr")"
}

"$BIN" --help >"$DIR/help" || fail "--help exit status"
grep -q '0.5 % and 99.5 %' "$DIR/help" || fail "--help does not state the default window"

"$BIN" --generate skull:24x20x16 "$DIR/skull.nrrd" >/dev/null || fail "generate skull"
for field in 'encoding: raw' 'space: 3D-right-handed' 'sizes: 24 20 16' 'space origin: (-1,-1,-1)' \
    'type: unsigned char'; do
    head -c 600 "$DIR/skull.nrrd" | grep -aq "^$field" || fail "header lacks '$field'"
done

# A time series: one file a step from the pattern, each step its own volume,
# its peak falling (float keeps the generator's values).
"$BIN" --generate shock-series:16:3 "$DIR/shock_%02d.nrrd" --type float >/dev/null || fail "shock-series"
for k in 00 01 02; do [ -f "$DIR/shock_$k.nrrd" ] || fail "shock-series: no shock_$k.nrrd"; done
[ ! -e "$DIR/shock_03.nrrd" ] || fail "shock-series: a fourth step"
cmp -s "$DIR/shock_00.nrrd" "$DIR/shock_02.nrrd" && fail "shock-series: the first and last steps are equal"
for k in 00 02; do "$BIN" "$DIR/shock_$k.nrrd" --info >"$DIR/info_$k" || fail "--info shock_$k"; done
first=$(sed -n 's/^max: *//p' "$DIR/info_00") last=$(sed -n 's/^max: *//p' "$DIR/info_02")
awk -v a="$first" -v b="$last" 'BEGIN { exit !(a > 0.9 && b < 0.8 * a) }' ||
    fail "shock-series: the peak does not fall (step 0 max $first, step 2 max $last)"
expect_fail "shock-series without a pattern" "$DIR/shock.nrrd" --generate shock-series:16:3 "$DIR/shock.nrrd"
expect_fail "steps of a generator that does not vary" "$DIR/sk_0.nrrd" --generate skull:16:3 "$DIR/sk_%d.nrrd"
expect_fail "bad STEPS" "$DIR/b_0.nrrd" --generate shock-series:16:0 "$DIR/b_%d.nrrd"

"$BIN" "$DIR/skull.nrrd" --info >"$DIR/info" || fail "--info"
grep -q '^dims: *24 20 16' "$DIR/info" || fail "--info dims"
grep -q '^histogram' "$DIR/info" || fail "--info histogram"
[ "$(grep -c '^  \[' "$DIR/info")" -eq 10 ] || fail "--info has not 10 bins"

"$BIN" --generate hipip:12 "$DIR/h.nrrd" --detached --type float >/dev/null || fail "detached"
[ -f "$DIR/h.raw" ] || fail "detached data h.raw missing"
grep -aq '^data file: \(\./\)\{0,1\}h.raw$' "$DIR/h.nrrd" || fail "detached header does not name h.raw"
[ "$(wc -c <"$DIR/h.raw")" -eq $((12 * 12 * 12 * 4)) ] || fail "h.raw size"

"$BIN" "$DIR/skull.nrrd" "$DIR/crop.nrrd" --crop 2,2,2,22,12,10 --permute 2,0,1 --flip y \
    --resample 16,10,10 --type uint16 >/dev/null || fail "convert with operations"
"$BIN" "$DIR/crop.nrrd" --info >"$DIR/info2" || fail "--info of the converted file"
grep -q '^dims: *16 10 10' "$DIR/info2" || fail "converted dims: $(grep dims "$DIR/info2")"
grep -q '^type: *uint16' "$DIR/info2" || fail "converted type"

# Orientation: an LPS NRRD with a flipped y axis keeps its world positions
# and space; an oblique one is refused, naming --oblique, until it is given.
nrrd_with() { # NAME FIELDS: 4x3x2 uint8 voxels 0..23
    printf 'NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 3 2\n%b\n' "$2" >"$DIR/$1"
    printf "$(printf '\\%03o' $(seq 0 23))" >>"$DIR/$1"
}
nrrd_with lps.nrrd 'space: left-posterior-superior\nspace directions: (2,0,0) (0,-1,0) (0,0,1)\nspace origin: (1,2,3)\nencoding: raw\n'
"$BIN" "$DIR/lps.nrrd" "$DIR/lps-out.nrrd" >/dev/null || fail "flipped LPS NRRD"
head -c 400 "$DIR/lps-out.nrrd" | grep -aq '^space: left-posterior-superior$' || fail "LPS space line"
head -c 400 "$DIR/lps-out.nrrd" | grep -aq '^space directions: (2,0,0) (0,1,0) (0,0,1)$' ||
    fail "flipped LPS directions"
head -c 400 "$DIR/lps-out.nrrd" | grep -aq '^space origin: (1,0,3)$' || fail "flipped LPS origin"
# Output row y = 0 is the file's row j = 2: voxels 8..11.
[ "$(tail -c 24 "$DIR/lps-out.nrrd" | head -c 4 | od -An -tu1 | tr -s ' ')" = " 8 9 10 11" ] ||
    fail "flipped LPS voxels: $(tail -c 24 "$DIR/lps-out.nrrd" | od -An -tu1)"
nrrd_with tilt.nrrd 'space: right-anterior-superior\nspace directions: (0.8,0.6,0) (-0.6,0.8,0) (0,0,1)\nencoding: raw\n'
expect_fail "oblique refused" "$DIR/tilt-out.nrrd" "$DIR/tilt.nrrd" "$DIR/tilt-out.nrrd"
grep -q 'oblique.*--oblique resample.*--oblique nearest' "$DIR/stderr" || fail "oblique message names --oblique"
expect_fail "bad --oblique" "$DIR/tilt-out.nrrd" "$DIR/tilt.nrrd" "$DIR/tilt-out.nrrd" --oblique rotate
"$BIN" "$DIR/tilt.nrrd" "$DIR/tilt-n.nrrd" --oblique nearest >/dev/null || fail "--oblique nearest"
head -c 400 "$DIR/tilt-n.nrrd" | grep -aq '^sizes: 4 3 2$' || fail "--oblique nearest sizes"
"$BIN" "$DIR/tilt.nrrd" "$DIR/tilt-r.nrrd" --oblique resample >/dev/null || fail "--oblique resample"
head -c 400 "$DIR/tilt-r.nrrd" | grep -aq '^space: right-anterior-superior$' || fail "resample space"
# Voxel centres span x -1.2..2.4, y 0..3.4 (the rotated box), at spacing 1.
head -c 400 "$DIR/tilt-r.nrrd" | grep -aq '^sizes: 5 5 2$' || fail "--oblique resample sizes"
head -c 400 "$DIR/tilt-r.nrrd" | grep -aq '^space origin: (-1.2,0,0)$' || fail "resample origin"

head -c 64 /dev/zero >"$DIR/zeros.raw"
"$BIN" "$DIR/zeros.raw" "$DIR/zeros.nrrd" --dims 4,4,4 --type uint8 >/dev/null || fail "raw input"
[ -f "$DIR/zeros.nrrd" ] || fail "raw output missing"

# An OpenDX grid (z fastest) read by content and converted.
{
    printf '# APBS\nobject 1 class gridpositions counts 2 1 3\norigin 1 2 3\n'
    printf 'delta 0.5 0 0\ndelta 0 1 0\ndelta 0 0 2\n'
    printf 'object 3 class array type double rank 0 items 6 data follows\n1 2 3\n4 5 6\n'
} >"$DIR/grid.dx"
"$BIN" "$DIR/grid.dx" --info >"$DIR/info3" || fail "--info of a .dx grid"
grep -q '^dims: *2 1 3' "$DIR/info3" || fail "dx dims: $(grep dims "$DIR/info3")"
grep -q '^spacing: *0.5 1 2' "$DIR/info3" || fail "dx spacing: $(grep spacing "$DIR/info3")"

# Failures.
expect_fail "missing input" "$DIR/m.nrrd" "$DIR/does-not-exist.nii.gz" "$DIR/m.nrrd"
size=$(wc -c <"$DIR/skull.nrrd")
head -c $((size - 100)) "$DIR/skull.nrrd" >"$DIR/short.nrrd"
expect_fail "truncated NRRD" "$DIR/t.nrrd" "$DIR/short.nrrd" "$DIR/t.nrrd"
printf 'NRRD0004\ntype: uint8\ndimension: 3\nsizes: 8 8 8\nencoding: gzip\n\n' >"$DIR/gz.nrrd"
head -c 512 /dev/zero | gzip -c | head -c 20 >>"$DIR/gz.nrrd"
expect_fail "gzip stream ends early" "$DIR/g.nrrd" "$DIR/gz.nrrd" "$DIR/g.nrrd"
expect_fail "raw size lies" "$DIR/z.nrrd" "$DIR/zeros.raw" "$DIR/z.nrrd" --dims 4,4,5 --type uint8
printf '# vtk DataFile Version 3.0\nbits\nASCII\nDATASET STRUCTURED_POINTS\nDIMENSIONS 2 2 2\nPOINT_DATA 8\nSCALARS v bit 1\nLOOKUP_TABLE default\n0 1 0 1 0 1 0 1\n' >"$DIR/bit.vtk"
expect_fail "unsupported type" "$DIR/u.nrrd" "$DIR/bit.vtk" "$DIR/u.nrrd"
expect_fail "bad option" "$DIR/b.nrrd" "$DIR/skull.nrrd" "$DIR/b.nrrd" --crop 1,2
expect_fail "crop outside" "$DIR/c.nrrd" "$DIR/skull.nrrd" "$DIR/c.nrrd" --crop 0,0,0,99,4,4
expect_fail "missing folder" "$DIR/no/such/o.nrrd" "$DIR/skull.nrrd" "$DIR/no/such/o.nrrd"
mkdir -p "$DIR/dicom"
expect_fail "DICOM folder" "$DIR/d.nrrd" "$DIR/dicom" "$DIR/d.nrrd"
grep -q "dcm2niix -z y -f volume -o . $DIR/dicom" "$DIR/stderr" || fail "DICOM: no dcm2niix command"
expect_fail "--volume of a 3-D NRRD" "$DIR/v.nrrd" "$DIR/skull.nrrd" "$DIR/v.nrrd" --volume 1

# A TIFF stack and a sheared cube grid (the fuzzers' seeds): converted, with
# the notes on stderr after success; refused with one line and no note.
CORPUS=tests/fuzz/corpus
"$BIN" "$CORPUS/convert_tiff/f32-tiled-deflate-ome.tif" "$DIR/ome.nrrd" >/dev/null \
    2>"$DIR/stderr" || fail "OME-TIFF: $(cat "$DIR/stderr")"
head -c 400 "$DIR/ome.nrrd" | grep -aq '^space directions: (0.5,0,0) (0,0.5,0) (0,0,1.5)$' ||
    fail "OME-TIFF spacing"
grep -q '^ivr-convert: note: TIFF stack of 2 pages from 1 file; spacing 0.5,0.5,1.5: from the OME-XML' \
    "$DIR/stderr" || fail "OME-TIFF note: $(cat "$DIR/stderr")"
"$BIN" "$CORPUS/convert_cube/sheared.cube" "$DIR/hex.nrrd" >/dev/null 2>"$DIR/stderr" ||
    fail "sheared cube: $(cat "$DIR/stderr")"
grep -q '^ivr-convert: note: .*off perpendicular (a sheared grid): resampled' "$DIR/stderr" ||
    fail "sheared cube note: $(cat "$DIR/stderr")"
expect_fail "sheared cube, --oblique refuse" "$DIR/hex-r.nrrd" "$CORPUS/convert_cube/sheared.cube" \
    "$DIR/hex-r.nrrd" --oblique refuse
expect_fail "RGB TIFF" "$DIR/rgb.nrrd" "$CORPUS/convert_tiff/bad-rgb.tif" "$DIR/rgb.nrrd"

# HDF5 -> NRRD by ivr's own header and reader (the files of
# tests/mpi/hdf5_volume.py): a chunked big-endian float dataset and volume 2
# of a 4-D uint8 one give the voxels, type, spacing and origin of the same
# data written as NRRD; a 4-D dataset without --volume is refused.
H5MAKE="/usr/bin/python3 tests/mpi/hdf5_volume.py"
same_nrrd() { # GOT WANT: equal voxels (as numbers), sizes, spacing and origin
    /usr/bin/python3 - "$1" "$2" <<'PYEOF'
import re, sys
import numpy as np
TYPES = {"float": "f4", "uchar": "u1", "unsigned char": "u1"}
def load(path):
    raw = open(path, "rb").read()
    head, data = raw.split(b"\n\n", 1)
    f = dict(l.split(": ", 1) for l in head.decode().splitlines()[1:] if ": " in l)
    end = "<" if f.get("endian", "little") == "little" else ">"
    nums = lambda k: [float(v) for v in re.findall(r"[-0-9.e]+", f[k])]
    return (np.frombuffer(data, end + TYPES[f["type"]]), f["type"] == "float", f["sizes"],
            nums("space directions"), nums("space origin"))
a, b = load(sys.argv[1]), load(sys.argv[2])
ok = a[1] == b[1] and a[2] == b[2] and a[3] == b[3] and a[4] == b[4] and np.array_equal(a[0], b[0])
sys.exit(0 if ok else 1)
PYEOF
}
$H5MAKE pair "$DIR/h.h5" "$DIR/h-ref.nrrd" float32 chunked big attrs
$H5MAKE pair "$DIR/u.h5" "$DIR/u-ref.nrrd" uint8 contiguous little attrs
$H5MAKE four "$DIR/four.h5"
"$BIN" "$DIR/h.h5:/fields/density" "$DIR/h.nrrd" >/dev/null 2>"$DIR/stderr" ||
    fail "HDF5 -> NRRD: $(cat "$DIR/stderr")"
same_nrrd "$DIR/h.nrrd" "$DIR/h-ref.nrrd" || fail "HDF5 -> NRRD: not the dataset's voxels and geometry"
"$BIN" "$DIR/four.h5:/fields/density" "$DIR/k.nrrd" --volume 2 >/dev/null 2>"$DIR/stderr" ||
    fail "4-D HDF5 --volume 2: $(cat "$DIR/stderr")"
same_nrrd "$DIR/k.nrrd" "$DIR/u-ref.nrrd" || fail "4-D HDF5 --volume 2: not volume 2's voxels"
expect_fail "4-D HDF5 without --volume" "$DIR/k4.nrrd" "$DIR/four.h5:/fields/density" "$DIR/k4.nrrd"
grep -q 'is 4-D (4x23x29x37): .*--volume K (0 <= K < 4)' "$DIR/stderr" || fail "4-D HDF5: message"

# A failed conversion keeps an existing output intact.
cp "$DIR/skull.nrrd" "$DIR/keep.nrrd"
"$BIN" "$DIR/short.nrrd" "$DIR/keep.nrrd" 2>/dev/null && fail "truncated input accepted"
cmp -s "$DIR/skull.nrrd" "$DIR/keep.nrrd" || fail "existing output was changed by a failure"

if [ "$fails" -ne 0 ]; then
    echo "$fails failure(s)"
    exit 1
fi
echo "convert_cli: all checks passed"
