#!/bin/sh
# Every served frame costs a bounded amount (tests/serve/limits.py): a tiny
# step and a huge size are refused with 422 naming the limit and what would
# fit, no rank aborts, and memory after a large frame returns to what it
# was. Plain HTTP to 127.0.0.1 (python3's standard library, no browser).
# Needs $IVR_BUILD and $IVR_TMP; run by tests/run-tests.sh.
set -eu
B=${IVR_BUILD:-build/opt}
T=${IVR_TMP:-/tmp}/serve-limits
rm -rf "$T" && mkdir -p "$T"
# Under AddressSanitizer freed blocks wait in its quarantine, resident,
# before they go back to the system: none here, so that the memory check
# sees what ivr frees (no effect on other builds).
export ASAN_OPTIONS="${ASAN_OPTIONS:+$ASAN_OPTIONS:}quarantine_size_mb=0"
python3 tests/mpi/make_volume.py "$T/vol.nrrd" 48 40 36 > /dev/null
exec timeout 150 python3 tests/serve/limits.py --ivr "$B/ivr" --volume "$T/vol.nrrd" --tmp "$T"
