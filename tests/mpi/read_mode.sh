#!/bin/sh
# --read collective|independent|auto (docs/cluster.md: The volume on a
# parallel file system): collective MPI-IO reads and independent ones give
# the same image byte for byte and the same bytes read per rank, from NRRD
# (N:i = 3:0, 4:1 with the group exchange, 8:3) and HDF5 (chunked, deflate,
# big-endian float: 3:0, 8:3); --stats says which reads ran, and auto takes
# independent ones on this one node. A truncated NRRD is refused in both
# modes on every rank with the message naming it, no image written. About
# 20 s on two cores. Under AddressSanitizer a sample: N:i = 8:3 only.
# Needs $IVR_BUILD and $IVR_TMP; run by tests/run-tests.sh.
set -eu
NAME=read_mode
. tests/lib/mpi.sh
PY=/usr/bin/python3
COMMON="--size 96x96 --ert 1 --view 30,20"
NRRD_CONFIGS="3:0 4:1 8:3"
HDF5_CONFIGS="3:0 8:3"
! sampled || NRRD_CONFIGS="8:3" HDF5_CONFIGS="8:3" # the ASan sample (tests/lib/sample.sh)

$PY tests/mpi/hdf5_volume.py pair "$T/f.h5" "$T/f.nrrd" float32 chunked big attrs

run_ivr() { # N I MODE VOLUME OUT
    timeout 120 $MPI -np "$1" "$IVR" "$4" $COMMON -i "$2" --read "$3" -o "$5.png" \
        --stats "$5.json" > "$5.log" 2>&1 || { cat "$5.log"; fail "ivr -np $1 -i $2 --read $3 $4"; }
    reads=$(json "$5.json" "s['volume']['reads']")
    want=$3
    [ "$3" != auto ] || want=independent # every rank on one node
    [ "$reads" = "$want" ] || fail "--read $3 at -np $1 -i $2: --stats says '$reads' reads"
}
modes_agree() { # WHAT VOLUME CONFIGS
    for cfg in $3; do
        n=${cfg%%:*} i=${cfg#*:}
        run_ivr "$n" "$i" collective "$2" "$T/c"
        run_ivr "$n" "$i" independent "$2" "$T/d"
        cmp -s "$T/c.png" "$T/d.png" || fail "$1 -np $n -i $i: independent reads change the image"
        b="s['bytes_read_per_rank']"
        [ "$(json "$T/c.json" "$b")" = "$(json "$T/d.json" "$b")" ] ||
            fail "$1 -np $n -i $i: bytes read $(json "$T/c.json" "$b") collective," \
                "$(json "$T/d.json" "$b") independent"
    done
    echo "read_mode: $1 at N:i = $3: collective and independent reads give the same image and bytes"
}
modes_agree NRRD "$T/f.nrrd" "$NRRD_CONFIGS"
modes_agree HDF5 "$T/f.h5:/fields/density" "$HDF5_CONFIGS"
run_ivr 2 0 auto "$T/f.nrrd" "$T/a"
echo "read_mode: auto reads independently on one node"

# A NRRD shorter than its header says: both modes refuse it on every rank.
cp "$T/f.nrrd" "$T/short.nrrd"
truncate -s -4000 "$T/short.nrrd"
for mode in collective independent; do
    rm -f "$T/bad.png"
    refuses 60 "$T/bad.log" $MPI -np 3 "$IVR" "$T/short.nrrd" $COMMON --read "$mode" \
        -o "$T/bad.png"
    grep -q "short.nrrd.*truncated\|short.nrrd.*shorter" "$T/bad.log" ||
        { cat "$T/bad.log"; fail "--read $mode: no message naming the truncated file"; }
    [ ! -e "$T/bad.png" ] || fail "--read $mode: refused a truncated file but wrote an image"
done
echo "read_mode: a truncated NRRD is refused with both kinds of reads"
echo "read_mode: all checks passed"
