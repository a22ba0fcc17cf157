#!/bin/sh
# ivr-roofline (tools/roofline/, docs/benchmarks.md: Roofline) stays honest;
# seconds (cold PoCL cache: about 4 s normal, 7 s ASan; warm: under 2 s):
# - --check: every microbenchmark's result on a tiny case (8^3 volume, 8x8
#   rays) equals the C reference (device kernels within 1e-4, the host
#   packet loop exactly), the bandwidth sum equals its closed form;
# - a timed run (--quick: tiny sizes) prints every figure `make bench`
#   reads, in the form its own parser (tools/bench-single.sh's roof) reads;
# - a kernel with a planted bug (a wrong corner row; a wrong transfer-
#   function pair) is refused with a message and prints no figure, so a
#   broken kernel cannot report a fast time;
# - a bad option and a missing kernels file exit non-zero with a message.
set -u
NAME=roofline
. tests/lib/tools.sh
ROOF="$BUILD/ivr-roofline"
CL=tools/roofline/roofline.cl

if "$ROOF" --check > "$DIR/check.log" 2>&1; then
    for w in gather composite packet packet-float read copy; do
        grep -q "^check $w: ok" "$DIR/check.log" || fail "--check: no 'check $w: ok': $(cat "$DIR/check.log")"
    done
    for w in packet packet-float; do
        grep -q "^check $w: ok (largest difference 0," "$DIR/check.log" ||
            fail "--check: the $w loop is not bit-identical to the reference: $(cat "$DIR/check.log")"
    done
else
    fail "--check failed: $(cat "$DIR/check.log")"
fi

# The figures, read by the parser make bench uses.
eval "$(grep '^roof()' tools/bench-single.sh)"
if "$ROOF" --quick --runs 3 > "$DIR/quick.log" 2>&1; then
    for w in gather composite packet packet-float read copy; do
        v=$(roof "$DIR/quick.log" "$w")
        awk -v v="$v" 'BEGIN { exit !(v + 0 > 0) }' || fail "no positive '$w' figure: $(cat "$DIR/quick.log")"
        # medians of --runs, of 5 at least for the bandwidth
        case $w in read | copy) runs="5: [0-9.]* [0-9.]* [0-9.]* [0-9.]*" ;; *) runs="3: [0-9.]* [0-9.]*" ;; esac
        grep -q "^roofline $w: [0-9.]* [MG][A-Za-z /]* (median of $runs [0-9.]*; " \
            "$DIR/quick.log" || fail "'$w' line not in the documented form: $(cat "$DIR/quick.log")"
    done
    [ "$(grep -c '^roofline load average: [0-9.]* [0-9.]* [0-9.]*$' "$DIR/quick.log")" -eq 2 ] ||
        fail "no load average before and after: $(cat "$DIR/quick.log")"
    grep -q '^roofline device: .*, [0-9]* compute units$' "$DIR/quick.log" || fail "no device line"
    grep -q '^roofline cpu: .*, [0-9]* cores, vector ISA [A-Za-z0-9-]*$' "$DIR/quick.log" ||
        fail "no CPU line: $(cat "$DIR/quick.log")"
    grep -q 'AVX-512\|AVX2\|scalar' "$DIR/quick.log" || fail "the packet line names no ISA"
else
    fail "--quick failed: $(cat "$DIR/quick.log")"
fi

# planted KERNEL-SED WHICH: the kernel with the plant is refused for WHICH.
planted() {
    sed "$1" "$CL" > "$DIR/planted.cl"
    cmp -s "$CL" "$DIR/planted.cl" && { fail "the plant '$1' changed nothing"; return; }
    if "$ROOF" --quick --runs 1 --kernels "$DIR/planted.cl" --only "$2" > "$DIR/planted.log" 2>&1; then
        fail "a kernel planted with '$1' was not refused"
    fi
    grep -q "ivr-roofline: $2: the result differs from the C reference" "$DIR/planted.log" ||
        fail "plant '$1': no message naming $2: $(cat "$DIR/planted.log")"
    grep -q "^roofline $2:" "$DIR/planted.log" && fail "plant '$1': a figure was printed anyway"
}
planted 's/w10 = roof_word(vol, base + dims.x)/w10 = roof_word(vol, base)/' gather
planted 's/roof_pair((__global const ulong \*)table, e \* 4 + p)/roof_pair((__global const ulong *)table, e * 4)/' composite

"$ROOF" --frobnicate > "$DIR/bad.log" 2>&1
[ $? -eq 2 ] && grep -q '^usage: ivr-roofline' "$DIR/bad.log" || fail "a bad option: $(cat "$DIR/bad.log")"
if "$ROOF" --check --kernels "$DIR/none.cl" > "$DIR/none.log" 2>&1; then
    fail "a missing kernels file was accepted"
fi
grep -q "cannot open the kernels $DIR/none.cl" "$DIR/none.log" || fail "missing kernels: $(cat "$DIR/none.log")"

if [ "$fails" -ne 0 ]; then
    echo "$fails failure(s)"
    exit 1
fi
echo "roofline: all checks passed"
