#!/bin/sh
# tools/ivr-costmodel (docs/paper.md: A cost model of one frame) with fixed
# constants, against values computed by hand; about 2 s, no MPI, no ivr:
# - binary swap on 2 and 8 groups at 1024x1024 sends per rank exactly Ma's
#   count, sum over rounds of 16 + 16 P / 2^(s+1) (P = 1024^2 pixels), the
#   bound ivr's statistics give (docs/design.md: Compositing); radix-k on 12
#   groups (rounds 2, 2, 3, bands of floor(j n / k) rows) the busiest rank's
#   count; a region of fewer rows than pieces is cut into strips of
#   columns; auto picks direct send at 8, binary swap at 32, radix-k at 24;
# - the render, composite, gather stages at N = 2 and 8 on this machine's
#   transport and on the Blue Gene/P network are the hand-computed seconds;
# - validate reads an ivr-bench CSV and prints predicted / measured ratios;
# - a non-numeric N, 2^i not dividing N, bswap on 12 groups, a constants
#   file missing a key or holding a non-number, a CSV that is not
#   ivr-bench's and calibration without its benchmark programs are refused
#   with a message.
set -u
NAME=costmodel
. tests/lib/tools.sh
CM="$PY tools/ivr-costmodel"
K="$DIR/constants.json"
cat > "$K" <<'EOF'
{"cores": 2, "alpha_s": 1e-5, "beta_s_per_byte": 1e-9, "copy_s_per_byte": 1e-9, "sync_s": 1e-4, "gather_sync_s": 2e-4, "member_overhead": 0.25,
 "blend_s_per_pixel": 2e-9, "pack_s_per_pixel": 1e-9, "readback_s_per_pixel": 1e-9,
 "convert_s_per_pixel": 2e-9, "samples_per_second_core": 1e8, "thread_efficiency": 0.5,
 "samples_per_pixel": 32, "ert_loss": 1.0, "imbalance": 0, "coverage": 1}
EOF

# point OUTFILE ARGS...: the model's key=value lines
point() {
    out=$1
    shift
    $CM point --constants "$K" "$@" > "$DIR/$out" 2>&1 || fail "point $*: $(cat "$DIR/$out")"
}
# expect OUTFILE KEY VALUE: KEY's value equals VALUE to 1e-9 relative
expect() {
    got=$(sed -n "s/^$2=//p" "$DIR/$1")
    $PY -c "import sys; g, w = float(sys.argv[1]), float(sys.argv[2]); \
sys.exit(0 if abs(g - w) <= 1e-9 * max(abs(w), 1e-30) else 1)" "${got:-nan}" "$3" ||
        fail "$1: $2 = ${got:-missing}, expected $3"
}
expect_text() {
    grep -qx "$2=$3" "$DIR/$1" || fail "$1: expected $2=$3, got: $(grep "^$2=" "$DIR/$1")"
}

# Binary swap, Ma's count: N = 2: 16 + 16 * 1024 * 512; N = 8: three rounds.
point n2 --ranks 2 --size 1024 --composite bswap
expect_text n2 composite_bytes_bound_max_rank $((16 + 16 * 1024 * 512))
point n8 --ranks 8 --size 1024 --composite bswap
expect_text n8 composite_bytes_bound_max_rank $((3 * 16 + 16 * (524288 + 262144 + 131072)))
# Radix-k on 12 groups: 512 rows, 256 rows, then 256 rows in bands 85, 85,
# 86: the busiest keeps 85 and gives 85 + 86.
point n12 --ranks 12 --size 1024 --composite radix-k
expect_text n12 composite_bytes_bound_max_rank \
    $((16 + 16 * 512 * 1024 + 16 + 16 * 256 * 1024 + 2 * 16 + 16 * 171 * 1024))
