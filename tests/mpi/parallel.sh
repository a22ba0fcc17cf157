#!/bin/sh
# The parallel renderer's invariants: object space is exact, the hybrid machinery is exact, memory per rank,
# compositing bytes, quality of volume interleaving, and bad rank counts.
# The ASan build runs a sample (tests/lib/sample.sh: pick): one view, N = 4 and
# N = 8 at i = 3, memory at i = 0 and 3, bytes at i = 2 and 3, quality at i = 3.
# Needs $IVR_BUILD (ivr, ivr-compare) and $IVR_TMP; run by tests/run-tests.sh.
set -eu
NAME=parallel
. tests/lib/mpi.sh
VOL="$T/vol.nrrd"
python3 tests/mpi/make_volume.py "$VOL" 97 64 80 1 1.1 0.9
render() { # N OUT args...
    n=$1 out=$2
    shift 2
    timeout 300 $MPI -np "$n" "$IVR" "$VOL" --size 160x128 --ert 1 --tf "$T/tf" -o "$out" "$@" \
        > "$out.log" 2>&1 || { cat "$out.log"; fail "ivr -np $n $*"; }
}
printf '0 0 0 0 0\n50 0.3 0.5 1 0\n120 1 0.6 0.3 0.06\n255 1 1 0.9 0.5\n' > "$T/tf"

for view in "--view 30,25" "--view -120,-40 --fov 35"; do
    tag=$(echo "$view" | tr -dc 'a-z0-9')
    render 1 "$T/ref_$tag.png" $view
    # Object space is exact: i = 0 on N = 2, 4, 8 gives the N = 1 image.
    for n in $(pick "2 4 8" "4"); do
        render $n "$T/os_${tag}_$n.png" $view
        $CMP "$T/ref_$tag.png" "$T/os_${tag}_$n.png" --max-diff 1 || fail "N=$n i=0 differs ($view)"
    done
    # The hybrid machinery is exact: volume interleaving off, every i on N = 8.
    for i in $(pick "1 2 3" "3"); do
        render 8 "$T/hy_${tag}_$i.png" $view -i $i --volume-interleave off
        $CMP "$T/ref_$tag.png" "$T/hy_${tag}_$i.png" --max-diff 1 ||
            fail "N=8 i=$i volume-interleave off differs ($view)"
    done
    ! sampled || break # the sample: the first view
done
echo "object space and hybrid machinery: exact within 1/255"

# Memory: with interleaving on, the voxels each rank holds for N = 8 stay
# within 10 % of S^3/N (ghost layers included) for every i, on 128^3.
python3 tests/mpi/make_volume.py "$T/cube.nrrd" 128 128 128
for i in $(pick "0 1 2 3" "0 3"); do
    timeout 300 $MPI -np 8 "$IVR" "$T/cube.nrrd" --size 64x64 -i $i --stats "$T/mem$i.json" \
        -o "$T/mem$i.png" > "$T/mem$i.log" 2>&1 || { cat "$T/mem$i.log"; fail "memory run i=$i"; }
    ratio=$(json "$T/mem$i.json" "s['voxels_per_rank']['max'] / (128**3 / 8)")
    echo "memory N=8 i=$i: max voxels per rank = $ratio x S^3/N"
    python3 -c "import sys; sys.exit(0 if 1.0 <= $ratio <= 1.10 else 1)" || fail "memory i=$i: $ratio"
done

# Communication: compositing bytes fall as i grows and are 0 at i = k; with
# --no-bbox every rank sends exactly the binary-swap count (--composite bswap:
# auto is direct send for these G).
prev=""
for i in $(pick "0 1 2 3" "2 3"); do
    render 8 "$T/c$i.png" --view 30,25 -i $i --size 256x256 --composite bswap --stats "$T/c$i.json"
    bytes=$(json "$T/c$i.json" "s['bytes_sent']['composite']['total']")
    echo "composite bytes N=8 i=$i: $bytes"
    [ -z "$prev" ] || [ "$bytes" -lt "$prev" ] || fail "composite bytes did not fall at i=$i"
    prev=$bytes
    render 8 "$T/n$i.png" --view 30,25 -i $i --size 256x256 --composite bswap --no-bbox \
        --stats "$T/n$i.json"
    nob=$(json "$T/n$i.json" "s['bytes_sent']['composite']['total']")
    # 256x256 and power-of-two strides: every half is exact. Per rank, stage s
    # sends a 16-byte header and half of the current region at 16 bytes a pixel.
    want=$(python3 -c "
G = 8 >> $i; stages = G.bit_length() - 1
area = 256 * 256 // (1 << $i); per = 0
for s in range(stages):
    area //= 2; per += 16 + 16 * area
print(8 * per)")
    [ "$nob" -eq "$want" ] || fail "--no-bbox i=$i sent $nob bytes, binary swap sends $want"
    $CMP "$T/c$i.png" "$T/n$i.png" --max-diff 0 > /dev/null || fail "--no-bbox changed the image"
done
[ "$prev" -eq 0 ] || fail "composite bytes at i=k are $prev, not 0"
echo "communication: falls with i, 0 at i=k, --no-bbox equals the binary-swap count"

# Quality: interleaving on, PSNR of i >= 1 against i = 0 on N = 8. Measured
# (AMD EPYC with AVX-512, two sessions alike): 46.68 / 42.29 /
# 42.81 dB at i = 1 / 2 / 3; each bar is its measured figure less 1.5 dB.
# The same i = 0 view turned 10 degrees scores 34.70 dB, 20 degrees 30.90,
# so a wrong lattice or a misplaced member's pixels fall far below.
render 8 "$T/q0.png" --view 30,25 --size 256x256
for bar in $(pick "1:45.2 2:40.8 3:41.3" "3:41.3"); do
    i=${bar%:*} min=${bar#*:}
    render 8 "$T/q$i.png" --view 30,25 --size 256x256 -i $i
    echo "quality N=8 i=$i vs i=0: $($CMP "$T/q0.png" "$T/q$i.png") (bar $min dB)"
    $CMP "$T/q0.png" "$T/q$i.png" --min-psnr "$min" > /dev/null || fail "PSNR below $min dB at i=$i"
done

# Bad input: one message from rank 0, every rank exits non-zero, no hang.
bad() { # N words args...
    n=$1 words=$2
    shift 2
    refuses 60 "$T/bad.log" $MPI -np "$n" "$IVR" "$@" -o "$T/bad.png"
    [ "$(grep -c '^ivr:' "$T/bad.log")" -eq 1 ] || { cat "$T/bad.log"; fail "not one message: $*"; }
    grep -q "$words" "$T/bad.log" || { cat "$T/bad.log"; fail "message lacks '$words'"; }
    [ ! -e "$T/bad.png" ] || fail "a failed run left an image"
}
bad 6 "6 ranks allow i = 0, 1" "$VOL" -i 2
bad 4 "interleav" "$VOL" -i 3
python3 tests/mpi/make_volume.py "$T/tiny.nrrd" 2 2 2
bad 2 "more ranks than the volume can be split into" "$T/tiny.nrrd"
# More groups than planes: 4 cells along x cannot be cut into 5 slabs.
python3 tests/mpi/make_volume.py "$T/few.nrrd" 5 4 4
bad 5 "cannot be cut into 5 slabs" "$T/few.nrrd"
python3 tests/mpi/make_volume.py "$T/thin.nrrd" 8 8 2
bad 8 "too thin for their ghosts" "$T/thin.nrrd" -i 3
echo "bad rank counts: one message, non-zero exit, no image"
echo "parallel: all checks passed"
