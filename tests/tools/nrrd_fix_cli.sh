#!/bin/sh
# The fix commands ivr prints for NRRDs it refuses run as printed: for a
# flipped, permuted, left-handed, oblique, negatively spaced, gzip and int8
# NRRD (one of them under a folder and a name with blanks and a quote), and
# for an OpenDX, a MetaImage and a legacy VTK file, ivr
# refuses the file, the `ivr-convert ...` command from its message is run
# verbatim by a shell in the same folder, and ivr renders the result.
set -u
BUILD=$(cd "${IVR_BUILD:-build/opt}" && pwd)
DIR=${IVR_TMP:-/tmp}/nrrd-fix
rm -rf "$DIR" && mkdir -p "$DIR/with blank"
fails=0
fail() {
    echo "FAIL: $*"
    fails=$((fails + 1))
}
render() { # volume png: ivr on one rank, small image
    timeout 120 mpirun --oversubscribe -np 1 "$BUILD/ivr" "$1" --size 32x24 -o "$2"
}

# Voxel (i,j,k) of the 12x10x8 test volume holds (i + 12j + 120k) % 200.
python3 -c "import sys; sys.stdout.buffer.write(bytes(i % 200 for i in range(960)))" \
    >"$DIR/voxels.raw" || fail "python3"
# mk NAME FIELDS [ENCODED-DATA]: an attached NRRD of the test volume
mk() {
    printf 'NRRD0004\ndimension: 3\nsizes: 12 10 8\n%b\n' "$2" >"$1"
    cat "${3:-$DIR/voxels.raw}" >>"$1"
}
gzip -c "$DIR/voxels.raw" >"$DIR/voxels.gz"
cd "$DIR" || exit 1
mk flipped.nrrd 'type: uint8\nspace: left-posterior-superior\nspace directions: (1,0,0) (0,-1.5,0) (0,0,2)\nspace origin: (0,0,0)\nencoding: raw\n'
mk permuted.nrrd 'type: uint8\nspace: right-anterior-superior\nspace directions: (0,1,0) (0,0,1) (-1,0,0)\nencoding: raw\n'
mk las.nrrd 'type: uint8\nspace: left-anterior-superior\nspace directions: (1,0,0) (0,1,0) (0,0,1)\nencoding: raw\n'
mk oblique.nrrd 'type: uint8\nspace dimension: 3\nspace directions: (0.8,0.6,0) (-0.6,0.8,0) (0,0,1)\nencoding: raw\n'
mk negspacing.nhdr 'type: uint8\nspacings: 1 -1 1\nencoding: raw\n'
mk gzip.nrrd 'type: uint8\nencoding: gzip\n' "$DIR/voxels.gz"
mk int8.nrrd 'type: int8\nencoding: raw\n'
mk "with blank/it's flipped.nrrd" 'type: uint8\nspace dimension: 3\nspace directions: (-1,0,0) (0,1,0) (0,0,1)\nencoding: raw\n'

for f in flipped.nrrd permuted.nrrd las.nrrd oblique.nrrd negspacing.nhdr gzip.nrrd int8.nrrd \
    "with blank/it's flipped.nrrd"; do
    if render "$f" refused.png >out.log 2>&1; then
        fail "$f: ivr accepted it"
        continue
    fi
    [ ! -e refused.png ] || fail "$f: ivr left refused.png"
    cmd=$(sed -n 's/.*`\(ivr-convert [^`]*\)`.*/\1/p' out.log | head -n 1)
    if [ -z "$cmd" ]; then
        fail "$f: no ivr-convert command in: $(cat out.log)"
        continue
    fi
    if ! PATH="$BUILD:$PATH" sh -c "$cmd" >convert.log 2>&1; then
        fail "$f: the printed command failed: $cmd: $(cat convert.log)"
        continue
    fi
    fixed=$(sh -c "set -- $cmd; printf %s \"\$3\"")
    [ "$fixed" = "${f%.*}-ivr.nrrd" ] || fail "$f: command writes '$fixed'"
    if render "$fixed" fixed.png >render.log 2>&1 && [ -s fixed.png ]; then
        echo "ok ($f): $cmd"
    else
        fail "$f: ivr cannot render $fixed: $(cat render.log)"
    fi
    rm -f fixed.png