# Fewer rows than pieces: strips of columns (1024x2 on 4 groups: one row,
# then half a row).
point strip --ranks 4 --size 1024x2 --composite bswap
expect_text strip composite_bytes_bound_max_rank $((16 + 16 * 1024 + 16 + 16 * 512))
point auto8 --ranks 8 --size 1024
expect_text auto8 dominant render
grep -q 'strategy=direct-send' "$DIR/auto8" || fail "auto at 8 groups is not direct send"
point auto32 --ranks 32 --size 1024 --network bgp
grep -q 'strategy=bswap' "$DIR/auto32" || fail "auto at 32 groups is not binary swap"
point auto24 --ranks 24 --size 1024 --network bgp
grep -q 'strategy=radix-k' "$DIR/auto24" || fail "auto at 24 groups is not radix-k"
# i = 3 on 8 ranks: one group, nothing composited, a 256x512 compact image.
point i3 --ranks 8 --size 1024 --interleave 3
expect_text i3 composite_bytes_bound_max_rank 0
expect i3 readback_s "$($PY -c 'print(256 * 512 * 1e-9 * 4)')"

# Stages by hand. Render: 32 samples a pixel x 1024^2 x min(1 + 1,
# G^(1/3)) x (1 + 0.25 i) / stride, over N ranks at 1e8 samples/s a core,
# time-shared N / 2 on 2 cores.
expect n2 render_s "$($PY -c 'print(32 * 1024**2 * 2 ** (1 / 3) / 2 / 1e8)')"
expect n8 render_s "$($PY -c 'print(32 * 1024**2 * 2 / 8 / (1e8 / 4))')"
expect i3 render_s "$($PY -c 'print(32 * 1024**2 * 1.75 / 2 / 8 / (1e8 / 4))')"
point n64 --ranks 64 --size 1024 --network bgp
expect n64 render_s "$($PY -c 'print(32 * 1024**2 * 2 / 64 / 1e8)')"
point n4 --ranks 4 --size 1024
expect n4 render_s "$($PY -c 'print(32 * 1024**2 * 4 ** (1 / 3) / 4 / (1e8 / 2))')"
# The in-place waits are not stretched: 3 rounds x sync, one gather wait.
expect n8 composite_network_s 3e-4
expect n8 gather_s 2e-4
# Readback: the brick's rectangle, 8^(-2/3) of the image, time-shared 4 ways.
expect n8 readback_s "$($PY -c 'print(1024**2 / 4 * 1e-9 * 4)')"
# The bgp network's figures as parameters: 1 us, 1000 MB/s.
point bgp8b --ranks 8 --size 1024 --network bgp --composite bswap --bgp-alpha 1e-6 --bgp-bandwidth 1000
expect bgp8b gather_s "$($PY -c 'print(10 * 1e-6 + 7 * (3 * 1024**2 // 8 + 24) / 1e9)')"
# One rank on 2 cores: 2 threads at efficiency 0.5.
point n1 --ranks 1 --size 1024
expect n1 render_s "$($PY -c 'print(32 * 1024**2 / 1.5e8)')"
expect_text n1 composite_bytes_bound_max_rank 0
# In place, N = 2: one round, sync + the other half's 512 x 1024 pixels
# blended (coverage 1: a half-volume brick covers the image).
expect n2 composite_s "$($PY -c 'print(1e-4 + 512 * 1024 * 2e-9)')"
expect n2 convert_s "$($PY -c 'print(512 * 1024 * 2e-9)')"
# Blue Gene/P, N = 8, binary swap: gather = (7 + 3) alpha + 7 tiles of
# 3 * 1024^2 / 8 + 24 bytes at 375 MB/s; rearrange 3 * 1024^2 copied bytes.
point bgp8 --ranks 8 --size 1024 --network bgp --composite bswap
expect bgp8 gather_s "$($PY -c 'print(10 * 3e-6 + 7 * (3 * 1024**2 // 8 + 24) / 375e6)')"
expect bgp8 rearrange_s "$($PY -c 'print(3 * 1024**2 * 1e-9)')"
# N = 2 over messages: alpha + (16 + 16 * 512 * 1024) beta + pixels (blend + pack).
point msg2 --ranks 2 --size 1024 --network this --transport messages --composite bswap
expect msg2 composite_s "$($PY -c 'print(1e-5 + (16 + 16 * 512 * 1024) * 1e-9 + 512 * 1024 * 3e-9)')"

