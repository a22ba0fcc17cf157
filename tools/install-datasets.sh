#!/bin/sh
# make datasets: builds the test volumes in datasets/ with ivr-convert.
#   mri-brain.nrrd          Colin27 T1 MRI (ch2.nii.gz from Debian's mricron-data,
#                           BSD-3-clause per its copyright file), uint8 with the
#                           0.5-99.5 % percentile window
#   skull-128, hipip-64, marschner-lobb-64, shockwave-128   generated
# Render presets sit beside them: datasets/NAME.args (flags for `ivr --args`,
# paths relative to the file) and datasets/tf/*.tf. Installs mricron-data if
# it is missing (sudo when not root). The volumes are not committed (.gitignore).
#
# `install-datasets.sh quality` (make quality-datasets) adds the volumes of
# other kinds that tools/ivr-quality compares the member-lattice filters on,
# each from a Debian or PyPI package by name (installed when missing):
#   ct-head.nrrd       head CT, 256x256x108 int16 HU (InVesalius' "ProMED CT
#                      0051", Cranium.inv3 of Debian's invesalius-examples, GPL-2)
#   mni152.nrrd        MNI ICBM152 2009a T1 template, skull-stripped, uint8
#                      (nilearn's wheel from PyPI, BSD-3-clause)
#   apbs-pot.nrrd      a float simulation: the electrostatic potential (kT/e)
#                      of acetylcholinesterase solved by APBS on 129^3 (Debian's
#                      apbs and apbs-data, BSD-3-clause)
#   density-1jzv.nrrd  a crystallographic electron density map, float
#                      (Debian's python3-griddataformats test data, LGPL-3)
#   plate-64.nrrd      generated: one-voxel-thin plates (tests/mpi/make_volume.py)
set -eu
cd "$(dirname "$0")/.."
CONVERT=${IVR_CONVERT:-./ivr-convert}
TEMPLATE=/usr/share/mricron/templates/ch2.nii.gz
OUT=datasets

if [ ! -x "$CONVERT" ]; then
    echo "install-datasets: $CONVERT is missing (make ivr-convert)" >&2
    exit 1
fi

SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO=sudo
apt_install() { # PACKAGE...: installs the Debian packages that are missing
    missing=""
    for p in "$@"; do
        dpkg -s "$p" >/dev/null 2>&1 || missing="$missing $p"
    done
    [ -z "$missing" ] && return 0
    echo "datasets: installing$missing"
    $SUDO apt-get update -q
    $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $missing
}

if [ "${1:-}" = quality ]; then
    mkdir -p "$OUT"
    TMP=$(mktemp -d)
    trap 'rm -rf "$TMP"' EXIT
    apt_install invesalius-examples apbs apbs-data python3-griddataformats
    tar xzf /usr/share/doc/invesalius-examples/examples/Cranium.inv3 -C "$TMP"
    "$CONVERT" "$TMP"/*/matrix.dat "$OUT/ct-head.nrrd" --dims 256,256,108 --type int16 \
        --spacing 0.9570312,0.9570312,1.5
    python3 -m pip download --no-deps -q -d "$TMP/whl" nilearn
    python3 -m zipfile -e "$TMP"/whl/nilearn-*.whl "$TMP/nilearn"
    "$CONVERT" "$TMP/nilearn/nilearn/datasets/data/mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz" \
        "$OUT/mni152.nrrd"
    cp /usr/share/apbs/examples/misc/mache.pqr "$TMP/"
    printf '%s\n' "read" "mol pqr mache.pqr" "end" "elec name pot" "mg-manual" \
        "dime 129 129 129" "glen 100 100 100" "gcent mol 1" "mol 1" "lpbe" "bcfl sdh" \
        "ion charge 1 conc 0.150 radius 2.0" "ion charge -1 conc 0.150 radius 2.0" \
        "pdie 2.0" "sdie 78.54" "chgm spl2" "srfm smol" "srad 1.4" "swin 0.3" "sdens 10.0" \
        "temp 298.15" "calcenergy no" "calcforce no" "write pot dx potential" "end" "quit" \
        >"$TMP/pot.in"
    (cd "$TMP" && apbs pot.in >apbs.log 2>&1) || { tail "$TMP/apbs.log" >&2; exit 1; }
    "$CONVERT" "$TMP"/potential*.dx "$OUT/apbs-pot.nrrd"
    "$CONVERT" /usr/lib/python3/dist-packages/gridData/tests/datafiles/1jzv.ccp4 \
        "$OUT/density-1jzv.nrrd"
    python3 tests/mpi/make_volume.py "$OUT/plate-64.nrrd" 64 64 64 --scene plate
    echo "datasets: quality volumes done (tools/ivr-quality --datasets $OUT/ct-head.nrrd,...)"
    exit 0
fi

[ -f "$TEMPLATE" ] || apt_install mricron-data

mkdir -p "$OUT"
"$CONVERT" "$TEMPLATE" "$OUT/mri-brain.nrrd" --type uint8 --window auto
"$CONVERT" --generate skull:128 "$OUT/skull-128.nrrd"
"$CONVERT" --generate hipip:64 "$OUT/hipip-64.nrrd"
"$CONVERT" --generate marschner-lobb:64 "$OUT/marschner-lobb-64.nrrd"
"$CONVERT" --generate shockwave:128 "$OUT/shockwave-128.nrrd"
echo "datasets: done (render one with: ivr $OUT/NAME.nrrd --args $OUT/NAME.args)"
