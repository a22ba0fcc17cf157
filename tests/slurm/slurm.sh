#!/bin/sh
# A real Slurm (Debian's slurm-wlm and munge, `make deps`) on this machine
# as one node: munged, slurmctld and slurmd started by this test as its own
# processes, with a generated slurm.conf and everything else in a scratch
# folder, stopped on exit however it ends. It runs the manual's srun line and
# sbatch script (docs/cluster.md), taken from its text (so they cannot drift; only
# the node count, cores per rank, volume path and image size are changed
# for one small node), and checks the images equal mpirun's; that a rank
# bound by srun (-c 1 --cpu-bind=cores, alone or two on the node) stays on
# its one core; and that scancel of a running batch job leaves no
# temporary file, the frames before the stop intact and a message naming
# where to go on; and that a job run into its time limit (state TIMEOUT,
# Slurm's SIGTERM) and the README's script at its --signal=USR1@60 stop
# the same way, every frame written a whole PNG. Exits 77 with "SKIP: reason" where Slurm cannot run here
# (not root, the packages missing, a daemon that does not start).
set -eu
NAME=slurm
. tests/lib/mpi.sh
skip() {
    echo "SKIP: $*"
    exit 77
}
[ "$(id -u)" -eq 0 ] || skip "slurmd must run as root to start jobs"
for prog in munged mungekey slurmctld slurmd srun sbatch scancel squeue sinfo; do
    command -v "$prog" > /dev/null 2>&1 || PATH="$PATH:/usr/sbin" command -v "$prog" > /dev/null ||
        skip "$prog is not installed (make deps installs slurm-wlm and munge)"
done
PATH="$PATH:/usr/sbin"
S="$T/slurm"
mkdir -p "$S/munge" "$S/state" "$S/spool" "$S/work"
chmod 700 "$S/munge"
PIDS=""
stop_all() { # the daemons this test started, by their process ids
    for p in $PIDS; do kill "$p" 2> /dev/null || true; done
    for p in $PIDS; do
        n=0
        while kill -0 "$p" 2> /dev/null && [ "$n" -lt 50 ]; do
            sleep 0.1
            n=$((n + 1))
        done
        kill -9 "$p" 2> /dev/null || true
    done
}
trap stop_all EXIT
trap 'exit 1' INT TERM

# ---- munge, slurmctld, slurmd ----
mungekey --create --keyfile="$S/munge/munge.key" > /dev/null 2>&1 || skip "mungekey failed"
munged -F -f --socket="$S/munge/socket" --key-file="$S/munge/munge.key" \
    --pid-file="$S/munge/pid" --log-file="$S/munge/log" --seed-file="$S/munge/seed" \
    > "$S/munged.out" 2>&1 &
PIDS="$!"
port=$((20000 + $$ % 20000))
host=$(hostname)
cat > "$S/slurm.conf" << CONF
ClusterName=ivrtest
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$S/munge/socket
StateSaveLocation=$S/state
SlurmdSpoolDir=$S/spool
TmpFS=$S/tmp
SlurmctldPidFile=$S/slurmctld.pid
SlurmdPidFile=$S/slurmd.pid
SlurmctldLogFile=$S/slurmctld.log
SlurmdLogFile=$S/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/affinity
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MpiDefault=none
ReturnToService=2
KillWait=20
OverTimeLimit=0
SchedulerType=sched/builtin
JobCompType=jobcomp/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
NodeName=$host NodeAddr=127.0.0.1 CPUs=$(nproc) State=UNKNOWN
PartitionName=test Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
# PMIx's per-step folders (spmix_appdir_UID_JOB.STEP) in the scratch folder
# too: in /tmp a folder left by an earlier run, or another Slurm on this
# machine, would share a job number and fail the step's launch.
mkdir -p "$S/tmp"
echo "PMIxCliTmpDirBase=$S/tmp" > "$S/mpi.conf"
export SLURM_CONF="$S/slurm.conf"
n=0
while [ ! -S "$S/munge/socket" ] && [ "$n" -lt 50 ]; do sleep 0.1; n=$((n + 1)); done
[ -S "$S/munge/socket" ] || { cat "$S/munged.out"; skip "munged did not start"; }
slurmctld -D -f "$S/slurm.conf" > "$S/slurmctld.out" 2>&1 &
PIDS="$! $PIDS"
slurmd -D -f "$S/slurm.conf" > "$S/slurmd.out" 2>&1 &
PIDS="$! $PIDS"
n=0
while [ "$(sinfo -h -o %T 2> /dev/null)" != idle ] && [ "$n" -lt 300 ]; do sleep 0.1; n=$((n + 1)); done
[ "$(sinfo -h -o %T 2> /dev/null)" = idle ] ||
    { tail -n 5 "$S/slurmctld.log" "$S/slurmd.log" 2> /dev/null; skip "the one-node Slurm did not come up"; }
