#!/bin/sh
# ivr-convert slab by slab and raw dumps in place (docs/formats.md, "Memory"
# and "Raw dumps in place"), ~25 s (load 4-7; 1 minute under ASan):
# - every streamed conversion (types, byte orders, skips, windows given and
#   automatic, --fill; raw attached and detached, then each format that
#   streams and its cases that do not, HDF5 datasets of every type and
#   layout among them) with 1 and 3 planes a slab writes
#   the bytes, and prints the line, of the whole-volume path
#   (IVR_CONVERT_SLAB_PLANES=0; docs/tests.md);
# - a raw dump to a detached header with no voxel change is named in place:
#   the exact header, the dump's bytes and mtime untouched, no data file
#   written, and ivr renders from it the PNG of a converted copy;
# - a longer dump (one field of several) is read as the block the flags
#   describe, with a note; no output is ever written over an input.
set -u
NAME=convert-stream
. tests/lib/tools.sh
ROOT=$(pwd)
BIN="$ROOT/$BUILD/ivr-convert"
IVR_BIN="$ROOT/$BUILD/ivr"
cd "$DIR" || exit 1

# 20x18x7 voxels: uint8; big-endian float with NaN, infinities, -0 and a
# constant run; big-endian uint16 after 13 bytes with 3 trailing bytes;
# int16, int8, double; a nearly constant float (percentiles equal).
$PY - <<'EOF'
import math, random, struct
random.seed(7)
n = 20 * 18 * 7
open('u8.raw', 'wb').write(bytes(random.randrange(256) for _ in range(n)))
f = [random.gauss(0, 1) for _ in range(n)]
f[:6] = [math.nan, math.inf, -math.inf, -0.0, 0.0, math.nan]
f[100:200] = [0.5] * 100
open('f32.raw', 'wb').write(struct.pack('>%df' % n, *f))
u16 = [random.randrange(65536) for _ in range(n)]
open('u16.raw', 'wb').write(b'\1' * 13 + struct.pack('>%dH' % n, *u16) + b'xyz')
open('i16.raw', 'wb').write(struct.pack('<%dh' % n, *[random.randrange(-3000, 3000) for _ in range(n)]))
open('i8.raw', 'wb').write(struct.pack('<%db' % n, *[random.randrange(-128, 128) for _ in range(n)]))
open('f64.raw', 'wb').write(struct.pack('<%dd' % n, *[random.uniform(-5, 5) for _ in range(n)]))
flat = [2.0] * n
flat[17] = 3.0
open('flat.raw', 'wb').write(struct.pack('<%df' % n, *flat))
# NRRD: attached big-endian uint16 in a RAS space; detached float after a
# byte skip with spacings and axis mins; int16 with a flipped axis (read
# whole: reordered); gzip (read whole).
def nrrd(name, fields, data, attached=True):
    head = 'NRRD0004\ntype: %s\ndimension: 3\nsizes: 20 18 7\n' % fields[0] + fields[1]
    with open(name, 'wb') as f:
        f.write(head.encode() + b'\n' + (data if attached else b''))
nrrd('u16.nrrd', ('uint16', 'space: right-anterior-superior\nspace directions: (2,0,0) (0,1.5,0) (0,0,3)\n'
     'space origin: (1,2,3)\nendian: big\nencoding: raw\n'), struct.pack('>%dH' % n, *u16))
open('f32.dat', 'wb').write(b'\0' * 40 + struct.pack('<%df' % n, *f))
nrrd('f32.nhdr', ('float', 'spacings: 0.5 1 2\naxis mins: 10 20 30\nendian: little\nencoding: raw\n'
     'byte skip: 40\ndata file: f32.dat\n'), b'', False)
nrrd('flip.nrrd', ('int16', 'space: left-posterior-superior\nspace directions: (1,0,0) (0,-1,0) (0,0,1)\n'
     'endian: little\nencoding: raw\n'), open('i16.raw', 'rb').read())
import gzip
nrrd('gz.nrrd', ('uint16', 'endian: big\nencoding: gzip\n'), gzip.compress(struct.pack('>%dH' % n, *u16)))
# MetaImage: .mha big-endian uint16 inside; .mhd float after HeaderSize 40,
# and at the end of its data file (HeaderSize = -1); a flipped matrix and
# a compressed .mha (read whole).
def meta(name, fields, data=b''):
    head = 'ObjectType = Image\nNDims = 3\nDimSize = 20 18 7\n' + fields
    open(name, 'wb').write(head.encode() + data)
