# Shared by the MPI test scripts (sourced, after setting NAME): the build
# under test, a fresh scratch folder named after the script, mpirun over
# shared memory with oversubscription, and the helpers every script uses.
# Needs $IVR_BUILD and $IVR_TMP as tests/run-tests.sh sets them.
B=${IVR_BUILD:-build/opt}
T=${IVR_TMP:-/tmp}/${NAME:?set NAME before sourcing tests/lib/mpi.sh}
rm -rf "$T" && mkdir -p "$T"
IVR="$B/ivr"
CMP="$B/ivr-compare"
MPI="mpirun --oversubscribe --mca btl self,vader"
fail() { echo "FAIL: $*"; exit 1; }
. tests/lib/sample.sh
json() { # FILE EXPRESSION (python, the JSON object is s)
    python3 -c "import json,sys; s=json.load(open(sys.argv[1])); print($2)" "$1"
}
# refuses SECONDS LOG COMMAND...: the command must fail on its own, within
# SECONDS: exit 0 is an acceptance and timeout's 124 (or 137 after its KILL)
# a hang, and both fail the test. Leaves the exit status in $status.
refuses() {
    limit=$1 log=$2
    shift 2
    status=0
    timeout "$limit" "$@" > "$log" 2>&1 || status=$?
    [ "$status" -ne 0 ] || { cat "$log"; fail "accepted: $*"; }
    case $status in 124 | 137) cat "$log"; fail "hung (no exit within $limit s): $*" ;; esac
}
