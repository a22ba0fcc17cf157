#!/bin/sh
# Advice that runs: for a volume it cannot read, ivr prints the conversion
# command, and that command, run verbatim (ivr-convert on PATH), converts
# the file; ivr renders the result. A 4-D oblique NIfTI gets
# `--volume 0 --oblique resample` (without them ivr-convert refuses it), and
# an output name beside it that is free (an existing NAME.nrrd is kept, the
# command writes NAME-1.nrrd); a DICOM file gets dcm2niix with its real
# folder (not a placeholder), then an ivr-convert command that runs on what
# dcm2niix would write (a 3-D NIfTI stands in: dcm2niix is not needed).
set -u
NAME=advice
. tests/lib/tools.sh
ABS_BUILD=$(cd "$BUILD" && pwd)
IVR_BIN="$ABS_BUILD/ivr"
LIT="$(pwd)/tests/mpi/fill_volume.py"
# printed FILE...: ivr's message for FILE, and the n-th `command` in it
advice() { # VOLUME -> the whole message on stdout
    if "$IVR_BIN" "$1" -o shot.png > advice.out 2> advice.err; then
        fail "ivr accepted $1"
    fi
    cat advice.err
}
command_of() { # MESSAGE N -> the N-th backquoted command
    printf '%s\n' "$1" | awk -v n="$2" -F'`' '{ print $(2 * n) }'
}
render_ok() { # NRRD
    "$IVR_BIN" "$1" --size 64x64 --tf bright.txt -o "$1.png" > render.log 2>&1 || { cat render.log; fail "ivr $1"; return; }
    lit=$($PY "$LIT" lit "$1.png")
    awk -v l="$lit" 'BEGIN { exit !(l > 0.1) }' || fail "$1 renders $lit lit pixels"
}
cd "$DIR" || exit 1
export PATH="$ABS_BUILD:$PATH"
printf '0 1 1 1 0\n10 1 1 1 1\n100 1 1 1 1\n' > bright.txt # the blob's 0..100 opaque white

# A 4-D oblique NIfTI, with a name that needs quoting and an output name taken.
$PY "$OLDPWD/tests/tools/advice_nifti.py" "dwi scan.nii.gz"
echo keep > "dwi scan.nrrd"
msg=$(advice "dwi scan.nii.gz")
echo "ivr said: $msg"
cmd=$(command_of "$msg" 1)
[ "$cmd" = "ivr-convert 'dwi scan.nii.gz' 'dwi scan-1.nrrd' --volume 0 --oblique resample" ] ||
    fail "4-D oblique NIfTI: command '$cmd'"
if ivr-convert "dwi scan.nii.gz" plain.nrrd > plain.log 2>&1; then fail "ivr-convert took the 4-D oblique file without options"; fi
eval "$cmd" > conv.log 2>&1 || { cat conv.log; fail "the printed command failed: $cmd"; }
[ "$(cat "dwi scan.nrrd")" = keep ] || fail "the printed command overwrote dwi scan.nrrd"
[ -f "dwi scan-1.nrrd" ] && render_ok "dwi scan-1.nrrd"

# A DICOM file in a folder with a space: the folder, then the NIfTI step.
mkdir -p "ct 1" && : > "ct 1/IM0001.dcm"
msg=$(advice "ct 1/IM0001.dcm")
echo "ivr said: $msg"
echo "$msg" | grep -q FOLDER && fail "DICOM advice prints a FOLDER placeholder"
[ "$(command_of "$msg" 1)" = "dcm2niix -z y -f volume -o . 'ct 1'" ] || fail "dcm2niix command '$(command_of "$msg" 1)'"
$PY "$OLDPWD/tests/tools/advice_nifti.py" volume.nii.gz --plain # what dcm2niix writes
cmd=$(command_of "$msg" 2)
eval "$cmd" > conv2.log 2>&1 || { cat conv2.log; fail "the printed command failed: $cmd"; }
[ -f volume.nrrd ] && render_ok volume.nrrd
msg=$(advice "ct 1/IM0001.dcm") # volume.nrrd exists now
[ "$(command_of "$msg" 2)" = "ivr-convert volume.nii.gz volume-1.nrrd" ] || fail "second DICOM advice: '$(command_of "$msg" 2)'"
[ "$fails" -eq 0 ] || { echo "$fails failure(s)"; exit 1; }
echo "advice: every printed command ran and its output rendered"