meta('u16.mha', 'ElementType = MET_USHORT\nBinaryData = True\nElementByteOrderMSB = True\n'
     'ElementSpacing = 0.5 1 2\nOffset = 1 2 3\nElementDataFile = LOCAL\n', struct.pack('>%dH' % n, *u16))
meta('f32.mhd', 'ElementType = MET_FLOAT\nHeaderSize = 40\nElementDataFile = f32.dat\n')
open('f32end.dat', 'wb').write(b'\7' * 9 + struct.pack('<%df' % n, *f))
meta('f32end.mhd', 'ElementType = MET_FLOAT\nHeaderSize = -1\nElementDataFile = f32end.dat\n')
meta('flip.mha', 'ElementType = MET_SHORT\nTransformMatrix = -1 0 0 0 1 0 0 0 1\nElementDataFile = LOCAL\n',
     open('i16.raw', 'rb').read())
import zlib
meta('z.mha', 'ElementType = MET_USHORT\nCompressedData = True\nElementDataFile = LOCAL\n',
     zlib.compress(struct.pack('<%dH' % n, *u16)))
# NIfTI-1: big-endian int16 with an aligned sform; a 4-D little-endian float
# (--volume 1); scaled values and a flipped sform (read whole).
def nifti(name, e, datatype, bitpix, values, volumes=1, slope=1.0, sx=1.0):
    hdr = bytearray(348)
    struct.pack_into(e + 'i', hdr, 0, 348)
    struct.pack_into(e + '8h', hdr, 40, 4 if volumes > 1 else 3, 20, 18, 7, volumes, 1, 1, 1)
    struct.pack_into(e + 'hh', hdr, 70, datatype, bitpix)
    struct.pack_into(e + '8f', hdr, 76, 1, 2, 1, 3, 1, 0, 0, 0)
    struct.pack_into(e + 'f', hdr, 108, 352.0)
    struct.pack_into(e + 'ff', hdr, 112, slope, 0)
    struct.pack_into(e + 'hh', hdr, 252, 0, 1)
    struct.pack_into(e + '4f', hdr, 280, 2 * sx, 0, 0, 5)
    struct.pack_into(e + '4f', hdr, 296, 0, 1, 0, 6)
    struct.pack_into(e + '4f', hdr, 312, 0, 0, 3, 7)
    hdr[344:348] = b'n+1\0'
    fmt = {4: 'h', 16: 'f'}[datatype]
    open(name, 'wb').write(bytes(hdr) + b'\0' * 4 + struct.pack(e + '%d%s' % (len(values), fmt), *values))
i16 = list(struct.unpack('<%dh' % n, open('i16.raw', 'rb').read()))
nifti('be.nii', '>', 4, 16, i16)
nifti('4d.nii', '<', 16, 32, f + [v * 3 for v in f], volumes=2)
nifti('scaled.nii', '<', 4, 16, i16, slope=2.0)
nifti('flip.nii', '<', 4, 16, i16, sx=-1.0)
# VTK legacy BINARY (big-endian) float with a lookup table line, and ASCII
# (read whole).
def vtk(name, kind, scalars, data):
    head = ('# vtk DataFile Version 3.0\nt\n%s\nDATASET STRUCTURED_POINTS\nDIMENSIONS 20 18 7\n'
            'SPACING 0.5 1 2\nORIGIN 1 2 3\nPOINT_DATA %d\nSCALARS v %s 1\nLOOKUP_TABLE default\n'
            % (kind, n, scalars))
    open(name, 'wb').write(head.encode() + data)
vtk('f32.vtk', 'BINARY', 'float', struct.pack('>%df' % n, *f))
vtk('u16.vtk', 'BINARY', 'unsigned_short', struct.pack('>%dH' % n, *u16))
vtk('ascii.vtk', 'ASCII', 'short', ' '.join(map(str, i16)).encode() + b'\n')
# MRC: little-endian float after a 64-byte extended header, big-endian
# int16 with an origin; columns along z (read whole: reordered), float16
# (read whole).
def mrc(name, e, mode, data, nsymbt=0, axes=(1, 2, 3), n3=(20, 18, 7)):
    h = bytearray(1024)
    struct.pack_into(e + '10i', h, 0, *n3, mode, 0, 0, 0, *n3)
    struct.pack_into(e + '6f', h, 40, 10, 18, 14, 90, 90, 90)
    struct.pack_into(e + '3i', h, 64, *axes)
    struct.pack_into(e + 'i', h, 92, nsymbt)
    struct.pack_into(e + '3f', h, 196, 1, 2, 3)
    h[208:212] = b'MAP '
    open(name, 'wb').write(bytes(h) + b'\0' * nsymbt + data)
