#!/bin/sh
# VTK XML image data (.vti) as VTK itself writes it (Debian's python3-vtk9,
# vtkXMLImageDataWriter): ASCII, inline base64, appended raw and appended
# base64, uncompressed and zlib with one partial block, several blocks with
# a partial last one and several full ones, UInt32 and UInt64 size headers,
# both byte orders. Each converts with ivr-convert to the exact voxel
# values, spacing and origin; the second array by --array. Exits 77 (a
# skip, saying why) only where vtk cannot be imported.
set -u
NAME=vti-vtk
. tests/lib/tools.sh
BIN=$BUILD/ivr-convert
rc=0
$PY tests/tools/vti_vtk.py write "$DIR" || rc=$?
[ "$rc" -ne 77 ] || exit 77
[ "$rc" -eq 0 ] || { echo "FAIL: writing the .vti files with vtk (exit $rc)"; exit 1; }
count=0
while read -r name; do
    count=$((count + 1))
    if ! "$BIN" "$DIR/$name.vti" "$DIR/$name.nrrd" --type float >"$DIR/$name.log" 2>&1; then
        fail "$name: $(cat "$DIR/$name.log")"
        continue
    fi
    $PY tests/tools/vti_vtk.py check "$DIR/$name.nrrd" density || fail "$name: values"
done <"$DIR/cases"
[ "$count" -ge 20 ] || fail "only $count cases written"
# The Int16 array beside the active scalars, from the VTK default encoding.
for name in appended-base64-zlib-u32-b32768 binary-zlib-u64-b4096; do
    if "$BIN" "$DIR/$name.vti" "$DIR/$name-label.nrrd" --array label --type float >"$DIR/log" 2>&1; then
        $PY tests/tools/vti_vtk.py check "$DIR/$name-label.nrrd" label || fail "$name --array label: values"
    else
        fail "$name --array label: $(cat "$DIR/log")"
    fi
done
[ "$fails" -eq 0 ] || { echo "$fails failure(s)"; exit 1; }
echo "vti-vtk: $count files written by VTK convert exactly"