srun --mpi=list 2>&1 | grep -q pmix || fail "srun --mpi=list has no pmix"
echo "Slurm up: $(sinfo -h -o '%P %D %T %c')"

# ---- the README's examples, on one small node ----
TOP=$(pwd)
README="$TOP/docs/cluster.md" # the manual's cluster page
CMP="$TOP/$CMP"
IVR_ABS=$(cd "$(dirname "$IVR")" && pwd)/ivr
python3 tests/mpi/make_volume.py "$S/work/vol.nrrd" 40 36 30
cd "$S/work"
ln -s "$IVR_ABS" ivr
one_node() { # SIZE: the README's text for 4 nodes of 8 cores a rank, for this node
    sed -e 's/-N 4/-N 1/; s/--nodes=4/--nodes=1/; s/--cpus-per-task=8/--cpus-per-task=1/' \
        -e "s|/lustre/proj/vol.nrrd|$S/work/vol.nrrd|; s/--size 4096x4096/--size $1/"
}
srun_line=$(grep '^srun --mpi=pmix -N 4 ' "$README" | head -1)
[ -n "$srun_line" ] || fail "docs/cluster.md has no srun line"
cmd=$(echo "$srun_line" | one_node 64x64)
timeout 120 sh -c "$cmd --stats srun.json" > srun.log 2>&1 || { cat srun.log; fail "README srun: $cmd"; }
timeout 120 $MPI -np 2 ./ivr vol.nrrd -o mpirun.png > mpirun.log 2>&1 || { cat mpirun.log; fail "mpirun"; }
"$CMP" mpirun.png out.png --max-diff 0 > /dev/null || fail "README srun: the image differs from mpirun's"
cores=$(nproc)
if [ "$cores" -ge 2 ]; then
    got=$(json srun.json "' '.join(sorted(s['cores_per_rank'])) + ' %d' % s['pocl_threads']['max']")
    [ "$got" = "0 1 1" ] || fail "README srun (2 ranks, -c 1, --cpu-bind=cores): cores and threads '$got'"
fi
echo "README srun line ($cmd): the image equals mpirun's; each rank on its own core, 1 PoCL thread"
# A lone rank bound to one core stays there (ivr used to widen it to the node).
timeout 120 srun --mpi=pmix -n 1 -c 1 --cpu-bind=cores ./ivr vol.nrrd -o lone.png --stats lone.json \
    > lone.log 2>&1 || { cat lone.log; fail "srun -n 1 -c 1"; }
got=$(json lone.json "s['cores_per_rank'][0] + ' %d' % s['pocl_threads']['max']")
case "$got" in *[-,]* | *" "[!1]) fail "srun -n 1 -c 1 --cpu-bind=cores: a lone rank got '$got'" ;; esac
echo "srun -n 1 -c 1 --cpu-bind=cores: the lone rank stays on one core (cores, threads: $got)"