done

# Other formats get the ivr-convert command that converts them, which runs
# as printed too: an OpenDX grid, a MetaImage and a legacy VTK file.
python3 - <<'PY' || fail "writing the foreign volumes"
vals = [i % 200 for i in range(960)]
with open("grid.dx", "w") as f:
    f.write("object 1 class gridpositions counts 8 10 12\norigin 0 0 0\n")
    f.write("delta 1 0 0\ndelta 0 1 0\ndelta 0 0 1\n")
    f.write("object 2 class gridconnections counts 8 10 12\n")
    f.write("object 3 class array type double rank 0 items 960 data follows\n")
    f.write("\n".join(str(v) for v in vals) + "\n")
with open("scan.mha", "wb") as f:
    f.write(b"ObjectType = Image\nNDims = 3\nDimSize = 12 10 8\nElementType = MET_UCHAR\n")
    f.write(b"ElementDataFile = LOCAL\n" + bytes(vals))
with open("legacy.vtk", "wb") as f:
    f.write(b"# vtk DataFile Version 3.0\nt\nBINARY\nDATASET STRUCTURED_POINTS\n")
    f.write(b"DIMENSIONS 12 10 8\nSPACING 1 1 1\nORIGIN 0 0 0\nPOINT_DATA 960\n")
    f.write(b"SCALARS v unsigned_char 1\nLOOKUP_TABLE default\n" + bytes(vals))
PY
for f in grid.dx scan.mha legacy.vtk; do
    if render "$f" refused.png >out.log 2>&1; then
        fail "$f: ivr accepted it"
        continue
    fi
    cmd=$(sed -n 's/.*`\(ivr-convert [^`]*\)`.*/\1/p' out.log | head -n 1)
    if [ -z "$cmd" ] || ! PATH="$BUILD:$PATH" sh -c "$cmd" >convert.log 2>&1; then
        fail "$f: no working command ($cmd): $(cat out.log convert.log 2>/dev/null)"
        continue
    fi
    if render "${f%.*}.nrrd" fixed.png >render.log 2>&1 && [ -s fixed.png ]; then
        echo "ok ($f): $cmd"
    else
        fail "$f: ivr cannot render ${f%.*}.nrrd: $(cat render.log)"
    fi
    rm -f fixed.png
done

# The reoriented voxels: output (x,y,z) of flipped-ivr.nrrd is file voxel
# (x, 9-y, z), of permuted-ivr.nrrd file voxel (y, z, 7-x).
check_voxels() { # file dims expression-for-the-file-index
    python3 - "$@" <<'PY' || fail "$1: voxels are not where the file puts them"
import sys
path, nx, ny, nz, expr = sys.argv[1], *map(int, sys.argv[2:5]), sys.argv[5]
d = open(path, "rb").read()[-960:]
for z in range(nz):
    for y in range(ny):
        for x in range(nx):
            i, j, k = eval(expr)
            if d[x + nx * (y + ny * z)] != (i + 12 * j + 120 * k) % 200:
                sys.exit(1)
PY
}
check_voxels flipped-ivr.nrrd 12 10 8 "(x, 9 - y, z)"
check_voxels permuted-ivr.nrrd 8 12 10 "(y, z, 7 - x)"
"$BUILD/ivr-convert" flipped-ivr.nrrd --info >info.txt || fail "--info of flipped-ivr.nrrd"
grep -q '^origin: *0 -13.5 0$' info.txt || fail "flipped origin: $(grep origin info.txt)"
grep -q '^spacing: *1 1.5 2$' info.txt || fail "flipped spacing: $(grep spacing info.txt)"
head -c 400 flipped-ivr.nrrd | grep -aq '^space: left-posterior-superior$' || fail "flipped space line"
head -c 400 las-ivr.nrrd | grep -aq '^space: right-anterior-superior$' || fail "LAS is not written as RAS"

if [ "$fails" -ne 0 ]; then
    echo "$fails failure(s)"
    exit 1
fi
echo "nrrd_fix_cli: all checks passed"
