#!/bin/sh
# Collective errors: a failure injected on one rank of four at each stage
# (IVR_INJECT_FAILURE, read only for tests) makes every rank exit non-zero
# within a bounded time, prints the first error once, and leaves no image.
# A peer that exits abruptly takes the job down too. --mem-limit refuses a
# rank whose memory model exceeds it before anything is allocated. An
# output folder that does not exist is named as such.
set -eu
NAME=errors
. tests/lib/mpi.sh
python3 tests/mpi/make_volume.py "$T/vol.nrrd" 40 36 30
for stage in plan load device render composite gather write; do
    rank=2
    [ "$stage" = write ] && rank=0
    refuses 60 "$T/$stage.log" env IVR_INJECT_FAILURE="$stage:$rank" $MPI -np 4 "$B/ivr" "$T/vol.nrrd" -i 1 \
        --size 64x48 -o "$T/out.png"
    n=$(grep -c '^ivr:' "$T/$stage.log" || true)
    [ "$n" -eq 1 ] || { cat "$T/$stage.log"; fail "$stage: $n messages instead of one"; }
    grep -q "^ivr: injected failure at $stage on rank $rank" "$T/$stage.log" ||
        { cat "$T/$stage.log"; fail "$stage: wrong message"; }
    [ ! -e "$T/out.png" ] || fail "$stage: a failed run left an image"
    echo "injected at $stage on rank $rank: one message, every rank exited non-zero"
done
for stage in load render gather; do
    refuses 60 "$T/exit.log" env IVR_INJECT_FAILURE="$stage:1:exit" $MPI -np 4 "$B/ivr" "$T/vol.nrrd" \
        --size 64x48 -o "$T/out.png"
    echo "peer exiting at $stage: the job ended non-zero"
done
refuses 60 "$T/mem.log" $MPI -np 2 "$B/ivr" "$T/vol.nrrd" --mem-limit 10K -o "$T/out.png"
grep -q "more than the --mem-limit of 10240 bytes" "$T/mem.log" || { cat "$T/mem.log"; fail "--mem-limit message"; }
[ ! -e "$T/out.png" ] || fail "--mem-limit left an image"
# An output folder that does not exist is named as such, before any work.
if timeout 60 $MPI -np 2 "$B/ivr" "$T/vol.nrrd" -o "$T/nowhere/f.png" > "$T/dir.log" 2>&1; then
    fail "an output folder that does not exist was accepted"
fi
[ "$(grep -c '^ivr:' "$T/dir.log")" -eq 1 ] || { cat "$T/dir.log"; fail "missing folder: not one message"; }
grep -q "the folder $T/nowhere does not exist (create it first: mkdir -p $T/nowhere)" "$T/dir.log" ||
    { cat "$T/dir.log"; fail "missing folder: wrong message"; }
echo "an output folder that does not exist: one message saying so"
echo "errors: all checks passed"
