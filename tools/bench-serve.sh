#!/bin/sh
# Interactive timings of ivr --serve on the Colin27 brain, 2 ranks, in
# headless chromium (tests/serve/browser.py --bench): input event to new
# image drawn, median and 95th percentile, while dragging (reduced-size
# JPEG frames) and at rest (full-size PNG), against the batch frame time of
# the same size. Needs `make all datasets` and chromium, chromium-driver,
# python3-selenium. usage: tools/bench-serve.sh [SIDE] (default 1024)
set -eu
SIDE=${1:-1024}
B=${IVR_BUILD:-build/opt}
T=${IVR_TMP:-build/bench-serve}
mkdir -p "$T"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
export POCL_CACHE_DIR="${POCL_CACHE_DIR:-$(pwd)/build/pocl-cache}"
PY=""
for p in python3 /usr/bin/python3; do
    if "$p" -c "import selenium" >/dev/null 2>&1; then PY=$p && break; fi
done
[ -n "$PY" ] || { echo "bench-serve: needs python3-selenium (sh tools/install-deps.sh)"; exit 1; }
[ -f datasets/mri-brain.nrrd ] || { echo "bench-serve: run make datasets first"; exit 1; }
exec timeout 600 "$PY" tests/serve/browser.py --bench --ivr "$B/ivr" --volume datasets/mri-brain.nrrd \
    --flags datasets/mri-brain.args --size "$SIDE" --tmp "$T"
