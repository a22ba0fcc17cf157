# The load stage's MPI check (tests/mpi/load_check.c, run by tests/mpi/load.sh
# with mpirun -np 1, 2, 4, 8). The generic rule build/<variant>/tests/% links
# it against libivr.a; this fragment only makes `make check` build it.
LOAD_CHECK = build/$(1)/tests/mpi/load_check
build-normal: $(call LOAD_CHECK,opt)
build-asan: $(call LOAD_CHECK,asan)