# The batch script, taken from the README as it stands.
awk '/^#!\/bin\/sh$/ { keep = 1; text = "" }
     keep && /^```$/ { keep = 0; if (text ~ /#SBATCH --job-name=ivr/) { printf "%s", text; exit } }
     keep { text = text $0 "\n" }' "$README" > readme-render.sh
grep -q '^#SBATCH --job-name=ivr' readme-render.sh || fail "docs/cluster.md has no sbatch script"
grep -q '^mkdir -p frames' readme-render.sh || fail "the README's sbatch script does not create frames/"
one_node 32x32 < readme-render.sh > render.sh
timeout 180 sbatch -W --ntasks-per-node=2 -o batch.out render.sh > sbatch.log 2>&1 ||
    { cat sbatch.log batch.out 2> /dev/null; fail "README sbatch script"; }
[ "$(find frames -name 'f_*.png' | wc -l)" -eq 360 ] || { cat batch.out; fail "README sbatch: not 360 frames"; }
[ -s s.json ] || fail "README sbatch: no statistics"
echo "README sbatch script: 360 frames and the statistics written"

# ---- scancel of a running job ----
rm -rf frames
one_node 320x320 < readme-render.sh > long.sh
job=$(sbatch --parsable --ntasks-per-node=2 -o cancel.out long.sh)
n=0
while [ "$(find frames -name 'f_*.png' 2> /dev/null | wc -l)" -lt 5 ] && [ "$n" -lt 600 ]; do
    sleep 0.1
    n=$((n + 1))
done
scancel "$job"
n=0
while [ -n "$(squeue -h -j "$job" 2> /dev/null)" ] && [ "$n" -lt 600 ]; do sleep 0.1; n=$((n + 1)); done
[ -z "$(squeue -h -j "$job" 2> /dev/null)" ] || fail "scancel: the job is still there after 60 s"
[ -z "$(find . -name '*.tmp.*')" ] || fail "scancel: a temporary file was left: $(find . -name '*.tmp.*')"
K=$(find frames -name 'f_*.png' | wc -l)
[ "$K" -gt 0 ] && [ "$K" -lt 360 ] || fail "scancel: $K frames (the job was not stopped mid-way)"
[ -e "frames/f_$(printf %04d $((K - 1))).png" ] || fail "scancel: the frames have a gap"
grep -q "^ivr: stopped by SIGTERM.*continue with --first-frame $K\$" cancel.out ||
    { cat cancel.out; fail "scancel: no message naming --first-frame $K"; }
echo "scancel after frame 5: frames 0..$((K - 1)) intact, nothing partial, the message names --first-frame $K"

# ---- a job run into its time limit; the README's --signal=USR1@60 ----
# slurmctld enforces time limits, and sends --signal's warning, on a check
# every 30 s (PERIODIC_TIMEOUT, fixed when Slurm is built), and a limit is
# whole minutes (--time=0:20 is one minute). So two one-rank jobs render
# long orbits side by side and, once both have written frames, `scontrol
# update EndTime=` brings their ends forward (allowed for a running job):
# at the next check, within 30 s,
#  - the job without --signal, due now, is past its limit: slurmd sends
#    SIGTERM (SIGKILL KillWait later), and the job ends as TIMEOUT;
#  - the README's script, due in 80 s, is within its --signal=USR1@60 (the
#    warning goes up to one check early): SIGUSR1 stops ivr, and the job
#    ends before its limit (FAILED: srun passes on ivr's 128 + 10).
valid_pngs() { # DIR K: DIR/f_0000.png .. f_(K-1).png whole: chunk CRCs, IEND, all the pixels
    python3 - "$1" "$2" << 'PY'
import struct, sys, zlib
folder, k = sys.argv[1], int(sys.argv[2])
for i in range(k):
    path = "%s/f_%04d.png" % (folder, i)
    b = open(path, "rb").read()
    assert b[:8] == b"\x89PNG\r\n\x1a\n", path + ": no PNG signature"
    pos, data, last = 8, b"", None
    while pos + 12 <= len(b) and last != b"IEND":
        n, last = struct.unpack(">I4s", b[pos:pos + 8])
        body = b[pos + 8:pos + 8 + n]
        crc = struct.unpack(">I", b[pos + 8 + n:pos + 12 + n])[0]
        assert len(body) == n and zlib.crc32(last + body) == crc, "%s: %s chunk cut or bad" % (path, last)
        if last == b"IHDR":
            w, h, depth, kind = struct.unpack(">IIBB", body[:10])
        data += body if last == b"IDAT" else b""
        pos += 12 + n
    assert last == b"IEND" and pos == len(b), path + ": no IEND at the end"
    row = 1 + w * {0: 1, 2: 3, 4: 2, 6: 4}[kind] * depth // 8
    assert len(zlib.decompress(data)) == h * row, path + ": not all the pixels"
PY
}
# job_state JOB: the job's state once it has ended (empty while it runs)
job_state() {
    state=$(scontrol show job "$1" 2> /dev/null | sed -n 's/.*JobState=\([A-Z_]*\).*/\1/p')
    case "$state" in PENDING | CONFIGURING | RUNNING | COMPLETING | "") ;; *) echo "$state" ;; esac
}
long_orbit() { # FOLDER: the README's script there, for one rank (no -i 1), 3600 frames of 320x320
    mkdir -p "$1"
    ln -s "$IVR_ABS" "$1/ivr"
    sed 's/ -i 1 / /; s/--frames 360 /--frames 3600 /' < long.sh > "$1/job.sh"
}
long_orbit limit
grep -v '^#SBATCH --signal' < limit/job.sh > limit/nosignal.sh
long_orbit warn
grep -q -- '--frames 3600 ' warn/job.sh || fail "the README's script has no --frames 360 to lengthen"
limit=$(sbatch --parsable --ntasks-per-node=1 -D limit -o job.out limit/nosignal.sh)
warn=$(sbatch --parsable --ntasks-per-node=1 -D warn -o job.out warn/job.sh)
n=0
while { [ "$(find limit/frames -name 'f_*.png' 2> /dev/null | wc -l)" -lt 3 ] ||
    [ "$(find warn/frames -name 'f_*.png' 2> /dev/null | wc -l)" -lt 3 ]; } && [ "$n" -lt 600 ] &&
    [ -z "$(job_state "$limit")$(job_state "$warn")" ]; do
    sleep 0.1
    n=$((n + 1))
