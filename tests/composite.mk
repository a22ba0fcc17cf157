# Compositing and gathering (host/composite/composite.c, host/output/gather.c).
# Its MPI check, tests/mpi/composite_check.c, is built with every
# tests/mpi/*.c program (MPI_TEST_PROGS in the Makefile).

# The compositing-only benchmark (tools/bench-composite.c): a benchmark, not
# a tool, so it is neither copied to the top folder nor installed. `make
# check` builds it so that it keeps compiling; `make bench-composite` prints
# the machine (tools/cpu-isa.sh), then runs it on BENCH_COMPOSITE_RANKS ranks
# for each BENCH_COMPOSITE_FILL and each strategy (bswap only where the rank
# count is a power of two; auto names the strategy it picked) and prints CSV:
# medians over BENCH_COMPOSITE_FRAMES frames.
BENCH_PROGRAMS += build/opt/ivr-bench-composite
# Binary swap on 8; radix-k rounds 3, 5, 2x3, 7, 2x2x3 on the others, the
# rank counts IceT was measured at on the development machine (README.md).
BENCH_COMPOSITE_RANKS ?= 3 5 6 7 8 12
BENCH_COMPOSITE_FILL ?= 0.5 1.0
BENCH_COMPOSITE_STRATEGIES ?= auto bswap radix-k direct-send
BENCH_COMPOSITE_FRAMES ?= 29
BENCH_MPIRUN ?= OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 \
                mpirun --oversubscribe --bind-to none --mca btl self,vader

build/opt/ivr-bench-composite: build/opt/tools/bench-composite.o build/opt/libivr.a
	$(CC) $(OPT_CFLAGS) $^ $(LINK_LIBS) -o $@
build-normal: build/opt/ivr-bench-composite

.PHONY: bench-composite
bench-composite: build/opt/ivr-bench-composite
	@sh tools/cpu-isa.sh build/opt/ivr; echo "load average: $$(cut -d' ' -f1-3 /proc/loadavg)"; \
	header=--header; \
	for fill in $(BENCH_COMPOSITE_FILL); do \
	    for n in $(BENCH_COMPOSITE_RANKS); do \
	        for c in $(BENCH_COMPOSITE_STRATEGIES); do \
	            [ "$$c" != bswap ] || [ $$((n & (n - 1))) -eq 0 ] || continue; \
	            $(BENCH_MPIRUN) -np $$n $< --fill $$fill --frames $(BENCH_COMPOSITE_FRAMES) \
	                --composite $$c $$header || exit 1; \
	            header=; \
	        done; \
	    done; \
	done; \
	echo "load average: $$(cut -d' ' -f1-3 /proc/loadavg)"
