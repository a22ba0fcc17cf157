#!/bin/sh
# The server cannot be driven from elsewhere (tests/serve/origin.py):
# foreign Host or Origin gets 403, a form-like POST 415, two Content-Lengths
# 400; the security headers are there. Plain HTTP to 127.0.0.1 (python3's
# standard library, no browser). Needs $IVR_BUILD and $IVR_TMP; run by
# tests/run-tests.sh.
set -eu
B=${IVR_BUILD:-build/opt}
T=${IVR_TMP:-/tmp}/serve-origin
rm -rf "$T" && mkdir -p "$T"
python3 tests/mpi/make_volume.py "$T/vol.nrrd" 48 40 36 > /dev/null
exec timeout 120 python3 tests/serve/origin.py --ivr "$B/ivr" --volume "$T/vol.nrrd" --tmp "$T"
