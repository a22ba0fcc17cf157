#!/bin/sh
# The Python layer (python/ivr, docs/library.md: Python) under mpirun -np 4:
# tests/python/check_insitu.py renders a 28 x 24 x 20 float field in situ,
# handed over in blocks (all on rank 0, 2 x 2 x 1 blocks with ghost layers,
# unequal z slabs, a memmap and an h5py dataset read in the blocks
# wanted_block() names), at i = 0 and i = 1, and compares each image bit for
# bit with ivr.render_file of the same field written as NRRD; then bad
# blocks, types, flags and files must raise ivr.Error on every rank. Here
# the ivr program renders that NRRD with the same flags: its PNG must equal
# the in-situ PNGs bit for bit. About 10 s. Normal build only: the layer
# loads build/opt/libivr.so.
set -eu
NAME=python-insitu
. tests/lib/mpi.sh
if sampled; then
    echo "SKIP: the Python layer loads the opt build's libivr.so into /usr/bin/python3 (an ASan library would need libasan preloaded into the interpreter); tests/python runs in the normal build"
    exit 77
fi
[ -f "$B/libivr.so" ] || fail "no $B/libivr.so: run make lib"
export IVR_LIBRARY="$(pwd)/$B/libivr.so" PYTHONPATH="$(pwd)/python"
timeout 120 $MPI -np 4 /usr/bin/python3 tests/python/check_insitu.py "$T" > "$T/check.log" 2>&1 ||
    { cat "$T/check.log"; fail "check_insitu.py"; }
cat "$T/check.log"
flags=$(cat "$T/flags.txt")
for i in 0 1; do
    timeout 120 $MPI -np 4 "$IVR" "$T/field.nrrd" $flags -i $i -o "$T/program_i$i.png" > "$T/program_i$i.log" 2>&1 ||
        { cat "$T/program_i$i.log"; fail "ivr $T/field.nrrd $flags -i $i"; }
    for d in rank0 blocks slabs memmap; do
        $CMP "$T/program_i$i.png" "$T/insitu_${d}_i$i.png" --max-diff 0 > "$T/cmp.log" 2>&1 ||
            { cat "$T/cmp.log"; fail "i=$i $d: the in-situ PNG is not the ivr program's"; }
    done
done
echo "ok: the ivr program's PNGs equal the in-situ PNGs (i = 0, 1; rank0, blocks, slabs, memmap)"
