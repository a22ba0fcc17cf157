# `make bench-serve`: the browser viewer's interactive timings
# (tools/bench-serve.sh; docs/browser.md) on the brain,
# a 1024 x 1024 view, 2 and then 4 ranks: input to drawn while dragging
# (median, worst, frames/s) and a drag's release to the full frame drawn,
# with the CPU and the load average. About 3 minutes on two cores; needs
# `make datasets` and chromium with selenium (tools/install-deps.sh).
BENCH_SERVE_SIDE ?= 1024
.PHONY: bench-serve
bench-serve: ivr
	sh tools/bench-serve.sh $(BENCH_SERVE_SIDE) 2
	sh tools/bench-serve.sh $(BENCH_SERVE_SIDE) 4
