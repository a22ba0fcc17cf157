#!/bin/sh
# Rendering on an emulated cluster (tests/cluster/cluster.sh): fake nodes of
# 2 ranks each, TCP between nodes and shared memory within one. The images
# equal the single-node shared-memory runs' within 1/255 (2 nodes x 2 ranks
# at i = 0, 1; 4 x 2 at i = 0, 1, 2), which also proves the MPI-IO brick
# reads across nodes (every rank reads its own bricks of the one file), and
# a chunked HDF5 dataset read across nodes equals its NRRD twin byte for byte.
# The same runs limited to shared memory (btl self,vader) fail with
# "unreachable": the passing runs did use TCP. Each rank sees its own fake
# node's 2 ranks (hostname, MPI_COMM_TYPE_SHARED) and takes PoCL threads
# from that node's share (node_ranks and pocl_threads in --stats).
#
# Compositing across nodes goes by messages, on one machine in place.
# Exits 77 with "skipped: ..." when this machine cannot create namespaces.
# IVR_CLUSTER_SHAPES picks the cluster shapes (NODESxRANKS, default
# "2x1 2x2 4x2": a lone rank per node takes all the node's cores; the ASan
# build runs "2x2"); a shape whose rank count is not a
# power of two, e.g. 3x2, is checked at i = 0 only.
set -eu
. tests/cluster/cluster.sh
cluster_enter "$@" || { echo "skipped: cannot create network namespaces: $cluster_reason"; exit 77; }
B=${IVR_BUILD:-build/opt}
T=${IVR_TMP:-/tmp}/cluster-render
rm -rf "$T" && mkdir -p "$T"
CLUSTER_DIR="$T/cluster"
trap 'cluster_down' EXIT
trap 'exit 1' INT TERM
# ivr chooses the PoCL threads itself unless this is set (checked below).
unset POCL_MAX_PTHREAD_COUNT
IVR="$B/ivr"
CMP="$B/ivr-compare"
case "$B" in *asan*) default_shapes="2x2" ;; *) default_shapes="2x1 2x2 4x2" ;; esac
SHAPES=${IVR_CLUSTER_SHAPES:-$default_shapes}
fail() { echo "FAIL: $*"; exit 1; }
json() { # FILE EXPRESSION (python, the JSON object is s)
    python3 -c "import json,sys; s=json.load(open(sys.argv[1])); print($2)" "$1"
}
VOL="$T/vol.nrrd"
python3 tests/mpi/make_volume.py "$VOL" 64 48 40 1 1.1 0.9
printf '0 0 0 0 0\n50 0.3 0.5 1 0\n120 1 0.6 0.3 0.06\n255 1 1 0.9 0.5\n' > "$T/tf"
ARGS="--size 96x80 --ert 1 --tf $T/tf --view 30,25"
single() { # N OUT args...: one machine, shared memory only
    s_n=$1 s_out=$2
    shift 2
    timeout 300 mpirun --oversubscribe --mca btl self,vader -np "$s_n" "$IVR" "$VOL" $ARGS \
        -o "$s_out" "$@" > "$s_out.log" 2>&1 || { cat "$s_out.log"; fail "one machine -np $s_n $*"; }
}
hosts_of() { # NODES RANKS: node1:R,node2:R,...
    h="" k=1
    while [ "$k" -le "$1" ]; do
        h="$h${h:+,}node$k:$2"
        k=$((k + 1))
    done
    echo "$h"
}
nodes_max=1
for shape in $SHAPES; do
    [ "${shape%x*}" -le "$nodes_max" ] || nodes_max=${shape%x*}
