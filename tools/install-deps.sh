#!/bin/sh
# Installs, from Debian's packages, whatever ivr needs that is missing.
# Uses sudo when not root. Safe to run again: installed packages are skipped.
set -eu
PKGS="build-essential pkg-config make
pocl-opencl-icd opencl-headers ocl-icd-opencl-dev clinfo
openmpi-bin libopenmpi-dev
libpng-dev zlib1g-dev libcmocka-dev libteem-dev libcjson-dev libnifti2-dev
clang libclang-rt-14-dev clang-format
python3 python3-matplotlib python3-numpy"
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
