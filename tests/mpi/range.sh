#!/bin/sh
# The value range presets stretch over is the source data's (docs/design.md:
# Value range): identical for every N and i, with the tent filter or
# without, on 16-bit and float volumes with outliers that filtering would
# pull in, and each image is the one of that range given as LO,HI;
# --range full is min..max, auto the 0.5/99.5 percentiles (exact
# for 16-bit data, within one histogram bin for float), LO,HI the user's.
# The ASan build runs a sample (tests/lib/sample.sh: pick): --range full, at
# N = 2, i = 0 and N = 8, i = 3.
# Needs $IVR_BUILD and $IVR_TMP; run by tests/run-tests.sh.
set -eu
NAME=range
. tests/lib/mpi.sh
render() { # VOL N I OUT args...
    vol=$1 n=$2 i=$3 out=$4
    shift 4
    timeout 300 $MPI -np "$n" "$IVR" "$vol" -i "$i" --size 96x96 --tf grey --ert 1 \
        --stats "$out.json" -o "$out.png" "$@" > "$out.log" 2>&1 || { cat "$out.log"; fail "ivr -np $n -i $i $*"; }
}
range_of() { # JSON -> "mode lo hi min max" exactly as written
    python3 -c "import json,sys; r=json.load(open(sys.argv[1]))['volume']['value_range']; print(r['mode'], repr(r['lo']), repr(r['hi']), repr(r['min']), repr(r['max']))" "$1"
}
# The exact range of the file's values, as --window auto defines percentiles.
expected() { # NRRD MODE -> "lo hi min max"
    python3 - "$1" "$2" <<'PY'
import math, struct, sys
path, mode = sys.argv[1], sys.argv[2]
raw = open(path, "rb").read()
head, data = raw.split(b"\n\n", 1)
kind = [l.split(b": ")[1] for l in head.split(b"\n") if l.startswith(b"type:")][0].decode()
fmt = {"uint16": "H", "float": "f"}[kind]
v = sorted(struct.unpack("<%d%s" % (len(data) // struct.calcsize(fmt), fmt), data))
def pct(p):
    pos = p / 100 * (len(v) - 1); k = int(math.floor(pos))
    return v[k] if k + 1 >= len(v) else v[k] + (pos - k) * (v[k + 1] - v[k])
lo, hi = (pct(0.5), pct(99.5)) if mode == "auto" else (v[0], v[-1])
print(lo, hi, v[0], v[-1])
PY
}

for kind in uint16 float; do
    vol="$T/$kind.nrrd"
    big=$([ "$kind" = uint16 ] && echo 65000 || echo 9000)
    python3 tests/mpi/make_volume.py "$vol" 40 36 32 1 1.2 0.9 --type "$kind" --outlier "$big"
    for mode in $(pick "auto full" "full"); do
        render "$vol" 1 0 "$T/${kind}_${mode}_ref" --range "$mode"
        ref=$(range_of "$T/${kind}_${mode}_ref.json")
        # The first run's range is the file's.
        python3 - "$ref" "$(expected "$vol" "$mode")" "$kind" <<'PY' || fail "$kind $mode: range $ref"
import sys
got = [float(x) for x in sys.argv[1].split()[1:]]
want = [float(x) for x in sys.argv[2].split()]
lo, hi, vmin, vmax = want
tol = 0 if sys.argv[3] == "uint16" else (vmax - vmin) / 65536  # one float bin
ok = all(abs(g - w) <= tol for g, w in zip(got, want))
print("range", sys.argv[1], "expected", sys.argv[2], "ok" if ok else "WRONG")
sys.exit(0 if ok else 1)
PY
        # Every N and i, filtered or not, gives the same range, bit for bit.
        for cfg in "2 0" "2 1" "4 2" "8 3" "8 0" "8 3 --filter none" "4 1 --volume-interleave off"; do
            if sampled; then # the sample: one rank pair, and the group exchange
                case $cfg in "2 0" | "8 3") ;; *) continue ;; esac
            fi
            set -- $cfg
            n=$1 i=$2
            shift 2
            tag="${kind}_${mode}_${n}_${i}$(echo "$*" | tr -dc 'a-z')"
            render "$vol" "$n" "$i" "$T/$tag" --range "$mode" "$@"
            got=$(range_of "$T/$tag.json")
            [ "$got" = "$ref" ] || fail "$tag: range '$got', N=1 gave '$ref'"
            if [ "$i" -eq 0 ]; then
                $CMP "$T/${kind}_${mode}_ref.png" "$T/$tag.png" --max-diff 1 > /dev/null ||
                    fail "$tag: i=0 image differs from N=1"
            else # the image is the one of that range given explicitly
                lohi=$(echo "$ref" | cut -d' ' -f2,3 | tr ' ' ',')
                render "$vol" "$n" "$i" "$T/$tag.fixed" --range "$lohi" "$@"
                $CMP "$T/$tag.fixed.png" "$T/$tag.png" --max-diff 0 > /dev/null ||
                    fail "$tag: the image is not the one of --range $lohi"
            fi
        done
        echo "$kind --range $mode: the file's range ($ref) at every N and i"
    done
done

# A fixed range is used as given, and changes the image.
vol="$T/float.nrrd"
render "$vol" 2 1 "$T/fixed" --range 0,40
[ "$(range_of "$T/fixed.json" | cut -d' ' -f1-3)" = "fixed 0 40" ] || fail "--range 0,40 gave $(range_of "$T/fixed.json")"
# ... while min and max stay the data's own, measured.
[ "$(range_of "$T/fixed.json" | cut -d' ' -f4-5)" = "$(range_of "$T/float_full_ref.json" | cut -d' ' -f4-5)" ] ||
    fail "--range 0,40 reported min/max $(range_of "$T/fixed.json" | cut -d' ' -f4-5), not the data's"
! $CMP "$T/float_auto_ref.png" "$T/fixed.png" --max-diff 1 > /dev/null || fail "--range 0,40 did not change the image"
# uint8 data: lo..hi 0..255 whatever the mode, min and max the data's (10
# and 199 here); a float volume with one NaN counts it under a fixed range.
python3 - "$T/u8.nrrd" "$T/nan.nrrd" "$T/u8odd.nrrd" <<'PY'
import struct, sys
n = 24 * 20 * 16
u8 = bytes(10 + (i * 7) % 190 for i in range(n))
head = "NRRD0004\ntype: %s\ndimension: 3\nsizes: 24 20 16\nencoding: raw\nendian: little\n\n"
open(sys.argv[1], "wb").write((head % "uint8").encode() + u8)
odd = head.replace("24 20 16", "23 19 15") % "uint8"
open(sys.argv[3], "wb").write(odd.encode() + bytes(10 + (i * 7) % 190 for i in range(23 * 19 * 15)))
f = [float(i % 50) for i in range(n)]
f[1234] = float("nan")
open(sys.argv[2], "wb").write((head % "float").encode() + struct.pack("<%df" % n, *f))
PY
render "$T/u8.nrrd" 1 0 "$T/u8"
[ "$(range_of "$T/u8.json")" = "auto 0 255 10 199" ] || fail "uint8 range $(range_of "$T/u8.json")"
render "$T/u8.nrrd" 2 1 "$T/u8fixed" --range 20,100
[ "$(range_of "$T/u8fixed.json")" = "fixed 20 100 10 199" ] || fail "uint8 --range 20,100: $(range_of "$T/u8fixed.json")"
render "$T/nan.nrrd" 2 0 "$T/nan" --range 0,40
[ "$(json "$T/nan.json" "s['volume']['value_range']['non_finite']")" = 1 ] ||
    fail "a NaN under --range 0,40: non_finite $(json "$T/nan.json" "s['volume']['value_range']['non_finite']")"
# Every voxel is counted once: shares of odd length (the scan's unrolled
# loops have tails), and the NaN left out of the float count.
for n in 1 3; do
    render "$T/u8odd.nrrd" "$n" 0 "$T/u8odd$n"
    got=$(json "$T/u8odd$n.json" "s['volume']['value_range']['counted']")
    [ "$got" = 6555 ] || fail "uint8 23x19x15 on $n ranks: counted $got voxels, not 6555"
done
got=$(json "$T/nan.json" "s['volume']['value_range']['counted']")
[ "$got" = 7679 ] || fail "float with one NaN: counted $got voxels, not 7679"
echo "statistics measured: uint8 min/max 10..199, a fixed range's min/max and NaN count the data's; every voxel counted once"
# Bad ranges: one message, no image.
for bad in "5,5" "x" "1,2,3" "nan,1"; do
    refuses 60 "$T/bad.log" $IVR "$vol" --range "$bad" -o "$T/bad.png"
    grep -q -- "--range" "$T/bad.log" || { cat "$T/bad.log"; fail "--range $bad: message lacks --range"; }
    [ ! -e "$T/bad.png" ] || fail "--range $bad left an image"
done
echo "range: all checks passed"
