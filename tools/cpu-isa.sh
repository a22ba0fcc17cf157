#!/bin/sh
# One line naming the machine a benchmark ran on, so that figures from
# different machines are never compared blindly: CPU model, the widest
# x86 vector ISA /proc/cpuinfo lists, and the first OpenCL device with its
# native float vector width (ivr picks its ray packet width from it; see
# README.md, Performance). Usage: sh tools/cpu-isa.sh [IVR_BINARY]
IVR_BIN=${1:-./ivr}
model=$(grep -m1 'model name' /proc/cpuinfo 2>/dev/null | cut -d: -f2 | sed 's/^ //')
flags=$(grep -m1 '^flags' /proc/cpuinfo 2>/dev/null)
isa=none
for f in sse4_2 avx avx2 avx512f; do
    case " $flags " in *" $f "*) isa=$f ;; esac
done
case "$isa" in avx512f) isa=AVX-512 ;; avx2) isa=AVX2 ;; avx) isa=AVX ;; sse4_2) isa=SSE4.2 ;; esac
device=$("$IVR_BIN" --list-devices 2>/dev/null | head -n 1 | sed 's/^0: //')
width=$(echo "$device" | sed -n 's/.* \([0-9][0-9]*\) floats per vector.*/\1/p')
lanes=${IVR_PACKET_LANES:-$((2 * ${width:-2}))}
[ "$lanes" -ge 16 ] && lanes=16 || { [ "$lanes" -ge 8 ] && lanes=8 || lanes=4; }
echo "CPU: ${model:-unknown}, $(nproc) cores, vector ISA $isa; OpenCL device: ${device:-none}; ray packets of $lanes lanes"
