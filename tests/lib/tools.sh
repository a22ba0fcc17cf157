# Shared by the tool test scripts in tests/tools (sourced, after setting
# NAME): the build under test, a fresh scratch folder named NAME, Debian's
# Python (numpy, matplotlib), mpirun allowed as root over shared memory, and
# fail(), which counts failures so that a script reports them all.
BUILD=${IVR_BUILD:-build/opt}
DIR=${IVR_TMP:-/tmp}/${NAME:?set NAME before sourcing tests/lib/tools.sh}
PY=/usr/bin/python3
. tests/lib/sample.sh
rm -rf "$DIR" && mkdir -p "$DIR"
fails=0
fail() {
    echo "FAIL: $*"
    fails=$((fails + 1))
}
if [ "$(id -u)" -eq 0 ]; then
    export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
fi
export OMPI_MCA_btl="${OMPI_MCA_btl:-self,vader}"