# validate: a one-point CSV, predicted against measured.
cat > "$DIR/v.csv" <<'EOF'
N,i,width,height,loadavg,render_max,readback_max,composite_max,convert_max,gather_max,rearrange_max,frame_seconds,composite_bytes_max_rank,composite_bytes_bound_max_rank
2,0,1024,1024,1.5,0.262144,0.001,0.002,0.001,0.0001,0,0.266,1000000,8388624
EOF
if $CM validate --constants "$K" "$DIR/v.csv" > "$DIR/v.log" 2>&1; then
    grep -q '^| 2 | 0 | 1024x1024 | direct-send | 211.4 ms / 262.1 ms (0.81) | ' "$DIR/v.log" ||
        fail "validate: no render cell with ratio 0.81: $(cat "$DIR/v.log")"
    grep -q ' | 8388624 = measured |$' "$DIR/v.log" ||
        fail "validate: the bound is not the measured one: $(cat "$DIR/v.log")"
else
    fail "validate failed: $(cat "$DIR/v.log")"
fi

# Refusals: a message naming the problem, a non-zero exit.
# refused LOG PATTERN ARGS...
refused() {
    log=$1 pattern=$2
    shift 2
    if $CM "$@" > "$DIR/$log" 2>&1; then
        fail "accepted: $*"
    elif ! grep -q "$pattern" "$DIR/$log"; then
        fail "$*: no message '$pattern': $(cat "$DIR/$log")"
    fi
}
refused nonnum "ranks must be a positive integer, not 'eight'" point --constants "$K" --ranks eight --size 1024
refused zero "ranks must be a positive integer, not '0'" point --constants "$K" --ranks 0 --size 1024
refused divide "2^i = 4 members must divide N = 6" point --constants "$K" --ranks 6 --size 256 --interleave 2
refused bswap12 "bswap needs a power-of-two number of groups, not 12" point --constants "$K" --ranks 12 --size 256 --composite bswap
refused inter "interleave takes i >= 0 values separated by commas, not 'x'" predict --constants "$K" --interleave 0,x
refused bw "bgp-bandwidth must be > 0" radix-k --constants "$K" --bgp-bandwidth 0
refused sizes "sizes must be a positive integer, not 'big'" predict --constants "$K" --sizes 1024,big
$PY -c "import json, sys; c = json.load(open(sys.argv[1])); del c['samples_per_pixel']; \
json.dump(c, open(sys.argv[2], 'w'))" "$K" "$DIR/missing.json"
refused missing "lacks samples_per_pixel" point --constants "$DIR/missing.json" --ranks 2 --size 64
sed 's/"alpha_s": 1e-5/"alpha_s": "fast"/' "$K" > "$DIR/text.json"
refused text "alpha_s must be a number >= 0, not 'fast'" point --constants "$DIR/text.json" --ranks 2 --size 64
refused nopp "is missing or not executable (make build/opt/ivr-bench-pingpong builds it)" calibrate --pingpong "$DIR/none" --out "$DIR/c.json"
[ ! -e "$DIR/c.json" ] || fail "calibrate left a constants file behind after failing"
echo "a,b" > "$DIR/other.csv"
refused notcsv "is not an ivr-bench CSV" validate --constants "$K" "$DIR/other.csv"
refused nofile "cannot read constants file" point --constants "$DIR/none.json" --ranks 2 --size 64

[ "$fails" -eq 0 ] || exit 1
echo "costmodel: all checks passed"
