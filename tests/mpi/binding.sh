#!/bin/sh
# A rank runs on exactly the cores it is bound to, alone on its node or not
# (host/base/node.c): under taskset, mpirun --bind-to core and --map-by
# ppr:1:node:PE=1 a lone rank stays on its one core and runs one PoCL
# thread; only Open MPI's own default binding (nothing asked for) is
# replaced, by the cores mpirun may use (taskset -c 1 mpirun: core 1, not
# the core 0 Open MPI picks). Ranks that share cores share them out:
# min(cores bound, node cores / ranks). --stats names each rank's cores and
# the PoCL threads; a POCL_MAX_PTHREAD_COUNT set by the user stays. The
# same under Slurm (srun -c 1) is in tests/slurm/slurm.sh.
set -eu
NAME=binding
. tests/lib/mpi.sh
unset POCL_MAX_PTHREAD_COUNT
python3 tests/mpi/make_volume.py "$T/vol.nrrd" 24 20 16
cores=$(nproc)
all=$(sed -n "s/^Cpus_allowed_list:[[:space:]]*//p" /proc/self/status) # a cpu list, as ivr writes it
# LAUNCH... -- want "THREADS CORES-OF-RANK-0 CORES-OF-RANK-1 ..."
check() {
    want=$1
    shift
    "$@" "$IVR" "$T/vol.nrrd" --size 16x16 -o "$T/o.png" --stats "$T/s.json" > "$T/run.log" 2>&1 ||
        { cat "$T/run.log"; fail "$*: the run failed"; }
    got=$(json "$T/s.json" "' '.join(['%d..%d' % (s['pocl_threads']['min'], \
s['pocl_threads']['max'])] + s['cores_per_rank'])")
    [ "$got" = "$want" ] || fail "$*: PoCL threads and cores per rank are '$got', want '$want'"
    echo "$*: $got"
}
check "1..1 0" taskset -c 0
check "1..1 0" $MPI -np 1 --bind-to core --cpu-set 0
check "1..1 0" $MPI -np 1 --map-by ppr:1:node:PE=1
if [ "$cores" -ge 2 ]; then
    check "1..1 1" taskset -c 1 $MPI -np 1
    check "$cores..$cores $all" $MPI -np 1 # Open MPI's default: the node
    check "1..1 1 1" taskset -c 1 $MPI -np 2 --bind-to none
    share=$((cores / 2))
    check "$share..$share $all $all" $MPI -np 2 --bind-to none
fi
POCL_MAX_PTHREAD_COUNT=3 check "3..3 0" taskset -c 0
