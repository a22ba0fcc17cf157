#!/bin/sh
# The benchmark tools (docs/paper.md) and ivr-compare, end to end:
# - ivr-bench runs a tiny sweep (64^3, 128x128, N = 1, 2, 3, 6, every i whose
#   2^i divides N, one run, no warm-up) with $IVR_BUILD/ivr; the CSV has the
#   documented columns, one row per point and run, and numbers that parse;
#   the busiest rank's compositing bytes are within its strategy's bound and
#   the strategy and the bound's model are named;
# - ivr-bench stops with a non-zero exit and a clear message when a run fails;
# - ivr-plot draws valid, non-empty PNGs and tables.md from that CSV;
# - ivr-quality (N = 2) prints a PSNR/SSIM table per filter, against i = 0 and
#   against the converged image (i = 0 too), and draws a montage;
# - ivr-compare: identical images give PSNR inf, all-100 against all-105 gives
#   10 log10(255^2 / 25) = 34.15 dB, different sizes exit 2 naming both sizes.
set -u
NAME=bench-tools
. tests/lib/tools.sh

# ---- ivr-bench: a tiny sweep --------------------------------------------
CSV="$DIR/bench.csv"
if ! $PY tools/ivr-bench --ivr "$BUILD/ivr" --convert "$BUILD/ivr-convert" --cache "$DIR/cache" \
    --ranks 1,2,3,6 --datasets hipip:64 --sizes 128 --shade on --runs 1 --no-warmup \
    --out "$CSV" >"$DIR/bench.log" 2>&1; then
    fail "ivr-bench sweep failed"
    cat "$DIR/bench.log"
fi
grep -q '^\[6/6\] .*elapsed .* left' "$DIR/bench.log" || fail "no progress line '[6/6] ... elapsed ... left'"
[ -f "$DIR/cache/hipip-64.nrrd" ] || fail "ivr-bench did not generate the volume into --cache"
$PY - "$CSV" <<'EOF' || fail "CSV schema"
import csv, math, sys
rows = list(csv.DictReader(open(sys.argv[1])))
stages = ["load", "upload", "render", "readback", "composite", "convert", "gather",
          "rearrange", "write", "total"]
numeric = (["voxels", "N", "i", "width", "height", "frames", "run", "cores",
            "frame_seconds", "wall_seconds", "cpu_min", "cpu_mean", "cpu_max",
            "composite_bytes_total", "composite_bytes_max_rank", "composite_bytes_bound_max_rank",
            "gather_bytes_total",
            "gather_bytes_max_rank", "voxels_per_rank_min", "voxels_per_rank_max", "samples",
            "load_imbalance", "compact_width", "compact_height"]
           + ["%s_%s" % (s, k) for s in stages for k in ("min", "mean", "max")])
need = numeric + ["dataset", "dims", "shade", "host", "composite", "composite_bound",
                  "composite_transport"]
missing = [c for c in need if c not in rows[0]] if rows else need
assert not missing, "missing columns: %s" % missing
assert len(rows) == 6, "%d rows, want 6 points x 1 run" % len(rows)
for r in rows:
    for c in numeric:
        v = float(r[c])
        assert math.isfinite(v) and v >= 0, "%s=%r" % (c, r[c])
    assert r["dataset"] == "hipip" and r["dims"] == "64x64x64", r
    assert r["shade"] == "on" and r["width"] == r["height"] == "128", r
    assert float(r["samples"]) > 0 and float(r["render_max"]) > 0
points = sorted((int(r["N"]), int(r["i"])) for r in rows)
assert points == [(1, 0), (2, 0), (2, 1), (3, 0), (6, 0), (6, 1)], points
for r in rows:  # one group composites nothing; several do, within the bound
    n, i = int(r["N"]), int(r["i"])
    sent = float(r["composite_bytes_total"])
    assert (sent == 0) == (n >> i == 1), (n, i, sent)
    most, bound = float(r["composite_bytes_max_rank"]), float(r["composite_bytes_bound_max_rank"])
    assert most <= bound, (n, i, most, bound)
    if n >> i > 1:
        assert 0 < most and r["composite"] in ("bswap", "radix-k", "direct-send"), r["composite"]
        want = "Ma et al. 1994" if r["composite"] == "bswap" else "Peterka et al. 2009"
        assert r["composite_bound"] == want, (r["composite"], r["composite_bound"])
print("CSV: %d rows, %d columns" % (len(rows), len(rows[0])))
EOF

# A failing run stops the sweep with a message naming the point.
if $PY tools/ivr-bench --ivr /bin/false --convert "$BUILD/ivr-convert" --cache "$DIR/cache" \
    --ranks 1 --datasets hipip:64 --sizes 16 --shade on --runs 1 --no-warmup \
    --out "$DIR/fail.csv" >"$DIR/fail.log" 2>&1; then
    fail "ivr-bench exited 0 although ivr failed"
