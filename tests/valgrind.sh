#!/bin/sh
# `make valgrind`: the host code under valgrind's memcheck, normal and error
# paths: the unit tests, the converter's tests, and the ivr binary on a good
# render and on each kind of bad input. Fails on any memory error or any
# definite leak outside OpenMPI/PoCL/LLVM/Teem (tests/valgrind.supp).
# Slow (PoCL's compiler runs under valgrind), so not part of `make check`.
set -u
B=${IVR_BUILD:-build/opt}
T=${IVR_TMP:-/tmp}/valgrind
rm -rf "$T" && mkdir -p "$T"
export OMPI_MCA_btl=self,vader
[ "$(id -u)" -ne 0 ] || export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
VG="valgrind -q --error-exitcode=9 --leak-check=full --errors-for-leak-kinds=definite
    --suppressions=/usr/share/openmpi/openmpi-valgrind.supp --suppressions=tests/valgrind.supp"
passed=0
failed=0
check() { # name command...
    name=$1
    shift
    if timeout 900 $VG "$@" > "$T/log" 2>&1; then
        passed=$((passed + 1))
        echo "PASS valgrind $name"
    else
        failed=$((failed + 1))
        echo "FAIL valgrind $name"
        tail -n 40 "$T/log" | sed 's/^/    /'
    fi
}
for t in "$B"/tests/unit/test_* "$B"/tests/convert/test_*; do
    case "$t" in *.o | *.d) continue ;; esac
    check "${t#"$B"/}" "$t"
done
python3 tests/mpi/make_volume.py "$T/vol.nrrd" 40 36 30
printf 'NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: gzip\n\n' > "$T/gz.nrrd"
printf '0 0 0 0 0\n10 1 1 1 2\n' > "$T/bad.tf"
check "ivr render" "$B/ivr" "$T/vol.nrrd" --size 48x40 -o "$T/ok.png" --stats "$T/s.json"
# A refused input must exit 1 (valgrind's own code for an error is 9).
refused() { # name args...
    name=$1
    shift
    timeout 900 $VG "$B/ivr" "$@" > "$T/log" 2>&1
    rc=$?
    if [ "$rc" -eq 1 ]; then
        passed=$((passed + 1))
        echo "PASS valgrind ivr $name (refused)"
    else
        failed=$((failed + 1))
        echo "FAIL valgrind ivr $name: exit $rc"
        tail -n 40 "$T/log" | sed 's/^/    /'
    fi
}
refused "--size 0x0" "$T/vol.nrrd" --size 0x0 -o "$T/x.png"
refused "--step -1" "$T/vol.nrrd" --step -1 -o "$T/x.png"
refused "bad tf" "$T/vol.nrrd" --tf "$T/bad.tf" -o "$T/x.png"
refused "unknown preset" "$T/vol.nrrd" --tf nonesuch -o "$T/x.png"
refused "--device 99" "$T/vol.nrrd" --device 99 -o "$T/x.png"
refused "--mem-limit 1K" "$T/vol.nrrd" --mem-limit 1K -o "$T/x.png"
refused "output = input" "$T/vol.nrrd" -o "$T/vol.nrrd"
refused "gzip header" "$T/gz.nrrd" -o "$T/x.png"
refused "missing file" "$T/missing.nrrd" -o "$T/x.png"
echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
