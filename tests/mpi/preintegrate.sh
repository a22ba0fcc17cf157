#!/bin/sh
# Pre-integrated classification keeps the exact invariants (docs/design.md:
# Pre-integrated classification). On an anisotropic 61x48x40 volume with
# --ert 1 and --classification preintegrated, orthographic and perspective:
#   - i = 0 on N ranks gives the N = 1 image within 1/255 (each brick reads
#     its first segment's front value from its ghost layer): N = 3
#     orthographic, N = 4 perspective;
#   - --volume-interleave off at N = 4, i = 2 equals N = 1 (orthographic);
#   - the image is not post-classification's (the table is used);
#   - --renderer slices refuses it with one message and no image.
# About 15 s on 2 cores shared with other jobs. Needs $IVR_BUILD (ivr, ivr-compare) and $IVR_TMP.
set -eu
NAME=preintegrate
. tests/lib/mpi.sh
VOL="$T/vol.nrrd"
python3 tests/mpi/make_volume.py "$VOL" 61 48 40 1 1.2 0.8
printf '0 0 0 0 0\n50 0.3 0.5 1 0\n120 1 0.6 0.3 0.06\n255 1 1 0.9 0.5\n' > "$T/tf"
render() { # N OUT PROJ args...
    n=$1 out=$2 proj=$3
    shift 3
    p=""
    [ "$proj" = persp ] && p="--fov 35"
    timeout 120 $MPI -np "$n" "$IVR" "$VOL" --size 96x80 --ert 1 --tf "$T/tf" --view 45,35 \
        $p -o "$out.png" "$@" > "$out.log" 2>&1 || { cat "$out.log"; fail "ivr -np $n $proj $*"; }
}
same() { # REF OUT what
    $CMP "$1.png" "$2.png" --max-diff 1 > /dev/null || fail "$3: $($CMP "$1.png" "$2.png")"
}
PRE="--classification preintegrated"
for case in ortho:3 persp:4; do
    proj=${case%:*} ranks=${case#*:}
    render 1 "$T/ref_$proj" "$proj" $PRE
    render "$ranks" "$T/n${ranks}_$proj" "$proj" $PRE
    same "$T/ref_$proj" "$T/n${ranks}_$proj" "N=$ranks i=0 $proj"
    echo "preintegrated: i = 0 on N = $ranks equals N = 1 ($proj)"
done
render 4 "$T/ex_ortho" ortho $PRE -i 2 --volume-interleave off
same "$T/ref_ortho" "$T/ex_ortho" "N=4 i=2 --volume-interleave off ortho"
echo "preintegrated: exact mode N = 4 i = 2 equals N = 1 (ortho)"
render 1 "$T/post" ortho
if $CMP "$T/ref_ortho.png" "$T/post.png" --max-diff 2 > /dev/null; then
    fail "preintegrated equals post-classification within 2/255: $($CMP "$T/ref_ortho.png" "$T/post.png")"
fi
echo "preintegrated differs from post: $($CMP "$T/ref_ortho.png" "$T/post.png")"
refuses 60 "$T/bad.log" "$IVR" "$VOL" --renderer slices $PRE -o "$T/bad.png"
[ "$(grep -c '^ivr:' "$T/bad.log")" -eq 1 ] || { cat "$T/bad.log"; fail "slices: not one message"; }
grep -q "preintegrated is for the ray caster" "$T/bad.log" || { cat "$T/bad.log"; fail "slices: message"; }
[ ! -e "$T/bad.png" ] || fail "the refused run left an image"
echo "--renderer slices --classification preintegrated: refused with one message"