done
due=$(date +%s)
scontrol update JobId="$limit" EndTime=now+1 || fail "scontrol update EndTime of a running job"
scontrol update JobId="$warn" EndTime=now+80 || fail "scontrol update EndTime of a running job"
n=0
while { [ -z "$(job_state "$limit")" ] || [ -z "$(job_state "$warn")" ]; } && [ "$n" -lt 150 ]; do
    sleep 0.5
    n=$((n + 1))
done
echo "both jobs ended $(($(date +%s) - due)) s after their ends were moved (slurmctld checks every 30 s)"
for job in limit warn; do
    id=$(eval echo "\$$job")
    state=$(job_state "$id")
    [ -n "$state" ] || { cat "$job/job.out"; fail "$job: job $id still running 75 s after its end"; }
    [ -z "$(find "$job" -name '*.tmp.*')" ] || fail "$job: a temporary file was left: $(find "$job" -name '*.tmp.*')"
    K=$(find "$job/frames" -name 'f_*.png' | wc -l)
    [ "$K" -lt 3600 ] || fail "$job: the orbit was not stopped"
    [ -e "$job/frames/f_$(printf %04d $((K - 1))).png" ] || fail "$job: the frames have a gap"
    valid_pngs "$job/frames" "$K" || fail "$job: a frame written is not a whole PNG"
    case $job in
    limit)
        [ "$state" = TIMEOUT ] || { cat "$job/job.out"; fail "time limit: job state $state, not TIMEOUT"; }
        grep -q 'CANCELLED AT .* DUE TO TIME LIMIT' "$job/job.out" ||
            { cat "$job/job.out"; fail "time limit: Slurm does not say it ended the job"; }
        sig=SIGTERM
        ;;
    warn)
        [ "$state" = FAILED ] || { cat "$job/job.out"; fail "--signal=USR1@60: job state $state, not FAILED"; }
        sig=SIGUSR1
        ;;
    esac
    grep -q "^ivr: stopped by $sig.*(the last: frames/f_$(printf %04d $((K - 1))).png); continue with --first-frame $K\$" \
        "$job/job.out" || { cat "$job/job.out"; fail "$job: no message naming frame $((K - 1)) and --first-frame $K"; }
    echo "$job: $state, stopped by $sig: frames 0..$((K - 1)) whole PNGs, nothing partial, the message names --first-frame $K"
done
