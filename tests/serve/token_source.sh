#!/bin/sh
# The token can be given and stays out of the log (tests/serve/token_source.py):
# --serve-token-file and $IVR_SERVE_TOKEN, bad token files refused, a made
# token printed once. Plain HTTP to 127.0.0.1 (python3's standard library,
# no browser). Needs $IVR_BUILD and $IVR_TMP; run by tests/run-tests.sh.
set -eu
B=${IVR_BUILD:-build/opt}
T=${IVR_TMP:-/tmp}/serve-token
rm -rf "$T" && mkdir -p "$T"
python3 tests/mpi/make_volume.py "$T/vol.nrrd" 48 40 36 > /dev/null
exec timeout 150 python3 tests/serve/token_source.py --ivr "$B/ivr" --volume "$T/vol.nrrd" --tmp "$T"
