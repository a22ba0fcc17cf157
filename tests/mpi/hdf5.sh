#!/bin/sh
# HDF5 volumes read in place with parallel HDF5 (docs/formats.md: HDF5):
# datasets made by h5py (tests/mpi/hdf5_volume.py: 37x29x23, an odd size on
# every axis, anisotropic spacing) render bit for bit (cmp of the PNGs) as
# the same data as NRRD, at N = 1 for every type (uint8, uint16, int16,
# float32, float64), layout (contiguous, chunked 8^3 + deflate), byte order
# and geometry source (the dataset's spacing/origin attributes, VTKHDF
# ImageData, none), and at N = 3 (i = 0), 4 (i = 1) and 8 (i = 0 and 3) for
# a chunked big-endian float and a contiguous uint8 dataset. --stats names
# the source. A series over files and one over datasets of one file give the
# NRRD series' frames (all three with --spacing); --spacing and --origin
# give a dataset without geometry the image of the attributes'. Bad inputs
# are refused on every rank with a message naming the file and dataset, no
# image written. 20 s of CPU (100 s of wall
# time on two cores under a load average of 10). Under AddressSanitizer
# (build/asan) a sample: three datasets at N = 1, N = 3 (i 0) and 8 (i 3),
# the series over datasets, every bad input.
# Needs $IVR_BUILD and $IVR_TMP; run by tests/run-tests.sh.
set -eu
NAME=hdf5
. tests/lib/mpi.sh
PY=/usr/bin/python3
MAKE="$PY tests/mpi/hdf5_volume.py"
COMMON="--size 96x96 --ert 1 --view 30,20"
QUICK=0
! sampled || QUICK=1 # the ASan sample (tests/lib/sample.sh)

run_ivr() { # N OUT VOLUME args...: ivr on N ranks; fails the test if ivr does
    n=$1 out=$2 vol=$3
    shift 3
    timeout 120 $MPI -np "$n" "$IVR" "$vol" $COMMON -o "$out" "$@" > "$out.log" 2>&1 ||
        { cat "$out.log"; fail "ivr -np $n $vol $*"; }
}
same() { # N ARGS H5 NRRD WHAT: the two images must be byte for byte equal, and the
    # value-range scans (each rank reads its share with the serial reader) agree
    run_ivr "$1" "$T/n.png" "$4" $2 --stats "$T/n.json"
    run_ivr "$1" "$T/h.png" "$3" $2 --stats "$T/s.json"
    cmp -s "$T/h.png" "$T/n.png" || fail "$5 at -np $1 $2: the HDF5 image differs from the NRRD one"
    r="s['volume']['value_range']"
    [ "$(json "$T/s.json" "$r")" = "$(json "$T/n.json" "$r")" ] ||
        fail "$5 at -np $1 $2: value range $(json "$T/s.json" "$r"), NRRD's $(json "$T/n.json" "$r")"
}
lit() { $PY -c "
import sys; sys.path.insert(0, 'tests/lib'); from png_pixels import rgb_rows
w, h, rows = rgb_rows(sys.argv[1]); print(sum(1 for r in rows for p in r if any(p)))" "$1"; }

# Every type, layout, byte order and geometry source at N = 1.
for c in "uint8 contiguous little attrs" "uint16 chunked little attrs" \
    "int16 chunked big attrs" "float32 chunked big attrs" "float64 contiguous big none" \
    "float32 chunked little vtkhdf"; do
    set -- $c
    case "$QUICK $1 $2" in "1 uint16 chunked" | "1 int16 chunked" | "1 float64 contiguous") continue ;; esac
    v="$T/$1_$2_$3_$4"
    $MAKE pair "$v.h5" "$v.nrrd" "$@"
    dset=":/fields/density"
    [ "$4" != vtkhdf ] || dset="" # the file's only 3-D dataset
    same 1 "-i 0" "$v.h5$dset" "$v.nrrd" "$c"
    cp "$T/h.png" "$v.png" && cp "$T/s.json" "$v.json"
done
echo "hdf5: the types, layouts, orders and geometries at N = 1 equal NRRD"
[ "$(lit "$T/h.png")" -gt 1000 ] || fail "the image is almost empty: the comparisons prove little"
# The geometry is read: the VTKHDF file's image is not the unit-spacing one.
[ "$QUICK" = 1 ] || ! cmp -s "$T/float64_contiguous_big_none.png" "$T/float32_chunked_little_vtkhdf.png" ||
    fail "VTKHDF spacing and origin make no difference"
# --spacing and --origin give the dataset without geometry the attributes'
# (float64 holds the float32 values exactly): the same image.
if [ "$QUICK" = 0 ]; then
    run_ivr 1 "$T/g.png" "$T/float64_contiguous_big_none.h5:/fields/density" -i 0 \
        --spacing 0.5,1,2 --origin -3,1,2.5
    cmp -s "$T/g.png" "$T/float32_chunked_big_attrs.png" ||
        fail "--spacing 0.5,1,2 --origin -3,1,2.5: not the image of the attributes' geometry"
    # --volume 2 of a 4-D dataset (chunked 1x8x8x8) is the 3-D file's field.
    $MAKE four "$T/four4.h5"
    run_ivr 1 "$T/k.png" "$T/four4.h5:/fields/density" -i 0 --volume 2 --stats "$T/k.json"
    cmp -s "$T/k.png" "$T/uint8_contiguous_little_attrs.png" ||
        fail "--volume 2 of a 4-D dataset: not the image of the same field as a 3-D dataset"
    src=$(json "$T/k.json" "s['volume']['source']")
    case $src in "HDF5 dataset /fields/density volume 2 of 4 (--volume): chunked 1x8x8x8 (k,z,y,x)"*) ;;
    *) fail "--stats source of volume 2: $src" ;; esac
