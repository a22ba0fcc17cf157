#!/bin/sh
# The manual's command examples (README.md and docs/*.md), run: every line
# of a ```sh block that runs ivr or ivr-convert is either run here, on small
# stand-ins for the files it
# names (tests/tools/readme_make_inputs.py, tests/mpi/make_volume.py,
# tests/mpi/hdf5_volume.py) with
# its sizes scaled down by the substitutions below, and must exit 0 and
# write what it names; or is listed below as run by another test or not
# runnable here, with the reason. A new example that is neither fails this
# test, so the manual's commands and the program cannot drift apart.
set -u
NAME=readme-examples
. tests/lib/tools.sh
ROOT=$(pwd)
IVR_BIN="$ROOT/$BUILD/ivr"
CONVERT="$ROOT/$BUILD/ivr-convert"

# The examples: ```sh blocks, continuation lines joined, comments dropped.
awk '/^```/ { inblock = ($0 == "```sh"); next }
     inblock { line = line $0; if (sub(/\\$/, "", line)) next; print line; line = "" }' README.md docs/*.md |
    sed 's/[[:space:]][[:space:]]*#.*$//; s/^[[:space:]]*//' |
    grep -E '(^|[ /])(ivr|ivr-convert) ' > "$DIR/examples.txt"

# Not run here, and why (a pattern per line: grep -E).
cat > "$DIR/elsewhere.txt" <<'LIST'
datasets/mri-brain\.nrrd	needs the Colin27 dataset from Debian's package (make datasets); make demo renders it
--hostfile	run as written, with the fake nodes substituted, by tests/cluster/hostfile.sh
^srun 	needs a Slurm cluster
LIST

python3 tests/tools/readme_make_inputs.py "$DIR" || fail "readme_make_inputs.py"
# The HDF5 examples' files (h5py: Debian's python3).
$PY tests/mpi/hdf5_volume.py pair "$DIR/run.h5" "$DIR/run-h5.nrrd" float32 chunked little attrs &&
    $PY tests/mpi/hdf5_volume.py pair "$DIR/wavelet.vtkhdf" "$DIR/w.nrrd" float32 contiguous \
        little vtkhdf || fail "hdf5_volume.py"
python3 tests/mpi/make_volume.py "$DIR/vol.nrrd" 48 40 32 || fail "make_volume.py"

# Scaled: a 48x40x32 volume, 64x64 images, 4 steps of 24^3, 16^3 stand-ins.
scale() {
    sed -e "s|\./ivr-convert |$CONVERT |g" -e "s|\./ivr |$IVR_BIN |g" \
        -e 's|VOLUME\.nrrd|vol.nrrd|g' \
        -e 's|--size [0-9]*x[0-9]*|--size 64x64|g' \
        -e 's|shock-series:256:100|shock-series:24:4|g' \
        -e 's|--steps 0:99:5|--steps 0:3:2|g' -e 's|--steps 0:99|--steps 0:3|g' \
        -e 's|skull:256|skull:32|g' \
        -e 's|--dims 256,256,128|--dims 16,16,8|g' \
        -e 's|--crop 0,0,10,256,256,200|--crop 0,0,2,16,16,10|g'
}
# What a command writes: -o's value, else ivr-convert's second operand.
output_of() {
    echo "$1" | awk '{ for (i = 1; i < NF; i++) if ($i == "-o") { print $(i + 1); exit } }
        $1 ~ /ivr-convert$/ && $2 !~ /^-/ && $3 !~ /^-/ { print $3; exit }
        $1 ~ /ivr-convert$/ && $2 == "--generate" { print $4; exit }' | tr -d "'"
}
# The output, or the numbered frames or steps that stand for a pattern.
written() {
    case $1 in
    *%*) [ -s "$(printf "$1" 0)" ] ;;
    *) [ -s "$1" ] || ls "${1%.*}"_[0-9]*."${1##*.}" > /dev/null 2>&1 ;;
    esac
}

ran=0 elsewhere=0
cd "$DIR" || exit 1
while IFS= read -r example; do
    why=$(awk -F'\t' -v e="$example" '$1 != "" && e ~ $1 { print $2; exit }' elsewhere.txt)
    if [ -n "$why" ]; then
        echo "not run here: $example ($why)"
        elsewhere=$((elsewhere + 1))
        continue
    fi
    # steps.txt: one volume a line, the series the shock example wrote.
    case $example in *steps.txt*) ls run_00*.nrrd > steps.txt ;; esac
    cmd=$(echo "$example" | scale)
    out=$(output_of "$cmd")
    if ! timeout 300 sh -c "$cmd" < /dev/null > example.log 2>&1; then
        cat example.log
        fail "README example failed: $example (run as: $cmd)"
    elif [ -n "$out" ] && ! written "$out"; then
        fail "README example wrote no $out: $example"
    elif [ -z "$out" ] && [ ! -s example.log ]; then
        fail "README example printed nothing and names no output: $example"
    else
        echo "ok: $example"
    fi
    ran=$((ran + 1))
done < examples.txt
cd "$ROOT" || exit 1
[ "$ran" -ge 12 ] || fail "only $ran README examples were run (the extraction lost some?)"
echo "readme-examples: $ran run, $elsewhere run elsewhere or not runnable here"
[ "$fails" -eq 0 ] || exit 1
echo "readme-examples: all checks passed"
