#!/bin/sh
# Failures on an emulated cluster (tests/cluster/cluster.sh), 2 fake nodes x
# 2 ranks rendering an orbit of many frames, hit after the first frame:
#  - one rank on node2 killed with SIGKILL: Open MPI notices and ends the job;
#  - node2's cable pulled (its veth on the bridge down): its peers would wait
#    in MPI while TCP retries, for many minutes. With short TCP keepalive on
#    Open MPI's control connections (oob_tcp_keepalive_*, 2 s), mpirun
#    notices the silent node itself and ends the job. With Open MPI's
#    default keepalive (300 s), ivr's watchdog (--stage-timeout 5) ends
#    every rank, with one message naming the stage; mpirun then ends when
#    TCP gives up on the lost daemon, here after a few retransmissions
#    (net.ipv4.tcp_retries2 = 5 inside the emulation, about 13 s; Linux's
#    default of 15 takes about 15 minutes). With ivr's defaults (no
#    --stage-timeout) the adaptive limit, 30 s after quick frames, does
#    the same.
# Every time: the job ends non-zero within 60 s, every ivr process is gone,
# one message, and no partial image (the frames finished before the failure
# stay; no temporary file, nothing past the last finished frame).
# Exits 77 with "skipped: ..." when this machine cannot create namespaces.
set -eu
. tests/cluster/cluster.sh
cluster_enter "$@" || { echo "skipped: cannot create network namespaces: $cluster_reason"; exit 77; }
B=${IVR_BUILD:-build/opt}
T=${IVR_TMP:-/tmp}/cluster-failure
rm -rf "$T" && mkdir -p "$T"
CLUSTER_DIR="$T/cluster"
trap 'cluster_down' EXIT
trap 'exit 1' INT TERM
IVR="$B/ivr"
fail() { echo "FAIL: $*"; exit 1; }
VOL="$T/vol.nrrd"
python3 tests/mpi/make_volume.py "$VOL" 64 48 40
cluster_up 2
FRAMES=3000
start_orbit() { # NAME STAGE-TIMEOUT: the run in the background, after its first frame
    name=$1 limit=$2
    shift 2
    mkdir -p "$T/$name"
    log="$T/$name/log"
    flag="--stage-timeout $limit"
    [ "$limit" != default ] || flag="" # the adaptive limit (host/base/watchdog.h)
    cluster_mpirun 120 node1:2,node2:2 -np 4 "$IVR" "$VOL" --size 96x80 --frames "$FRAMES" \
        --orbit 360 $flag -o "$T/$name/f.png" > "$log" 2>&1 &
    job=$!
    tries=0
    until grep -q "^frame 1/$FRAMES" "$log" 2> /dev/null; do
        tries=$((tries + 1))
        [ "$tries" -le 600 ] && kill -0 "$job" 2> /dev/null || { cat "$log"; fail "$name: no first frame"; }
        sleep 0.1
    done
    t0=$(date +%s)
}
# Waits for the ranks (every ivr process) to end within 60 s; sets ranks_s.
ranks_end() {
    tries=0
    while [ -n "$(pgrep -x ivr || true)" ]; do
        tries=$((tries + 1))
        [ "$tries" -le 600 ] || { cat "$log"; fail "$name: ivr processes left after 60 s"; }
        sleep 0.1
    done
    ranks_s=$(($(date +%s) - t0))
}
# Waits for mpirun; it must fail within 60 s of the failure.
job_end() {
    if wait "$job"; then
        fail "$name: the job succeeded"
    else
        status=$?
    fi
    job_s=$(($(date +%s) - t0))
    [ "$status" -ne 124 ] && [ "$job_s" -le 60 ] || { cat "$log"; fail "$name: mpirun hung ($job_s s)"; }
}
check_output() { # NAME: no partial image
    done=$(grep -c "^frame [0-9]*/$FRAMES" "$T/$1/log" || true)
    images=$(find "$T/$1" -name 'f_*.png' | wc -l)
    [ "$images" -lt "$FRAMES" ] || fail "$1: every frame was written, the failure came too late"
    [ "$images" -le $((done + 1)) ] || fail "$1: $images images after $done finished frames"
    [ -z "$(find "$T/$1" -name '*.tmp.*')" ] || fail "$1: a partial image was left"
}

