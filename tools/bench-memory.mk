# `make bench-memory`: peak memory per rank against the memory model on 8
# ranks (512^3 at i = 0..3); `make bench-memory-1024`: a 1024^3 uint8
# volume on 8 ranks under --mem-limit 200M (tools/bench-memory.sh; figures
# in docs/memory.md).
.PHONY: bench-memory bench-memory-1024
bench-memory: ivr ivr-convert
	sh tools/bench-memory.sh
bench-memory-1024: ivr ivr-convert
	BENCH_MEMORY_LARGE=1 sh tools/bench-memory.sh