mrc('f32.mrc', '<', 2, struct.pack('<%df' % n, *f), nsymbt=64)
mrc('i16.map', '>', 1, struct.pack('>%dh' % n, *i16))
mrc('perm.mrc', '<', 1, struct.pack('<%dh' % n, *i16), axes=(3, 1, 2), n3=(7, 20, 18))
mrc('half.mrc', '<', 12, struct.pack('<%de' % n, *[v / 1000 for v in i16]))
EOF
DIMS="--dims 20,18,7"

# same OUTPUTS ARGS...: the streamed outputs (a.nrrd, and a.nhdr when
# OUTPUTS is "both") equal the whole-volume one, byte for byte, with the
# same stdout, stderr and exit status; 1 plane a slab, and 3 (the last slab
# partial).
same() {
    outs=a.nrrd
    [ "$1" = both ] && outs="a.nrrd a.nhdr"
    shift
    for out in $outs; do
        rm -f w_* s_*
        IVR_CONVERT_SLAB_PLANES=0 "$BIN" "$@" "w_$out" >w.out 2>w.err
        wrc=$?
        sed -i 's/w_a/A/g' w.out w.err
        for p in 1 3; do
            rm -f s_*
            IVR_CONVERT_SLAB_PLANES=$p "$BIN" "$@" "s_$out" >s.out 2>s.err
            src=$?
            sed -i 's/s_a/A/g' s.out s.err
            [ "$wrc" -eq "$src" ] || fail "$* $out, $p planes: exit $src, whole volume $wrc"
            cmp -s w.out s.out || fail "$* $out, $p planes: stdout '$(cat s.out)' vs '$(cat w.out)'"
            cmp -s w.err s.err || fail "$* $out, $p planes: stderr '$(cat s.err)' vs '$(cat w.err)'"
            [ "$wrc" -eq 0 ] || continue
            if [ "$out" = a.nrrd ]; then
                cmp -s w_a.nrrd s_a.nrrd || fail "$* $out, $p planes: the NRRD differs"
            else
                sed 's/w_a/s_a/' w_a.nhdr | cmp -s - s_a.nhdr || fail "$* $out, $p planes: header differs"
                if [ -e w_a.raw ] || [ -e s_a.raw ]; then
                    cmp -s w_a.raw s_a.raw || fail "$* $out, $p planes: the data file differs"
                fi
            fi
        done
    done
}
checks=0
for input in "u8.raw --type uint8" "f32.raw --type float --endian big" \
    "u16.raw --type uint16 --endian big --skip 13" "i16.raw --type int16" "i8.raw --type int8" \
    "f64.raw --type double" "flat.raw --type float"; do
    for extra in "--window 1" "--window auto" "--out-type uint8" "--window 10,200" \
        "--out-type float --window auto" "--fill 0.5 --out-type float" "--fill 7 --out-type uint16" \
        "--out-type uint16" "--out-type int16" "--spacing 1,2,3 --origin 4,5,6 --window auto"; do
        [ "$extra" = "--window 1" ] && extra=""
        # shellcheck disable=SC2086
        same both $input $DIMS $extra
        checks=$((checks + 1))
    done
done
for input in u16.nrrd f32.nhdr flip.nrrd gz.nrrd u16.mha f32.mhd f32end.mhd flip.mha z.mha \
    be.nii 4d.nii scaled.nii flip.nii f32.vtk u16.vtk ascii.vtk \
    f32.mrc i16.map perm.mrc half.mrc; do
    for extra in "--window 1" "--window auto" "--out-type float" "--fill 0.5 --out-type float" \
        "--spacing 1,2,3"; do
        [ "$extra" = "--window 1" ] && extra=""
        # shellcheck disable=SC2086
        same nrrd $input $extra
        checks=$((checks + 1))
    done
done
same nrrd 4d.nii --volume 1 --window auto
checks=$((checks + 1))
# HDF5 datasets (h5py): every type, contiguous and chunked + deflate, big-
# endian, and volume 2 of a 4-D dataset.
for t in uint8 uint16 int16 float32 float64; do
    for l in contiguous chunked; do
        "$PY" "$ROOT/tests/mpi/hdf5_volume.py" pair "h_${t}_$l.h5" /dev/null "$t" "$l" big attrs
        for extra in "--window 1" "--window auto" "--out-type float"; do
            [ "$extra" = "--window 1" ] && extra=""
            # shellcheck disable=SC2086
            same nrrd "h_${t}_$l.h5:/fields/density" $extra
            checks=$((checks + 1))
        done
    done