start_orbit kill 60
victim=$(cluster_procs 2 ivr | head -n 1)
[ -n "$victim" ] || fail "kill: no ivr process on node2"
kill -KILL "$victim"
job_end
ranks_end
grep -q "exited on signal 9" "$log" || { cat "$log"; fail "kill: no message about the killed rank"; }
n=$(grep -c '^ivr:' "$log" || true)
[ "$n" -le 1 ] || { cat "$log"; fail "kill: $n ivr messages"; }
check_output kill
echo "rank killed on node2: the job ended in $job_s s (status $status), every rank gone"

# The ASan build runs the failures that exercise ivr's code: the kill and
# the watchdog, not Open MPI's own keepalive.
case "$B" in *asan*) keepalive_case=0 ;; *) keepalive_case=1 ;; esac
if [ "$keepalive_case" -eq 1 ]; then
    CLUSTER_KEEPALIVE=2 start_orbit link_keepalive 60
    cluster_link 2 down
    job_end
    ranks_end
    cluster_link 2 up
    grep -q "lost communication with a remote daemon" "$log" || { cat "$log"; fail "keepalive: no message"; }
    n=$(grep -c '^ivr:' "$log" || true)
    [ "$n" -eq 0 ] || { cat "$log"; fail "keepalive: $n ivr messages besides Open MPI's"; }
    check_output link_keepalive
    echo "node2's link down, keepalive 2 s: mpirun ended the job in $job_s s (status $status), ranks" \
        "gone in $ranks_s s"
fi

for node in 0 1 2; do
    if [ "$node" -eq 0 ]; then
        sysctl -qw net.ipv4.tcp_retries2=5
    else
        nsenter -t "$(cluster_pid "$node")" --net sysctl -qw net.ipv4.tcp_retries2=5
    fi
done
CLUSTER_KEEPALIVE=off start_orbit link_watchdog 5
cluster_link 2 down
ranks_end
job_end
cluster_link 2 up
n=$(grep -c '^ivr:' "$log" || true)
[ "$n" -eq 1 ] || { cat "$log"; fail "watchdog: $n ivr messages instead of one"; }
grep -Eq "^ivr: rank [01]: stage '[a-z]+' exceeded 5 s" "$log" ||
    { cat "$log"; fail "watchdog: no watchdog message from node1"; }
check_output link_watchdog
echo "node2's link down, Open MPI's keepalive: the watchdog ended the ranks in $ranks_s s," \
    "mpirun in $job_s s (status $status): $(grep '^ivr:' "$log")"
# ivr's defaults: no --stage-timeout. After five frames that took well
# under a second, the adaptive limit (30 s, the floor) ends the ranks, and mpirun, within
# 60 s, where the 300 s default held the job for more than 5 minutes.
CLUSTER_KEEPALIVE=off start_orbit link_default default
tries=0 # the stages have run 3 times at least: the limit has adapted
until grep -q "^frame 5/$FRAMES" "$log" 2> /dev/null; do
    tries=$((tries + 1))
    [ "$tries" -le 600 ] || { cat "$log"; fail "adaptive: no fifth frame"; }
    sleep 0.1
done
t0=$(date +%s)
cluster_link 2 down
ranks_end
job_end
cluster_link 2 up
n=$(grep -c '^ivr:' "$log" || true)
[ "$n" -eq 1 ] || { cat "$log"; fail "adaptive: $n ivr messages instead of one"; }
grep -Eq "^ivr: rank [01]: stage '[a-z]+' exceeded 30 s \(the adaptive limit" "$log" ||
    { cat "$log"; fail "adaptive: no adaptive watchdog message from node1"; }
check_output link_default
echo "node2's link down, ivr's defaults: the adaptive watchdog ended the ranks in $ranks_s s," \
    "mpirun in $job_s s (status $status)"
echo "cluster failure: all checks passed"
