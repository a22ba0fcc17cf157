# `make bench-convert`: ivr-convert's peak memory and throughput against cp
# on a 1024^3 uint8 raw dump and a 512^3 float one (tools/bench-convert.sh;
# figures in docs/benchmarks.md).
.PHONY: bench-convert
bench-convert: ivr-convert
	sh tools/bench-convert.sh
