#!/bin/sh
# ivr --serve in a real browser (headless chromium through selenium): the
# page loads with the token and draws, a drag changes the image, the rank
# tint changes it, the timing panel fills; a served frame equals the batch
# image of the same parameters pixel for pixel; no token gives 403, bad
# requests 4xx while the server keeps answering; POST /quit ends every rank
# with status 0. Exits 77 (skipped) without chromium, chromedriver or
# selenium. Needs $IVR_BUILD and $IVR_TMP; run by tests/run-tests.sh.
set -eu
B=${IVR_BUILD:-build/opt}
T=${IVR_TMP:-/tmp}/serve
rm -rf "$T" && mkdir -p "$T"
missing=""
command -v chromium >/dev/null 2>&1 || missing="$missing chromium"
command -v chromedriver >/dev/null 2>&1 || missing="$missing chromium-driver"
# Debian's python3-selenium is for Debian's python3, which another python3
# earlier in PATH (pyenv, a venv) may hide.
PY=""
for p in python3 /usr/bin/python3; do
    if "$p" -c "import selenium" >/dev/null 2>&1; then PY=$p && break; fi
done
[ -n "$PY" ] || missing="$missing python3-selenium"
if [ -n "$missing" ]; then
    echo "SKIP: the browser test needs$missing (sh tools/install-deps.sh installs them)"
    exit 77
fi
python3 tests/mpi/make_volume.py "$T/vol.nrrd" 48 40 36 > /dev/null
# The whole test is bounded: the driver stops the server itself on failure.
exec timeout 150 "$PY" tests/serve/browser.py --ivr "$B/ivr" --compare "$B/ivr-compare" \
    --volume "$T/vol.nrrd" --tmp "$T"
