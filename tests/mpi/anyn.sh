#!/bin/sh
# Any rank count (host/plan/layout.c: k-d cuts of any radix; host/composite/composite.c:
# radix-k rounds). On an anisotropic, non-cubic 61x48x40 volume (spacing
# 1, 1.2, 0.8), --ert 1:
#   - i = 0 on N ranks gives the N = 1 image within 1/255, from all eight
#     octants: four orbits of 4 frames (azimuth 45, 135, 225, 315), elevation
#     +35 and -35, orthographic and perspective;
#   - --volume-interleave off at N = 6, i = 1 and N = 12, i = 2 equals N = 1
#     (orthographic from above, perspective from below: all eight octants);
#   - voxels per rank within 10 % of S^3/N at N = 6 and 12 for every i
#     (256^3: on 128^3 the ghost layers of 42-cell slabs alone cost 6 %);
#   - bytes per rank within each strategy's bound at N = 6, 8 and 12;
#   - --no-bbox sends exactly the radix-k count at N = 6 and 12, its bound;
#   - every strategy named (direct send: one round of all groups in k-d
#     order; radix-k: the prime factors of G; binary swap on powers of two)
#     equals N = 1 too, and --composite bswap refuses 6 groups with one
#     message and no image;
#   - --volume-interleave off at N = 24, i = 3 equals N = 1 (normal build).
# The normal build runs N = 2..12, 16, 24. The ASan build runs a fixed
# sample: N = 3 and 7 (radices 3 and 7) for the orthographic orbit at +35
# and the perspective one at -35 (the eight octants between them), exact
# mode at N = 6, i = 1, radix-k at N = 6 (radices 2x3) and direct send's
# bytes at N = 6; the memory checks (a 256^3 volume) in the normal build only.
# Refusals (N = 6 with -i 2, more groups than planes) are in parallel.sh.
# Needs $IVR_BUILD (ivr, ivr-compare) and $IVR_TMP; run by tests/run-tests.sh.
set -eu
NAME=anyn
. tests/lib/mpi.sh
VOL="$T/vol.nrrd"
python3 tests/mpi/make_volume.py "$VOL" 61 48 40 1 1.2 0.8
printf '0 0 0 0 0\n50 0.3 0.5 1 0\n120 1 0.6 0.3 0.06\n255 1 1 0.9 0.5\n' > "$T/tf"
case "$B" in
*asan*)
    RANKS="3 7"
    ORBITS="ortho:35 persp:-35"
    EXACT="6:1"
    MEMORY=""
    STRATEGIES="6:radix-k"
    BOUND="6:direct-send"
    ;;
*)
    RANKS="2 3 4 5 6 7 8 9 10 11 12 16 24"
    ORBITS="ortho:35 ortho:-35 persp:35 persp:-35"
    EXACT="6:1 12:2 24:3"
    MEMORY="6:0 6:1 12:0 12:1 12:2"
    STRATEGIES="3:direct-send 6:direct-send 12:direct-send 5:radix-k 6:radix-k 12:radix-k 24:radix-k 2:bswap 8:bswap 16:bswap"
    BOUND="6:radix-k 6:direct-send 6:auto 8:bswap 8:direct-send 12:radix-k 12:direct-send"
    ;;
esac
FRAMES="0000 0001 0002 0003"
orbit() { # N OUT PROJ EL args...
    n=$1 out=$2 proj=$3 el=$4
    shift 4
    p=""
    [ "$proj" = persp ] && p="--fov 35"
    timeout 300 $MPI -np "$n" "$IVR" "$VOL" --size 96x80 --ert 1 --tf "$T/tf" --view "45,$el" \
        $p --frames 4 --orbit 360 -o "$out.png" "$@" > "$out.log" 2>&1 ||
        { cat "$out.log"; fail "ivr -np $n $proj el=$el $*"; }
}
same() { # REF OUT what
    for f in $FRAMES; do
        $CMP "$1_$f.png" "$2_$f.png" --max-diff 1 > /dev/null ||
            fail "$3, frame $f: $($CMP "$1_$f.png" "$2_$f.png")"
    done
}

