#!/bin/sh
# --mem-limit against the memory model (host/run/memory.h; docs/memory.md
# rank) on 4 ranks, uint8 at i = 0 and 2, uint16 at i = 1 and uint8 at i = 2
# with the opacity filter (ASan: uint8 at i = 2 and uint16 at i = 1): the
# statistics give every part of the model
# per rank; the volume part is the held bytes and the load staging part is
# what the load really allocated, to the byte; the frame buffers the ranks
# allocated are within the model's; --mem-limit of exactly the largest
# model peak renders the same image as no limit, one byte less is refused
# on every rank before the load with one message that names the peak, the
# phase's parts and a limit that fits, and leaves no image.
set -eu
NAME=memlimit
. tests/lib/mpi.sh
python3 tests/mpi/make_volume.py "$T/u8.nrrd" 40 36 30
python3 tests/mpi/make_volume.py "$T/u16.nrrd" 40 36 30 --type uint16
cases="u8:0:tent u8:2:tent u16:1:tent u8:2:opacity"
case "$B" in *asan*) cases="u8:2:tent u16:1:tent" ;; esac
for c in $cases; do
    vol=${c%%:*} rest=${c#*:}
    i=${rest%%:*} filter=${rest#*:}
    args="$T/$vol.nrrd -i $i --filter $filter --size 64x48"
    timeout 120 $MPI -np 4 "$IVR" $args -o "$T/free.png" --stats "$T/free.json" > "$T/free.log" 2>&1 ||
        { cat "$T/free.log"; fail "$c: the run without a limit failed"; }
    peak=$(json "$T/free.json" "int(s['memory_model_bytes_per_rank']['peak']['max'])")
    [ "$(json "$T/free.json" "s['memory_model_bytes_per_rank']['volume'] == s['volume_bytes_per_rank']")" = True ] ||
        fail "$c: the model's volume part is not the held bytes"
    [ "$(json "$T/free.json" "s['memory_model_bytes_per_rank']['load_staging'] == s['load_staging_bytes_per_rank']")" = True ] ||
        fail "$c: the model's load staging is not what the load allocated"
    [ "$(json "$T/free.json" "s['frame_buffer_bytes_per_rank']['max'] <= sum(s['memory_model_bytes_per_rank'][k]['max'] for k in ('images', 'compositing', 'gather')) and s['frame_buffer_bytes_per_rank']['min'] > 0")" = True ] ||
        fail "$c: the frame buffers exceed the model's"
    [ "$(json "$T/free.json" "s['memory_model_bytes_per_rank']['runtime']['max'] == 32 << 20")" = True ] ||
        fail "$c: the runtime allowance is not 32 MiB"
    if [ "$vol" = u16 ]; then # each rank scans a quarter, 2 bytes a voxel, and 64 Ki bins
        [ "$(json "$T/free.json" "s['memory_model_bytes_per_rank']['range_scan'] == {'min': 40 * 36 * 30 // 4 * 2 + 65536 * 8, 'max': 40 * 36 * 30 // 4 * 2 + 65536 * 8}")" = True ] ||
            fail "$c: the value-range scan part"
    fi
    timeout 120 $MPI -np 4 "$IVR" $args --mem-limit "$peak" -o "$T/at.png" --stats "$T/at.json" > "$T/at.log" 2>&1 ||
        { cat "$T/at.log"; fail "$c: --mem-limit $peak (the model's peak) was refused"; }
    "$CMP" "$T/free.png" "$T/at.png" > /dev/null || fail "$c: the image changed under --mem-limit"
    [ "$(json "$T/at.json" "int(s['mem_limit_bytes'])")" = "$peak" ] || fail "$c: mem_limit_bytes"
    rm -f "$T/below.png"
    status=0
    timeout 120 $MPI -np 4 "$IVR" $args --mem-limit $((peak - 1)) -o "$T/below.png" > "$T/below.log" 2>&1 || status=$?
    [ "$status" -ne 0 ] || fail "$c: --mem-limit $((peak - 1)) did not refuse"
    [ "$status" -ne 124 ] || fail "$c: the refusal hung"
    [ "$(grep -c '^ivr:' "$T/below.log")" -eq 1 ] || { cat "$T/below.log"; fail "$c: not one message"; }
    grep -q "would need $peak bytes (.* MiB) at its peak, more than the --mem-limit of $((peak - 1)) bytes" "$T/below.log" ||
        { cat "$T/below.log"; fail "$c: the message does not name the peak and the limit"; }
    grep -q "during the \(load\|frames\): volume share [0-9]* + .*, plus the runtime allowance 33554432; --mem-limit $peak would fit every rank, or \(about [0-9]* ranks would fit\|none of [0-9]* to [0-9]* ranks fits\) $((peak - 1)) bytes" "$T/below.log" ||
        { cat "$T/below.log"; fail "$c: the message does not say what exceeds and what would fit"; }
    [ ! -e "$T/below.png" ] || fail "$c: the refused run left an image"
    echo "$c: model peak $peak bytes; --mem-limit $peak renders the same image, $((peak - 1)) is refused: $(sed -n 's/^ivr: //p' "$T/below.log")"
done
echo "memlimit: all checks passed"
