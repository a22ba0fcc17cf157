#!/bin/sh
# The hostfile example of docs/cluster.md, run as written on an emulated
# cluster of 4 fake nodes (tests/cluster/cluster.sh): the manual's text is
# the input, so the example and the program cannot drift apart. What must
# differ on one machine is substituted, each for a stated reason:
#   node01..node04 -> node1..node4      the fake nodes' names
#   10.1.0.0/16 -> 10.77.0.0/24         the fake nodes' network
#   PE=8 -> PE=1                        each fake node sees this machine's cores
#   /shared/vol.nrrd, ./ivr, 2048x2048  a small test volume, this build, 96x80
# and mpirun gets the launcher that enters a fake node instead of ssh
# (plm_rsh_agent) and the same network for its control connections.
# Checks: the command exits 0; the image equals the same decomposition on
# one machine (8 ranks, i = 1) within 1/255; --stats counts 2 ranks on every
# node and one core bound per rank (ppr:2:node:PE=1 with --bind-to core).
# About 15 s. Exits 77 with "SKIP: ..." when namespaces cannot be made.
set -eu
. tests/cluster/cluster.sh
cluster_enter "$@" || { echo "SKIP: cannot create network namespaces: $cluster_reason"; exit 77; }
B=${IVR_BUILD:-build/opt}
ROOT=$(pwd)
T=${IVR_TMP:-/tmp}/cluster-hostfile
rm -rf "$T" && mkdir -p "$T"
CLUSTER_DIR="$T/cluster"
trap 'cluster_down' EXIT
trap 'exit 1' INT TERM
fail() { echo "FAIL: $*"; exit 1; }
json() { # FILE EXPRESSION (python, the JSON object is s)
    python3 -c "import json,sys; s=json.load(open(sys.argv[1])); print($2)" "$1"
}

# The example: the ```sh block of docs/cluster.md that uses --hostfile.
awk '/^```/ { if (inblock && keep) printf "%s", block; inblock = ($0 == "```sh"); block = ""; keep = 0; next }
     inblock { block = block $0 "\n"; if ($0 ~ /--hostfile/) keep = 1 }' docs/cluster.md > "$T/example.sh"
grep -q -- '--hostfile hosts' "$T/example.sh" || fail "no hostfile example in docs/cluster.md"
sed -e 's/node0\([1-4]\)/node\1/g' -e 's|10\.1\.0\.0/16|10.77.0.0/24|g' -e 's/PE=8/PE=1/g' \
    -e "s|/shared/vol\.nrrd|$T/vol.nrrd|g" -e "s|\./ivr |$ROOT/$B/ivr |g" \
    -e 's|--size 2048x2048|--size 96x80|g' \
    -e "s|^mpirun |env -u OMPI_MCA_btl mpirun --mca plm_rsh_agent $CLUSTER_DIR/agent \
--mca plm_rsh_no_tree_spawn 1 --mca oob_tcp_if_include 10.77.0.0/24 |" \
    "$T/example.sh" > "$T/run.sh"
for word in node01 10.1.0.0 PE=8 /shared ./ivr 2048; do
    ! grep -qF -- "$word" "$T/run.sh" || fail "the substitution of '$word' no longer applies"
done
cat "$T/run.sh"

python3 tests/mpi/make_volume.py "$T/vol.nrrd" 64 48 40 1 1.1 0.9
cluster_up 4
(cd "$T" && timeout 300 sh run.sh) > "$T/run.log" 2>&1 || { cat "$T/run.log"; fail "the example failed"; }
timeout 300 mpirun --oversubscribe --mca btl self,vader -np 8 "$B/ivr" "$T/vol.nrrd" -i 1 \
    --size 96x80 -o "$T/ref.png" > "$T/ref.log" 2>&1 || { cat "$T/ref.log"; fail "one machine"; }
"$B/ivr-compare" "$T/ref.png" "$T/out.png" --max-diff 1 > "$T/cmp.log" 2>&1 ||
    { cat "$T/cmp.log"; fail "the example's image differs from one machine's"; }
echo "the example's image equals the one of 8 ranks on one machine within 1/255"
got=$(json "$T/s.json" "'%d %d %d' % (s['ranks'], s['node_ranks']['min'], s['node_ranks']['max'])")
[ "$got" = "8 2 2" ] || fail "ranks, node ranks min max are '$got', want '8 2 2'"
cores=$(json "$T/s.json" "' '.join(s['cores_per_rank'])")
for c in $cores; do
    case $c in *[!0-9]*) fail "a rank is bound to '$c', not one core (cores: $cores)" ;; esac
done
echo "8 ranks, 2 on each of 4 nodes, each bound to one core ($cores)"
echo "cluster hostfile example: all checks passed"
