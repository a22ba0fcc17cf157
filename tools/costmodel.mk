# `make costmodel`: the cost model of one frame (tools/ivr-costmodel,
# docs/paper.md: A cost model of one frame). Calibrates the constants on
# this machine (ping-pong, compositing on 2 ranks, ivr at N = 1 and 2:
# about a minute) unless COSTMODEL_CONSTANTS names a constants file, runs
# ivr for real at COSTMODEL_RANKS (every i) on skull 256^3 at 1024^2
# (about 4 minutes on 2 cores), then prints the constants, predicted
# against measured per stage, the predictions up to 4096 ranks and 4096^2
# and radix-k's published point, with the machine and its load average.
# ivr-bench-pingpong (tools/bench-pingpong.c): a benchmark, not a tool.
COSTMODEL_DIR ?= build/costmodel
COSTMODEL_RANKS ?= 1,2,4,8,12
COSTMODEL_RUNS ?= 2
COSTMODEL_CONSTANTS ?=
COSTMODEL_PYTHON ?= /usr/bin/python3
BENCH_PROGRAMS += build/opt/ivr-bench-pingpong

build/opt/ivr-bench-pingpong: build/opt/tools/bench-pingpong.o
	$(CC) $(OPT_CFLAGS) $^ -o $@
build-normal: build/opt/ivr-bench-pingpong

.PHONY: costmodel
costmodel: ivr ivr-convert build/opt/ivr-bench-composite build/opt/ivr-bench-pingpong
	@mkdir -p $(COSTMODEL_DIR)
	@sh tools/cpu-isa.sh build/opt/ivr; echo "load average at start: $$(cut -d' ' -f1-3 /proc/loadavg)"
	@constants='$(COSTMODEL_CONSTANTS)'; \
	if [ -z "$$constants" ]; then \
	    constants=$(COSTMODEL_DIR)/constants.json; \
	    $(COSTMODEL_PYTHON) tools/ivr-costmodel calibrate --out $$constants || exit 1; \
	fi; \
	$(COSTMODEL_PYTHON) tools/ivr-bench --ranks $(COSTMODEL_RANKS) --datasets skull:256 --sizes 1024 \
	    --shade on --runs $(COSTMODEL_RUNS) --warmup 1 --frames 3 --out $(COSTMODEL_DIR)/validate.csv || exit 1; \
	$(COSTMODEL_PYTHON) tools/ivr-costmodel report --constants $$constants $(COSTMODEL_DIR)/validate.csv \
	    | tee $(COSTMODEL_DIR)/report.md
	@echo "load average at end: $$(cut -d' ' -f1-3 /proc/loadavg)"
