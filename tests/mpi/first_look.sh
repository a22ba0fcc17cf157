#!/bin/sh
# The default transfer function, --tf auto, shows the data on the first try
# (docs/design.md: Transfer functions): on an MRI-like head (a zero
# background with noise, dim brain, a bright scalp shell, five outliers)
# and a CT-like body (air, soft tissue, a bone ring), both made here
# (tests/mpi/first_look_volume.py), the background is found at the low end
# and left out, the share of lit pixels and their mean brightness reach
# the bars (and the lit share stays below the fog's), and the mean
# brightness with --tf grey falls below the bar; the head converted to
# float data (ivr-convert --type float) passes the same bars.
# Measured at 128x128 (load 2.9 on 2 cores, which does not matter: no
# timing): MRI auto lit 0.5667, mean 0.3906, grey mean 0.2670; CT auto lit
# 0.4009, mean 0.3052, grey mean 0.2647. Bars: the measured figures less
# about 0.03. The default's transfer function is the same on 1 and 4 ranks
# at i = 0 and i = 1 (--stats' transfer_function, exactly), and its image
# on 4 ranks at i = 0 equals 1 rank's (--ert 1, within 1 grey level).
# Needs $IVR_BUILD and $IVR_TMP; run by tests/run-tests.sh.
set -eu
NAME=first_look
. tests/lib/mpi.sh
VOL=tests/mpi/first_look_volume.py
render() { # VOL N I OUT args...
    vol=$1 n=$2 i=$3 out=$4
    shift 4
    timeout 300 $MPI -np "$n" "$IVR" "$vol" -i "$i" --size 128x128 --ert 1 \
        --stats "$out.json" -o "$out.png" "$@" > "$out.log" 2>&1 || { cat "$out.log"; fail "ivr -np $n -i $i $*"; }
}
at_least() { # WHAT GOT BAR
    python3 -c "import sys; sys.exit(0 if float(sys.argv[1]) >= float(sys.argv[2]) else 1)" "$2" "$3" ||
        fail "$1: $2 is below the bar $3"
    echo "$1: $2 >= $3"
}
below() { # WHAT GOT BAR
    python3 -c "import sys; sys.exit(0 if float(sys.argv[1]) < float(sys.argv[2]) else 1)" "$2" "$3" ||
        fail "$1: $2 is not below $3 (the bar does not tell the default from grey)"
    echo "$1: $2 < $3"
}
tf_of() { json "$1" "s['transfer_function']"; }

check() { # KIND LIT_BAR MEAN_BAR EDGE_LO EDGE_HI LIT_MAX
    kind=$1 lit_bar=$2 mean_bar=$3 edge_lo=$4 edge_hi=$5 lit_max=$6
    [ -f "$T/$kind.nrrd" ] || python3 "$VOL" "$kind" "$T/$kind.nrrd"
    render "$T/$kind.nrrd" 1 0 "$T/${kind}_1"
    render "$T/$kind.nrrd" 1 0 "$T/${kind}_grey" --tf grey
    set -- $(python3 "$VOL" look "$T/${kind}_1.png")
    lit=$1 mean=$2
    at_least "$kind auto lit share" "$lit" "$lit_bar"
    below "$kind auto lit share (no fog)" "$lit" "$lit_max"
    at_least "$kind auto mean brightness" "$mean" "$mean_bar"
    [ "$(json "$T/${kind}_1.json" "s['transfer_function']['name']")" = auto ] || fail "the default is not auto"
    [ "$(json "$T/${kind}_1.json" "s['transfer_function']['background']")" = low ] ||
        fail "$kind: background not found at the low end: $(tf_of "$T/${kind}_1.json")"
    edge=$(json "$T/${kind}_1.json" "s['transfer_function']['edge']")
    at_least "$kind background edge" "$edge" "$edge_lo"
    below "$kind background edge" "$edge" "$edge_hi"
    # The same transfer function at every N and i; the same image at i = 0.
    for cfg in "4 0" "4 1"; do
        set -- $cfg
        render "$T/$kind.nrrd" "$1" "$2" "$T/${kind}_$1_$2"
        [ "$(tf_of "$T/${kind}_$1_$2.json")" = "$(tf_of "$T/${kind}_1.json")" ] ||
            fail "$kind: the transfer function at N=$1 i=$2 differs: $(tf_of "$T/${kind}_$1_$2.json")"
    done
    $CMP "$T/${kind}_1.png" "$T/${kind}_4_0.png" --max-diff 1 > /dev/null ||
        fail "$kind: N=4 differs from N=1: $($CMP "$T/${kind}_1.png" "$T/${kind}_4_0.png")"
}

# KIND LIT_BAR MEAN_BAR, the background's edge: above the background's top
# (MRI noise 24, CT air -976), at most the foreground's bottom (MRI skull
# 60, CT soft tissue 20); and LIT_MAX, the head's or body's share of the
# image and a little more (a background left in fogs the whole image: the
# MRI's lit share was 0.969 when it was).
check mri 0.53 0.36 24 60 0.62
# The same head as float data: the marks come from the keyed bins (measured:
# lit 0.5665, mean 0.3900, edge 46.28).
"$B/ivr-convert" "$T/mri.nrrd" "$T/mri_float.nrrd" --type float > "$T/convert.log" 2>&1 ||
    { cat "$T/convert.log"; fail "ivr-convert --type float"; }
check mri_float 0.53 0.36 24 60 0.62
check ct 0.37 0.28 -976 20 0.45
set -- $(python3 "$VOL" look "$T/mri_grey.png")
below "mri grey mean brightness" "$2" 0.36
set -- $(python3 "$VOL" look "$T/ct_grey.png")
below "ct grey mean brightness" "$2" 0.28
echo "PASS first_look"