for o in $ORBITS; do
    proj=${o%:*} el=${o#*:}
    tag="$proj$el"
    orbit 1 "$T/ref_$tag" "$proj" "$el"
    for n in $RANKS; do
        orbit "$n" "$T/os_${tag}_$n" "$proj" "$el"
        same "$T/ref_$tag" "$T/os_${tag}_$n" "N=$n i=0 $proj el=$el"
    done
    echo "i = 0 on N = $RANKS equals N = 1: $proj, elevation $el, 4 azimuths"
    case "$o" in ortho:-* | persp:[0-9]*) continue ;; esac
    for e in $EXACT; do
        n=${e%:*} i=${e#*:}
        orbit "$n" "$T/ex_${tag}_$n" "$proj" "$el" -i "$i" --volume-interleave off
        same "$T/ref_$tag" "$T/ex_${tag}_$n" "N=$n i=$i --volume-interleave off $proj el=$el"
        echo "exact mode N=$n i=$i equals N = 1: $proj, elevation $el"
    done
    for c in $STRATEGIES; do
        n=${c%:*} strategy=${c#*:}
        orbit "$n" "$T/st_${tag}_$n" "$proj" "$el" --composite "$strategy"
        same "$T/ref_$tag" "$T/st_${tag}_$n" "N=$n --composite $strategy $proj el=$el"
        echo "--composite $strategy N=$n equals N = 1: $proj, elevation $el"
    done
done

refuses 60 "$T/bad.log" $MPI -np 6 "$IVR" "$VOL" --composite bswap -o "$T/bad.png"
[ "$(grep -c '^ivr:' "$T/bad.log")" -eq 1 ] || { cat "$T/bad.log"; fail "bswap: not one message"; }
grep -q "bswap needs a power-of-two number of groups, not 6" "$T/bad.log" ||
    { cat "$T/bad.log"; fail "bswap: message"; }
[ ! -e "$T/bad.png" ] || fail "the refused bswap run left an image"
echo "--composite bswap on 6 groups: refused with one message"

# Memory: a 256^3 volume (its values do not matter here).
python3 -c "
import sys
with open(sys.argv[1], 'wb') as f:
    f.write(b'NRRD0004\ntype: uint8\ndimension: 3\nsizes: 256 256 256\nencoding: raw\n\n')
    f.write(bytes(256 ** 3))" "$T/big.nrrd"
for m in $MEMORY; do
    n=${m%:*} i=${m#*:}
    timeout 300 $MPI -np "$n" "$IVR" "$T/big.nrrd" --size 32x32 -i "$i" --stats "$T/mem.json" \
        -o "$T/mem.png" > "$T/mem.log" 2>&1 || { cat "$T/mem.log"; fail "memory run N=$n i=$i"; }
    lo=$(json "$T/mem.json" "s['voxels_per_rank']['min'] / (256**3 / $n)")
    hi=$(json "$T/mem.json" "s['voxels_per_rank']['max'] / (256**3 / $n)")
    echo "memory N=$n i=$i: voxels per rank = $lo .. $hi x S^3/N"
    python3 -c "import sys; sys.exit(0 if 0.9 <= $lo and $hi <= 1.10 else 1)" ||
        fail "memory N=$n i=$i: $lo .. $hi"
    [ "$(json "$T/mem.json" "s['groups'] * s['members']")" -eq "$n" ] || fail "groups x members"
    # The statistics name the strategy that ran: auto is direct send for these
    # G (up to 16, host/composite/composite.c).
    [ "$(json "$T/mem.json" "s['composite']")" = direct-send ] || fail "stats name $(json "$T/mem.json" "s['composite']")"
done

# Bytes within the bound: with run-length pieces (the default) every rank
# sends at most what its strategy sends with whole pieces (Ma et al. 1994 for
# binary swap, Peterka et al. 2009 for radix-k and direct send).
for c in $BOUND; do
    n=${c%:*} strategy=${c#*:}
    timeout 300 $MPI -np "$n" "$IVR" "$VOL" --size 256x256 --view 30,25 --composite "$strategy" \
        --stats "$T/bd.json" -o "$T/bd.png" > "$T/bd.log" 2>&1 || { cat "$T/bd.log"; fail "bound N=$n $strategy"; }
    json "$T/bd.json" "(lambda c: c['max_rank'] <= c['bound']['max_rank'] and c['total'] <= c['bound']['total'] and c['max_rank'] > 0)(s['bytes_sent']['composite'])" |
        grep -q True || fail "N=$n $strategy sent more than its bound: $(json "$T/bd.json" "s['bytes_sent']['composite']")"
    echo "composite bytes N=$n $strategy: max/rank $(json "$T/bd.json" "s['bytes_sent']['composite']['max_rank']") within $(json "$T/bd.json" "s['bytes_sent']['composite']['bound']['max_rank']") ($(json "$T/bd.json" "s['bytes_sent']['composite']['bound_model']"))"
done

# Communication: with --no-bbox (and --composite radix-k: auto is direct send
# for these G) every rank sends whole pieces: round s cuts
# the region into radix[s] bands of whole rows (strips of columns when it has
# fewer rows than pieces), j * n // k rounded down, and sends 16 + 16 per
# pixel for each piece it gives away. Radices: G's prime factors, smallest
# first.
[ "${B#*asan}" = "$B" ] || { echo "anyn: all checks passed (ASan sample)"; exit 0; }
for c in 6:0 12:0 12:2; do
    n=${c%:*} i=${c#*:}
    timeout 300 $MPI -np "$n" "$IVR" "$VOL" --size 256x256 --view 30,25 -i "$i" --no-bbox \
        --composite radix-k --stats "$T/nb.json" -o "$T/nb.png" > "$T/nb.log" 2>&1 ||
        { cat "$T/nb.log"; fail "no-bbox N=$n"; }
    got=$(json "$T/nb.json" "s['bytes_sent']['composite']['total']")
    bound=$(json "$T/nb.json" "s['bytes_sent']['composite']['bound']['total']")
    want=$(python3 -c "
n, i = $n, $i
M = 1 << i; G = n // M; w = h = 256 >> (i // 2)  # i even: pixel strides 2^(i/2) both ways
radix, g, p = [], G, 2
while g > 1:
    if g % p == 0: radix.append(p); g //= p
    else: p += 1
total = 0
for grp in range(G):
    x0, y0, x1, y1, place = 0, 0, w, h, 1
    for s, k in enumerate(radix):
        d = grp // place % k
        cut_x = y1 - y0 < k and x1 - x0 >= k
        lo, hi = (x0, x1) if cut_x else (y0, y1)
        other = (y1 - y0) if cut_x else (x1 - x0)
        pieces = [(lo + j * (hi - lo) // k, lo + (j + 1) * (hi - lo) // k) for j in range(k)]
        total += sum(16 + 16 * (b - a) * other for j, (a, b) in enumerate(pieces) if j != d)
        if cut_x: x0, x1 = pieces[d]
        else: y0, y1 = pieces[d]
        place *= k
print(total * M)")
    echo "composite bytes N=$n i=$i --no-bbox: $got (radix-k count $want)"
    [ "$got" -eq "$want" ] || fail "--no-bbox N=$n i=$i sent $got bytes, radix-k sends $want"
    [ "$bound" -eq "$want" ] || fail "--no-bbox N=$n i=$i: bound $bound, not the whole pieces $want"
done
# Direct send: each rank gives away all pieces but its own of one cut into G.
for n in 6 12; do
    timeout 300 $MPI -np "$n" "$IVR" "$VOL" --size 256x256 --view 30,25 --no-bbox \
        --composite direct-send --stats "$T/ds.json" -o "$T/ds.png" > "$T/ds.log" 2>&1 ||
        { cat "$T/ds.log"; fail "direct-send no-bbox N=$n"; }
    got=$(json "$T/ds.json" "s['bytes_sent']['composite']['total']")
    want=$((16 * n * (n - 1) + 16 * (n - 1) * 256 * 256))
    echo "composite bytes N=$n --composite direct-send --no-bbox: $got (direct-send count $want)"
    [ "$got" -eq "$want" ] || fail "direct send N=$n sent $got bytes, not $want"
    [ "$(json "$T/ds.json" "s['composite']")" = direct-send ] || fail "stats name $(json "$T/ds.json" "s['composite']")"
done
echo "anyn: all checks passed"