fi
src=$(json "$T/float32_chunked_big_attrs.json" "s['volume']['source']")
case $src in "HDF5 dataset /fields/density: chunked 8x8x8 (z,y,x), deflate"*"float32 big-endian"*"C order (z slowest"*"from attributes") ;;
*) fail "--stats source: $src" ;; esac

# More ranks, the group exchange and the filters.
F="$T/float32_chunked_big_attrs"
CONFIGS="3:0 4:1 8:0 8:3" # N:i
[ "$QUICK" = 0 ] || CONFIGS="3:0 8:3"
for cfg in $CONFIGS; do
    same "${cfg%%:*}" "-i ${cfg#*:}" "$F.h5:/fields/density" "$F.nrrd" "chunked big-endian float32"
done
U="$T/uint8_contiguous_little_attrs"
[ "$QUICK" = 1 ] || same 8 "-i 3" "$U.h5:/fields/density" "$U.nrrd" "contiguous uint8"
echo "hdf5: N:i = $CONFIGS equal NRRD"

# Time series: over files, and over datasets of one file.
$MAKE series "$T/run_%04d.h5" 3
$MAKE steps "$T/steps.h5" 3
$MAKE nrrd-series "$T/run_%04d.nrrd" 3
# --spacing over every step (a step without it would differ from the first).
G="--spacing 0.5,1,2"
run_ivr 2 "$T/fn.png" "$T/run_%04d.nrrd" --steps 0:2 --tf grey $G
[ "$QUICK" = 1 ] || run_ivr 2 "$T/ff.png" "$T/run_%04d.h5:/density" --steps 0:2 --tf grey $G
run_ivr 2 "$T/fd.png" "$T/steps.h5:/step_%04d/density" --steps 0:2 --tf grey $G
for k in 0000 0001 0002; do
    [ "$QUICK" = 1 ] || cmp -s "$T/fn_$k.png" "$T/ff_$k.png" || fail "series over files: frame $k differs from NRRD's"
    cmp -s "$T/fn_$k.png" "$T/fd_$k.png" || fail "series over datasets: frame $k differs from NRRD's"
done
! cmp -s "$T/fn_0000.png" "$T/fn_0002.png" || fail "the series' steps do not differ"
echo "hdf5: series over files and over datasets equal NRRD's frames"

# Bad inputs: one message naming the file (and dataset), every rank ends,
# no image.
# Every rank reads the header, so N = 2 for three of them shows every rank
# ending; the others run one process (faster).
refused() { # VOLUME MESSAGE [N [FLAGS...]]
    vol=$1 msg=$2 n=${3:-1}
    shift 2
    [ $# -eq 0 ] || shift
    rm -f "$T/bad.png"
    refuses 60 "$T/bad.log" $MPI -np "$n" "$IVR" "$vol" --size 32x32 -o "$T/bad.png" "$@"
    grep -qF "$msg" "$T/bad.log" || { cat "$T/bad.log"; fail "$vol $*: no message '$msg'"; }
    [ ! -e "$T/bad.png" ] || fail "$vol $*: refused but wrote an image"
}
for k in flat four int32 lzf two spacing truncated damaged; do $MAKE bad "$k" "$T/$k.h5"; done
echo "not HDF5" > "$T/text.h5"
refused "$T/none.h5" "$T/none.h5: cannot open HDF5 file: No such file"
refused "$T/text.h5" "$T/text.h5: not an HDF5 file"
refused "$U.h5:/fields/nope" "$U.h5: no dataset /fields/nope in the file" 2
refused "$U.h5:/fields" "$U.h5: no dataset /fields in the file (it is a group)"
refused "$T/flat.h5:/density" "$T/flat.h5: dataset /density is 2-D (29x37): ivr renders 3-D"
refused "$T/four.h5:/density" "$T/four.h5: dataset /density is 4-D (2x23x29x37): ivr renders one 3-D volume of it; pick one of its first axis with --volume K (0 <= K < 2)" 2
[ "$QUICK" = 1 ] || refused "$T/four4.h5:/fields/density" \
    "$T/four4.h5: dataset /fields/density is 4-D (4x23x29x37): --volume 4 is outside 0 .. 3" 1 --volume 4
[ "$QUICK" = 1 ] || refused "$U.h5:/fields/density" \
    "$U.h5: dataset /fields/density is 3-D (23x29x37), one volume: --volume 0 is for 4-D" 1 --volume 0
refused "$T/int32.h5:/density" "$T/int32.h5: dataset /density: unsupported type (signed integer"
refused "$T/lzf.h5:/density" "$T/lzf.h5: dataset /density needs HDF5 filter 32000"
refused "$T/two.h5" "$T/two.h5: holds 2 3-D datasets (/a, /b): name one as"
refused "$T/spacing.h5:/density" "$T/spacing.h5: dataset /density: attributes spacing"
refused "$T/truncated.h5:/density" "$T/truncated.h5: " 2
grep -q "truncated file: eof = " "$T/bad.log" || { cat "$T/bad.log"; fail "a truncated file is not called so"; }
refused "$T/damaged.h5:/density" "$T/damaged.h5: dataset /density: read failed (file truncated or damaged?): inflate() failed" 3
echo "hdf5: bad inputs refused with their message, nothing written"
rm -rf "$T"
