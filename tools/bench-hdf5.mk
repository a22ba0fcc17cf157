# `make bench-hdf5`: the load stage of a 512^3 float volume as NRRD, as
# contiguous HDF5 and as chunked 64^3 + deflate HDF5, on 1, 2, 4 and 8 ranks,
# median of 3 (tools/bench-hdf5.sh; figures in docs/benchmarks.md). Needs
# h5py (python3-h5py) and 2 GiB of scratch. BENCH_HDF5_SIDE=256 for a
# smaller volume on a loaded machine.
BENCH_HDF5_SIDE ?= 512
.PHONY: bench-hdf5
bench-hdf5: ivr
	sh tools/bench-hdf5.sh $(BENCH_HDF5_SIDE)
