#!/bin/sh
# Slow sockets cannot lock clients out (tests/serve/slow.py): 40 sockets
# trickling one header byte a second for 15 s; a client with the token
# still gets /info and frames; the server closes them all and logs it.
# Plain sockets to 127.0.0.1 (python3's standard library, no browser).
# Needs $IVR_BUILD and $IVR_TMP; run by tests/run-tests.sh.
set -eu
B=${IVR_BUILD:-build/opt}
T=${IVR_TMP:-/tmp}/serve-slow
rm -rf "$T" && mkdir -p "$T"
python3 tests/mpi/make_volume.py "$T/vol.nrrd" 48 40 36 > /dev/null
exec timeout 120 python3 tests/serve/slow.py --ivr "$B/ivr" --volume "$T/vol.nrrd" --tmp "$T"
