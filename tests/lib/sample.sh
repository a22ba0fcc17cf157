# Under AddressSanitizer a run costs several times more, and any one
# configuration of a code path shows its memory errors: the tests' large
# matrices run a fixed sample there (docs/tests.md), the normal build all of
# them. Sourced by tests/lib/mpi.sh and tests/lib/tools.sh.
#   sampled          true in the ASan build ($IVR_BUILD names it)
#   pick FULL SAMPLE the list a loop runs: FULL, or SAMPLE under ASan
sampled() { case "${IVR_BUILD:-build/opt}" in *asan*) return 0 ;; *) return 1 ;; esac; }
pick() { if sampled; then echo "$2"; else echo "$1"; fi; }
