#!/bin/sh
# Installs, from Debian's packages, whatever ivr needs that is missing.
# Uses sudo when not root. Safe to run again: installed packages are skipped.
# chromium, chromium-driver and python3-selenium are for the browser test
# (tests/serve) only; ffmpeg for movies (-o NAME.mp4), which tests/mpi/series.sh
# encodes for real. python3-vtk9 writes .vti files with VTK's own writer for
# tests/tools/vti_vtk.sh (which skips, saying so, without it); slurm-wlm and
# munge for the Slurm test (tests/slurm), which starts its own one-node Slurm.
# libtiff-dev: ivr-convert's TIFF stacks (tools/convert/read_tiff.c).
# python3-mpi4py (with python3-numpy): the Python layer over libivr (python/ivr,
# docs/library.md), its example and tests/python.
# libhdf5-openmpi-dev is parallel HDF5 (Open MPI's build): ivr reads HDF5
# datasets in place with it; python3-h5py writes the HDF5 files of
# tests/mpi/hdf5.sh.
set -eu
PKGS="build-essential pkg-config make
pocl-opencl-icd opencl-headers ocl-icd-opencl-dev clinfo
openmpi-bin libopenmpi-dev
libpng-dev zlib1g-dev libcmocka-dev libteem-dev libcjson-dev libnifti2-dev
libtiff-dev
libmicrohttpd-dev libjpeg62-turbo-dev
libhdf5-openmpi-dev python3-h5py
clang libclang-rt-14-dev clang-format
python3 python3-matplotlib python3-numpy python3-mpi4py
chromium chromium-driver python3-selenium ffmpeg
python3-vtk9
slurm-wlm munge"
missing=""
for p in $PKGS; do
    dpkg -s "$p" >/dev/null 2>&1 || missing="$missing $p"
done
if [ -z "$missing" ]; then
    echo "deps: everything is installed"
    exit 0
fi
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO=sudo
echo "deps: installing$missing"
$SUDO apt-get update -q
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends $missing