done
cluster_up "$nodes_max"
mpicc -O2 tests/cluster/probe.c -o "$T/probe"
single 1 "$T/ref.png"
for shape in $SHAPES; do
    nodes=${shape%x*} per=${shape#*x}
    n=$((nodes * per))
    hosts=$(hosts_of "$nodes" "$per")
    # Each rank runs on its own fake node, with the node's ranks beside it.
    cluster_mpirun 120 "$hosts" -np "$n" "$T/probe" > "$T/probe_$shape.log" 2>&1 ||
        { cat "$T/probe_$shape.log"; fail "$shape: probe"; }
    r=0
    while [ "$r" -lt "$n" ]; do
        want="rank $r of $n on node$((r / per + 1)): $per ranks on this node"
        grep -qx "$want" "$T/probe_$shape.log" || { cat "$T/probe_$shape.log"; fail "$shape: no '$want'"; }
        r=$((r + 1))
    done
    k=0 runs="0:on"
    while [ $((1 << (k + 1))) -le "$n" ]; do
        k=$((k + 1))
        runs="$runs $k:off"
    done
    [ $((1 << k)) -eq "$n" ] || runs="0:on" # any rank count: object space only
    [ "$k" -lt 1 ] || runs="$runs 1:on"
    for run in $runs; do
        i=${run%:*} vi=${run#*:}
        out="$T/c_${shape}_i${i}_$vi.png"
        cluster_mpirun 300 "$hosts" -np "$n" "$IVR" "$VOL" $ARGS -i "$i" --volume-interleave "$vi" \
            --stats "$out.json" -o "$out" > "$out.log" 2>&1 ||
            { cat "$out.log"; fail "$shape i=$i volume-interleave $vi"; }
        if [ "$vi" = off ] || [ "$i" -eq 0 ]; then
            ref="$T/ref.png" # exact: the one-rank image
        else
            ref="$T/s_${n}_i$i.png" # volume interleaving: the same decomposition on one machine
            single "$n" "$ref" -i "$i"
        fi
        "$CMP" "$ref" "$out" --max-diff 1 > "$out.cmp" 2>&1 ||
            { cat "$out.cmp"; fail "$shape i=$i volume-interleave $vi differs from one machine"; }
        # A local ID's groups span nodes (unless there is one group): messages.
        how=$(json "$out.json" "s['bytes_sent']['composite']['transport']")
        [ "$((n >> i))" -eq 1 ] || [ "$how" = messages ] ||
            fail "$shape i=$i: compositing across nodes went '$how', not by messages"
        echo "$shape ($hosts) i=$i volume-interleave $vi: equals one machine within 1/255 ($how)"
    done
    # PoCL threads come from the fake node's share: cores / ranks on the node
    # (at least 1, at most the cores the rank may use; mpirun --bind-to none).
    cores=$(getconf _NPROCESSORS_ONLN)
    allowed=$(nproc)
    want=$((cores / per))
    [ "$want" -ge 1 ] || want=1
    [ "$want" -le "$allowed" ] || want=$allowed
    got=$(json "$out.json" "'%d %d %d %d' % (s['node_ranks']['min'], s['node_ranks']['max'], \
s['pocl_threads']['min'], s['pocl_threads']['max'])")
    [ "$got" = "$per $per $want $want" ] ||
        fail "$shape: node ranks / PoCL threads min max are '$got', want '$per $per $want $want'"
    echo "$shape: every rank counts $per ranks on its node and runs $want PoCL thread(s)"
    # Every rank, on every node, read its share of the file through MPI-IO.
    [ "$(json "$out.json" "int(s['voxels_per_rank']['min'] > 0)")" -eq 1 ] ||
        fail "$shape: a rank read no voxels"
done
# Parallel HDF5 across nodes (docs/formats.md: HDF5): a chunked, deflated
# dataset read by ranks on two fake nodes over TCP renders byte for byte as
# the same data as NRRD on one machine, at i = 0 and 1.
/usr/bin/python3 tests/mpi/hdf5_volume.py pair "$T/h5.h5" "$T/h5.nrrd" float32 chunked little attrs
H5ARGS="--size 96x80 --view 30,25"
for i in 0 1; do
    out="$T/h5_i$i.png"
    cluster_mpirun 300 node1:2,node2:2 -np 4 "$IVR" "$T/h5.h5:/fields/density" $H5ARGS -i "$i" \
        -o "$out" > "$out.log" 2>&1 || { cat "$out.log"; fail "HDF5 across nodes, i=$i"; }
    timeout 300 mpirun --oversubscribe --mca btl self,vader -np 4 "$IVR" "$T/h5.nrrd" $H5ARGS \
        -i "$i" -o "$T/h5_nrrd_i$i.png" > "$out.nrrd.log" 2>&1 ||
        { cat "$out.nrrd.log"; fail "the NRRD twin on one machine, i=$i"; }
    cmp -s "$out" "$T/h5_nrrd_i$i.png" || fail "HDF5 across nodes, i=$i: not the NRRD image"
    echo "HDF5 (chunked, deflate) on 2 nodes x 2 ranks, i=$i: the NRRD image on one machine, byte for byte"
done
# On one machine the same ranks share one node: the split is per fake node.
single 4 "$T/one4.png" --stats "$T/one4.json"
[ "$(json "$T/one4.json" "s['node_ranks']['min']")" -eq 4 ] || fail "one machine: node_ranks is not 4"
[ "$(json "$T/one4.json" "s['bytes_sent']['composite']['transport']")" = in-place ] ||
    fail "one machine: compositing did not read the partners' images in place"
echo "one machine, 4 ranks: every rank counts 4 ranks on its node; compositing in place"
# Shared memory only cannot reach another node: the runs above used TCP.
if CLUSTER_BTL=self,vader cluster_mpirun 120 node1:2,node2:2 -np 4 "$IVR" "$VOL" $ARGS \
    -o "$T/vader.png" > "$T/vader.log" 2>&1; then
    fail "btl self,vader rendered across nodes: the nodes are not separate"
fi
grep -qi "unreachable" "$T/vader.log" || { cat "$T/vader.log"; fail "btl self,vader: no 'unreachable'"; }
[ ! -e "$T/vader.png" ] || fail "btl self,vader left an image"
echo "btl self,vader across nodes: unreachable, so the cluster runs used TCP"
echo "cluster render: all checks passed"
