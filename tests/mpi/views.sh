#!/bin/sh
# Named views for volumes with an anatomical frame (docs/running.md: The default
# camera): each of --view anterior|posterior|left|right|superior|inferior
# gives the image of the --view AZ,EL it stands for, bit for bit, and shows
# the markers of an RAS volume where the radiological conventions put them
# (superior up in the side views, anterior up from above and below, the
# patient's right on the image's left seen from the front and from below);
# a named view of a volume without an anatomical frame and an unknown name
# are refused with one message.
set -eu
NAME=views
. tests/lib/mpi.sh
python3 tests/mpi/views_volume.py make "$T/ras.nrrd"
# The markers' colours: anterior red, superior green, the patient's right blue.
printf '0 0 0 0 0\n60 0 0 0 0\n90 1 0 0 1\n110 1 0 0 1\n140 0 0 0 0\n160 0 1 0 1\n180 0 1 0 1\n210 0 0 0 0\n230 0 0 1 1\n255 0 0 1 1\n' > "$T/marks.txt"
shot() { # OUT VIEW
    "$IVR" "$T/ras.nrrd" --view "$2" --tf "$T/marks.txt" --size 64x64 -o "$T/$1.png" > "$T/$1.log" 2>&1 ||
        { cat "$T/$1.log"; fail "--view $2"; }
}
# NAME AZ,EL and where each marker lands: + right/up of the centre, - left/down, 0 near it
for row in "anterior 0,0 red:0:0 green:0:+ blue:-:0" \
    "posterior 180,0 green:0:+ blue:+:0" \
    "left 90,0 red:-:0 green:0:+" \
    "right -90,0 red:+:0 green:0:+" \
    "superior 180,90 red:0:+ blue:+:0" \
    "inferior 0,-90 red:0:+ blue:-:0"; do
    set -- $row
    view=$1 azel=$2
    shift 2
    shot "$view" "$view"
    shot "$view-azel" "$azel"
    $CMP "$T/$view.png" "$T/$view-azel.png" --max-diff 0 > /dev/null || fail "--view $view is not --view $azel"
    python3 tests/mpi/views_volume.py where "$T/$view.png" > "$T/$view.where"
    for mark in "$@"; do
        colour=${mark%%:*} rest=${mark#*:}
        python3 - "$T/$view.where" "$colour" "${rest%%:*}" "${rest#*:}" <<'PY' || fail "--view $view: $mark ($(tr '\n' ' ' < "$T/$view.where"))"
import sys
seen = dict((l.split()[0], l.split()[1:]) for l in open(sys.argv[1]))
got = seen[sys.argv[2]]
if got == ["none"]:
    sys.exit(1)
def ok(sign, v):
    v = float(v)
    return v > 10 if sign == "+" else v < -10 if sign == "-" else abs(v) < 10
sys.exit(0 if ok(sys.argv[3], got[0]) and ok(sys.argv[4], got[1]) else 1)
PY
    done
    echo "views: --view $view = --view $azel, markers: $(tr '\n' ' ' < "$T/$view.where")"
done
# No anatomical frame: refused, naming the way out.
printf 'NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: raw\n\n' > "$T/plain.nrrd"
head -c 64 /dev/zero >> "$T/plain.nrrd"
if "$IVR" "$T/plain.nrrd" --view superior -o "$T/plain.png" > "$T/plain.log" 2>&1; then fail "--view superior accepted without a frame"; fi
grep -q "^ivr: --view superior: .*has no anatomical frame.*use --view AZ,EL" "$T/plain.log" || { cat "$T/plain.log"; fail "no-frame message"; }
[ ! -e "$T/plain.png" ] || fail "a refused view left an image"
if "$IVR" "$T/ras.nrrd" --view frontal -o "$T/bad.png" > "$T/bad.log" 2>&1; then fail "--view frontal accepted"; fi
grep -q "^ivr: --view: 'frontal' is not AZ,EL nor a view name (anterior, posterior" "$T/bad.log" || { cat "$T/bad.log"; fail "bad name message"; }
echo "views: all checks passed"
