# `make bench-library`: the in-situ library's redistribution against a load
# of the same field from NRRD, and the heat mini-app's render share, at 2, 4
# and 8 ranks (tools/bench-library.sh; figures in docs/benchmarks.md).
BENCH_LIBRARY_SIDE ?= 192
.PHONY: bench-library
bench-library: build/opt/ivr examples
	sh tools/bench-library.sh $(BENCH_LIBRARY_SIDE)
