#!/bin/sh
# `make demo`: the Colin27 MRI brain (Debian's mricron-data, converted by
# `make datasets`) rendered by two ranks into demo.png.
set -eu
export OMPI_MCA_btl="${OMPI_MCA_btl:-self,vader}"
if [ "$(id -u)" -eq 0 ]; then
    export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
fi
VOLUME=datasets/mri-brain.nrrd
[ -f "$VOLUME" ] || make datasets
mpirun --oversubscribe -np 2 ./ivr "$VOLUME" --args datasets/mri-brain.args \
    --size 768x768 -o demo.png --verbose
echo "demo: wrote demo.png"