fi
grep -q 'ivr-bench: error: point 1 of 1.*run failed' "$DIR/fail.log" ||
    fail "no clear failure message: $(cat "$DIR/fail.log")"
[ ! -e "$DIR/fail.csv" ] || fail "a failed sweep left a finished CSV"

# ---- ivr-plot -------------------------------------------------------------
is_png() { # FILE: PNG signature, an IHDR and an IEND, more than 1 KiB
    $PY - "$1" <<'EOF'
import sys
d = open(sys.argv[1], "rb").read()
ok = len(d) > 1024 and d[:8] == b"\x89PNG\r\n\x1a\n" and d[12:16] == b"IHDR" and d[-8:-4] == b"IEND"
sys.exit(0 if ok else 1)
EOF
}
if $PY tools/ivr-plot "$CSV" --out-dir "$DIR/plots" >"$DIR/plot.log" 2>&1; then
    for f in speedup breakdown composite bytes; do
        png="$DIR/plots/$f-hipip-64-128x128-shaded.png"
        is_png "$png" || fail "$png is not a valid non-empty PNG"
    done
    is_png "$DIR/plots/imbalance-128x128-shaded.png" || fail "imbalance PNG"
    grep -q '^| 6 | ' "$DIR/plots/tables.md" || fail "tables.md has no N=6 row"
    grep -q 'Table 3' "$DIR/plot.log" || fail "ivr-plot did not print the tables"
else
    fail "ivr-plot failed"
    cat "$DIR/plot.log"
fi

# ---- ivr-quality ----------------------------------------------------------
if $PY tools/ivr-quality --ivr "$BUILD/ivr" --convert "$BUILD/ivr-convert" \
    --compare "$BUILD/ivr-compare" --cache "$DIR/cache" --ranks 2 --datasets hipip:64 \
    --size 64 --filters opacity,none --out-dir "$DIR/quality" >"$DIR/quality.log" 2>&1; then
    for f in opacity none; do
        grep -q "^| hipip | 64x64x64 | $f | 1 | [0-9.]* | [0-9.]* | [0-9]* | [0-9.]* | [0-9.]* |\$" \
            "$DIR/quality.log" ||
            fail "no PSNR/SSIM row (against i = 0 and converged) for --filter $f at i=1: $(cat "$DIR/quality.log")"
        grep -q "^| hipip | 64x64x64 | $f | 0 | | | | [0-9.]* | [0-9.]* |\$" "$DIR/quality.log" ||
            fail "no i = 0 row against the converged image for --filter $f: $(cat "$DIR/quality.log")"
    done
    is_png "$DIR/quality/montage.png" || fail "montage is not a valid PNG"
else
    fail "ivr-quality failed"
    cat "$DIR/quality.log"
fi

# ---- ivr-compare ------------------------------------------------------------
CMP="$BUILD/ivr-compare"
$PY - "$DIR" <<'EOF' || fail "could not write the test PNGs"
import struct, sys, zlib
def png(path, w, h, value):  # 8-bit RGB, every channel = value
    raw = b"".join(b"\0" + bytes([value]) * (3 * w) for _ in range(h))
    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d))
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
                + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))
d = sys.argv[1]
png(d + "/a100.png", 8, 6, 100)
png(d + "/b105.png", 8, 6, 105)
png(d + "/c.png", 5, 3, 100)
EOF
out=$("$CMP" "$DIR/a100.png" "$DIR/a100.png" 2>&1) || fail "identical images: exit $?: $out"
echo "$out" | grep -q 'PSNR inf' || fail "identical images: '$out', want PSNR inf"
out=$("$CMP" "$DIR/a100.png" "$DIR/b105.png" 2>&1)
echo "$out" | grep -q 'PSNR 34\.15 dB' || fail "100 vs 105: '$out', want PSNR 34.15 dB"
echo "$out" | grep -q 'max channel difference 5' || fail "100 vs 105: '$out', want max difference 5"
"$CMP" "$DIR/a100.png" "$DIR/c.png" >"$DIR/size.out" 2>&1
rc=$?
[ "$rc" -eq 2 ] || fail "different sizes: exit $rc, want 2"
if ! grep -q '8x6' "$DIR/size.out" || ! grep -q '5x3' "$DIR/size.out"; then
    fail "different sizes: message does not name 8x6 and 5x3: $(cat "$DIR/size.out")"
fi

if [ "$fails" -ne 0 ]; then
    echo "$fails failure(s)"
    exit 1
fi
echo "bench: all checks passed"
