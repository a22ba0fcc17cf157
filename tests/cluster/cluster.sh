# An emulated cluster on one machine, for the tests in this folder (POSIX sh,
# sourced). Each fake node is a network and UTS namespace (hostname nodeK,
# address 10.77.0.K) joined to a bridge by a veth pair; the ranks run inside
# the nodes, so Open MPI uses TCP between nodes and shared memory within one.
#
# The whole cluster lives inside a private "world": new network, UTS, mount
# and PID namespaces (plus a user namespace when not root). Nothing touches
# the machine's own network; /etc/hosts is bind-mounted privately; and when
# the world's first process ends, however it ends, the kernel removes every
# process, link and namespace the test made.
#
#   cluster_enter "$@"     re-runs the calling script inside a new world and
#                          exits with its status (returns 2 with
#                          $cluster_reason when the machine cannot create
#                          namespaces)
#   cluster_up K           K nodes, node1..nodeK, the bridge and the agent
#   cluster_mpirun LIMIT HOSTS mpirun-args...
#                          mpirun with the ranks on HOSTS (node1:2,node2:2),
#                          killed after LIMIT seconds (status 124)
#   cluster_pid K          the PID that holds nodeK's namespaces
#   cluster_procs K NAME   PIDs of the processes called NAME on nodeK
#   cluster_link K up|down nodeK's cable (its veth end on the bridge)
#   cluster_down           removes what cluster_up made (also run on exit)

CLUSTER_NET=10.77.0
CLUSTER_BRIDGE=ivrcbr
CLUSTER_NODES=0

# Can this machine make the namespaces? Sets cluster_unshare (the command
# prefix) or returns 1 with cluster_reason.
cluster_probe() {
    cluster_reason=""
    for tool in unshare nsenter ip mpirun; do
        command -v "$tool" > /dev/null 2>&1 || { cluster_reason="$tool is not installed"; return 1; }
    done
    if [ "$(id -u)" -eq 0 ]; then
        cluster_unshare="unshare"
    else
        cluster_unshare="unshare --user --map-root-user"
    fi
    probe="$cluster_unshare --net --uts --mount --pid --fork --kill-child --mount-proc"
    out=$(timeout 20 $probe sh -c 'ip link add ivrcprobe type bridge &&
        ip link add ivrcpa type veth peer name ivrcpb && unshare --net --uts true' 2>&1) || {
        cluster_reason=$(echo "$out" | tail -n 1)
        [ -n "$cluster_reason" ] || cluster_reason="$probe failed"
        return 1
    }
    cluster_unshare="$probe"
}

# The caller waits for the world and exits with its status. unshare ignores
# SIGINT and SIGTERM while it waits, so on either the caller kills it
# (SIGKILL): --kill-child then kills the world's first process, and with it
# every process, link and namespace of the cluster.
cluster_enter() {
    [ -z "${IVRC_WORLD:-}" ] || return 0
    cluster_probe || return 2
    IVRC_WORLD=1 $cluster_unshare sh "$0" "$@" &
    cluster_world=$!
    trap 'kill -KILL "$cluster_world" 2> /dev/null; wait "$cluster_world"; exit 143' INT TERM
    wait "$cluster_world" && exit 0
    exit $?
}

cluster_down() {
    k=1
    while [ "$k" -le "$CLUSTER_NODES" ]; do
        pid=$(cat "$CLUSTER_DIR/node$k.pid" 2> /dev/null || true)
        [ -z "$pid" ] || kill "$pid" 2> /dev/null || true
        ip link del "ivrc$k" 2> /dev/null || true
        k=$((k + 1))
    done
    CLUSTER_NODES=0
    ip link del "$CLUSTER_BRIDGE" 2> /dev/null || true
    umount /etc/hosts 2> /dev/null || true
}

