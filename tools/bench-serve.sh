#!/bin/sh
# Interactive timings of ivr --serve on the Colin27 brain in headless
# chromium (tests/serve/browser.py --bench), a SIDE x SIDE view: input event
# to new image drawn while dragging (reduced-size JPEG frames: median,
# worst, frames/s) and the time from a drag's release to the full frame
# drawn (the refinement's last step), against the batch frame time of the
# same size; the CPU and the load average are printed with them. Needs
# `make all datasets` and chromium, chromium-driver, python3-selenium.
# usage: tools/bench-serve.sh [SIDE [RANKS]] (default 1024 2); `make
# bench-serve` runs 2 and 4 ranks.
set -eu
SIDE=${1:-1024}
RANKS=${2:-2}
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
    --flags datasets/mri-brain.args --size "$SIDE" --ranks "$RANKS" --rest-frames 6 --tmp "$T"
