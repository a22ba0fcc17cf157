#!/bin/sh
# A long served frame can be stopped (tests/serve/cancel.py): POST /cancel
# and a newer frame each stop a frame of many seconds between two pieces of
# its render on every rank; it is answered 409 {"error": "cancelled"}, the
# newer frame is served, no rank aborts and the server keeps serving; a
# frame rendered in pieces equals the batch image pixel for pixel. Plain
# HTTP to 127.0.0.1 (python3's standard library, no browser). Needs
# $IVR_BUILD and $IVR_TMP; run by tests/run-tests.sh.
set -eu
B=${IVR_BUILD:-build/opt}
T=${IVR_TMP:-/tmp}/serve-cancel
rm -rf "$T" && mkdir -p "$T"
python3 tests/mpi/make_volume.py "$T/vol.nrrd" 48 40 36 > /dev/null
exec timeout 170 python3 tests/serve/cancel.py --ivr "$B/ivr" --compare "$B/ivr-compare" \
    --volume "$T/vol.nrrd" --tmp "$T"