# cluster_up K: needs CLUSTER_DIR (a fresh folder for the agent and hosts).
cluster_up() {
    [ -n "${IVRC_WORLD:-}" ] || { echo "cluster_up outside cluster_enter"; return 1; }
    n=$1
    mkdir -p "$CLUSTER_DIR"
    hostname ivrc-head
    ip link set lo up
    ip link add "$CLUSTER_BRIDGE" type bridge
    ip addr add "$CLUSTER_NET.254/24" dev "$CLUSTER_BRIDGE"
    ip link set "$CLUSTER_BRIDGE" up
    printf '127.0.0.1 localhost\n%s.254 ivrc-head\n' "$CLUSTER_NET" > "$CLUSTER_DIR/hosts"
    k=1
    while [ "$k" -le "$n" ]; do
        # The holder: a sleeping process in nodeK's new namespaces (unshare
        # execs it, so $! is its PID). Bounded: it outlives no test.
        unshare --net --uts sh -c "hostname node$k && exec sleep 3600" &
        pid=$!
        echo "$pid" > "$CLUSTER_DIR/node$k.pid"
        CLUSTER_NODES=$k
        tries=0
        until [ "$(nsenter -t "$pid" --uts hostname 2> /dev/null)" = "node$k" ]; do
            tries=$((tries + 1))
            [ "$tries" -le 100 ] || { echo "node$k did not start"; return 1; }
            sleep 0.1
        done
        ip link add "ivrc$k" type veth peer name "ivrc${k}p"
        ip link set "ivrc${k}p" netns "$pid"
        ip link set "ivrc$k" master "$CLUSTER_BRIDGE" up
        nsenter -t "$pid" --net sh -c "ip link set lo up && ip link set ivrc${k}p name eth0 &&
            ip addr add $CLUSTER_NET.$k/24 dev eth0 && ip link set eth0 up"
        echo "$CLUSTER_NET.$k node$k" >> "$CLUSTER_DIR/hosts"
        k=$((k + 1))
    done
    mount --bind "$CLUSTER_DIR/hosts" /etc/hosts
    # The launcher Open MPI calls instead of ssh: "HOST words...", the words
    # a command line for a shell.
    cat > "$CLUSTER_DIR/agent" << AGENT
#!/bin/sh
host=\$1
shift
pid=\$(cat "$CLUSTER_DIR/\$host.pid") || { echo "agent: no node \$host" >&2; exit 255; }
exec nsenter -t "\$pid" --net --uts sh -c "\$*"
AGENT
    chmod +x "$CLUSTER_DIR/agent"
}

cluster_pid() {
    cat "$CLUSTER_DIR/node$1.pid"
}

cluster_procs() {
    ns=$(readlink "/proc/$(cluster_pid "$1")/ns/net")
    for p in /proc/[0-9]*; do
        [ "$(cat "$p/comm" 2> /dev/null)" = "$2" ] || continue
        [ "$(readlink "$p/ns/net" 2> /dev/null)" = "$ns" ] && echo "${p#/proc/}"
    done
    return 0
}

cluster_link() {
    ip link set "ivrc$1" "$2"
}

# mpirun across the fake nodes. The btl list is overridable with
# CLUSTER_BTL (to prove the TCP path: self,vader must fail between nodes).
# Idle ranks yield the core (CLUSTER_YIELD=0 lets them spin): the fake nodes
# share the machine's cores, and spinning ranks starve the veth traffic.
# mpirun notices a daemon that went silent (a node's cable pulled) by TCP
# keepalive on its control connections: after CLUSTER_KEEPALIVE idle
# seconds (default 10) and 3 probes 2 s apart; CLUSTER_KEEPALIVE=off keeps
# Open MPI's default (300 s and 9 probes 20 s apart).
cluster_mpirun() {
    limit=$1 hosts=$2
    shift 2
    keepalive=""
    [ "${CLUSTER_KEEPALIVE:-10}" = off ] || keepalive="--mca oob_tcp_keepalive_time \
${CLUSTER_KEEPALIVE:-10} --mca oob_tcp_keepalive_intvl 2 --mca oob_tcp_keepalive_probes 3"
    timeout "$limit" env -u OMPI_MCA_btl mpirun $keepalive --mca plm_rsh_agent "$CLUSTER_DIR/agent" \
        --mca plm_rsh_no_tree_spawn 1 --host "$hosts" \
        --mca btl "${CLUSTER_BTL:-self,vader,tcp}" \
        --mca btl_tcp_if_include "$CLUSTER_NET.0/24" --mca oob_tcp_if_include "$CLUSTER_NET.0/24" \
        --mca mpi_yield_when_idle "${CLUSTER_YIELD:-1}" --bind-to none "$@"
}
