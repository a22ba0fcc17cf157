#!/bin/sh
# make datasets: builds the test volumes in datasets/ with ivr-convert.
#   mri-brain.nrrd          Colin27 T1 MRI (ch2.nii.gz from Debian's mricron-data,
#                           BSD-3-clause per its copyright file), uint8 with the
#                           0.5-99.5 % percentile window
#   skull-128, hipip-64, marschner-lobb-64, shockwave-128   generated
# Render presets sit beside them: datasets/NAME.args (flags for `ivr --args`,
# paths relative to the file) and datasets/tf/*.tf. Installs mricron-data if
# it is missing (sudo when not root). The volumes are not committed (.gitignore).
set -eu
cd "$(dirname "$0")/.."
CONVERT=${IVR_CONVERT:-./ivr-convert}
TEMPLATE=/usr/share/mricron/templates/ch2.nii.gz
OUT=datasets

if [ ! -x "$CONVERT" ]; then
    echo "install-datasets: $CONVERT is missing (make ivr-convert)" >&2
    exit 1
fi

if [ ! -f "$TEMPLATE" ]; then
    SUDO=""
    [ "$(id -u)" -eq 0 ] || SUDO=sudo
    echo "datasets: installing mricron-data (the Colin27 MRI template)"
    $SUDO apt-get update -q
    $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends mricron-data
fi

mkdir -p "$OUT"
"$CONVERT" "$TEMPLATE" "$OUT/mri-brain.nrrd" --type uint8 --window auto
"$CONVERT" --generate skull:128 "$OUT/skull-128.nrrd"
"$CONVERT" --generate hipip:64 "$OUT/hipip-64.nrrd"
"$CONVERT" --generate marschner-lobb:64 "$OUT/marschner-lobb-64.nrrd"
"$CONVERT" --generate shockwave:128 "$OUT/shockwave-128.nrrd"
echo "datasets: done (render one with: ivr $OUT/NAME.nrrd --args $OUT/NAME.args)"