done
"$PY" "$ROOT/tests/mpi/hdf5_volume.py" four h4.h5
same nrrd h4.h5:/fields/density --volume 2
checks=$((checks + 1))
echo "ok: $checks conversions streamed with 1 and 3 planes a slab equal the whole-volume path"

# A raw dump in place: the header names it (relative to the header's
# folder), with its skip and byte order; the dump is not touched.
touch -d '2020-01-02 03:04:05' u16.raw
cp u16.raw u16.copy
mkdir -p sub/deep
"$BIN" u16.raw sub/deep/dump.nhdr $DIMS --type uint16 --endian big --skip 13 >place.out 2>place.err ||
    fail "in place: $(cat place.err)"
cat >expected.nhdr <<'EOF'
NRRD0004
# Complete NRRD file format specification at:
# http://teem.sourceforge.net/nrrd/format.html
type: unsigned short
dimension: 3
space: 3D-right-handed
sizes: 20 18 7
space directions: (1,0,0) (0,1,0) (0,0,1)
endian: big
encoding: raw
space origin: (0,0,0)
byte skip: 13
data file: ../../u16.raw
EOF
cmp -s expected.nhdr sub/deep/dump.nhdr || fail "in-place header: $(cat sub/deep/dump.nhdr)"
[ ! -e sub/deep/dump.raw ] || fail "in place: a data file was written"
[ "$(ls -a sub/deep | wc -l)" -eq 3 ] || fail "in place: left $(ls -a sub/deep)"
cmp -s u16.raw u16.copy || fail "in place: the dump changed"
[ "$(stat -c %Y u16.raw)" = "$(date -d '2020-01-02 03:04:05' +%s)" ] || fail "in place: the dump's mtime changed"
grep -q 'note: u16.raw has 5043 bytes after skipping 13; reading the first 5040 (20x18x7 uint16), ignoring the 3 after them' place.err ||
    fail "no note on the longer dump: $(cat place.err)"
grep -q 'header only' place.out || fail "in place: summary '$(cat place.out)'"
# --detached with a .nrrd name, --spacing (header only), the dump beside.
"$BIN" u8.raw u8.nrrd $DIMS --type uint8 --detached --spacing 1,1,2 >/dev/null 2>&1 || fail "in place, --detached"
grep -q '^data file: u8.raw$' u8.nrrd || fail "in place beside: $(grep 'data file' u8.nrrd)"
grep -q '^space directions: (1,0,0) (0,1,0) (0,0,2)$' u8.nrrd || fail "in place: --spacing lost"
grep -q '^byte skip\|^endian' u8.nrrd && fail "in place: a skip or byte order for uint8 at 0"
# ivr renders the header in place as it renders a converted copy.
"$BIN" u16.raw copy.nrrd $DIMS --type uint16 --endian big --skip 13 >/dev/null 2>&1 || fail "copy"
"$IVR_BIN" copy.nrrd --size 48x48 -o copy.png >render.log 2>&1 || fail "ivr copy.nrrd: $(cat render.log)"
"$IVR_BIN" sub/deep/dump.nhdr --size 48x48 -o place.png >render.log 2>&1 || fail "ivr dump.nhdr: $(cat render.log)"
cmp -s copy.png place.png || fail "the dump in place renders another image than its copy"
# A change of voxels writes a data file, never over the input.
refuse() { # NAME ARGS...: exit 1, one message, inputs untouched
    what=$1
    shift
    for planes in 0 2; do
        if IVR_CONVERT_SLAB_PLANES=$planes "$BIN" "$@" >r.out 2>r.err; then fail "$what: accepted"; fi
        grep -q "^ivr-convert: .*\(the output is the input\|would be written over the input\)" r.err ||
            fail "$what: message '$(cat r.err)'"
        cmp -s u16.raw u16.copy || fail "$what: the input changed"
        ls -a | grep -q '^\.u16\.' && fail "$what: left a temporary folder"
        echo "ok ($what, planes $planes): $(cat r.err)"
    done
}
refuse "data file over the input" u16.raw u16.nhdr $DIMS --type uint16 --endian big --skip 13 --window auto
refuse "detached data over the input" u16.raw u16.nrrd --detached $DIMS --type uint16 --endian big --skip 13 --out-type float
refuse "output is the input" u16.raw u16.raw $DIMS --type uint16 --endian big --skip 13
ln -s u16.raw link.raw
refuse "output is the input, by a link" u16.raw link.raw $DIMS --type uint16 --endian big --skip 13

if [ "$fails" -ne 0 ]; then
    echo "$fails failure(s)"
    exit 1
fi
echo "convert_stream: all checks passed"
