# libFuzzer targets for every parser (tests/fuzz/fuzz_*.c), built with clang
# into build/fuzz/ with AddressSanitizer and UBSan:
#
#   make fuzz FUZZ_SECONDS=60   fuzz each target for FUZZ_SECONDS seconds, one
#                               after the other; prints the executions per
#                               target and fails if any target crashed (the
#                               input is kept in build/fuzz/artifacts/TARGET/)
#   make fuzz-smoke             run each target once over its seed corpus and
#                               its regressions only (-runs=0): cheap enough
#                               for CI
#   make fuzz-build             just build them
#
# FUZZ_TARGETS="convert_mrc convert_vti" on the command line limits any of
# them to those targets.
#
# Seeds live in tests/fuzz/corpus/TARGET/, inputs that once crashed in
# tests/fuzz/regressions/TARGET/. New inputs a run finds go to
# build/fuzz/corpus/TARGET/, never into the source tree. Neither target is part
# of check-normal or check-asan. Teem, nifticlib, libtiff and cJSON are not
# instrumented; leaks whose stack passes through Teem are suppressed
# (tests/lsan.supp), as in the other tests.

FUZZ_CC ?= clang
FUZZ_SECONDS ?= 60
FUZZ_DIR := build/fuzz
FUZZ_SAN := -fsanitize=address,undefined -fno-sanitize-recover=undefined
FUZZ_CFLAGS := -std=c11 -D_POSIX_C_SOURCE=200809L -O1 -g -fno-omit-frame-pointer -Wall -Wextra \
               -Ihost -Itools/convert -I/usr/include/nifti -I/usr/include/cjson -Itests/fuzz \
               $(shell pkg-config --cflags libtiff-4) \
               $(shell pkg-config --cflags hdf5-openmpi 2>/dev/null)

FUZZ_TARGETS := nrrd_header tf_text tf_json options convert_nifti convert_nrrd convert_meta \
                convert_vtk convert_raw convert_mrc convert_dx convert_vti convert_tiff convert_cube

# Sources each target links (all instrumented) and the libraries they need.
FUZZ_CONVERT_SRC := $(filter-out tools/convert/main.c,$(wildcard tools/convert/*.c))
# The header reader hands HDF5 names to the HDF5 reader (parallel HDF5's
# headers bring mpi.h along; the library links MPI).
FUZZ_SRC_nrrd_header := host/base/error.c host/input/nrrd_header.c host/input/volume_read.c \
                        host/input/hdf5_header.c host/input/hdf5_read.c
FUZZ_LIBS_nrrd_header := -lteem -lm $(shell pkg-config --libs hdf5-openmpi 2>/dev/null)
FUZZ_SRC_tf_text := host/base/error.c host/input/tf.c host/base/textfile.c
FUZZ_LIBS_tf_text := -lcjson -lm
FUZZ_SRC_tf_json := $(FUZZ_SRC_tf_text)
FUZZ_LIBS_tf_json := $(FUZZ_LIBS_tf_text)
FUZZ_SRC_options := host/base/error.c host/run/options.c host/plan/camera.c host/input/range.c host/input/tf.c host/base/textfile.c \
                    host/plan/filter.c host/input/step_path.c host/input/advice.c
FUZZ_LIBS_options := -lcjson -lz -lm
# ivr-convert reads HDF5 through ivr's header and reader (tools/convert.mk).
FUZZ_CONVERT_LIBS := -lnifti2 -lznz -lteem $(shell pkg-config --libs libtiff-4) \
                     $(shell pkg-config --libs hdf5-openmpi 2>/dev/null) -lz -lm
FUZZ_CONVERT_FORMATS := nifti nrrd meta vtk raw mrc dx vti tiff cube
$(foreach f,$(FUZZ_CONVERT_FORMATS),$(eval FUZZ_SRC_convert_$(f) := host/base/error.c host/input/step_path.c \
    host/input/hdf5_header.c host/input/hdf5_read.c host/input/nrrd_header.c host/input/volume_read.c \
    $(FUZZ_CONVERT_SRC)))
$(foreach f,$(FUZZ_CONVERT_FORMATS),$(eval FUZZ_LIBS_convert_$(f) := $(FUZZ_CONVERT_LIBS)))

# Longest input per target: headers plus a few voxels; text transfer
# functions up to just past TF_MAX_POINTS (4096) points; a long command line.
# JSON presets stay shorter (each run of a big one is slow): the seeds past
# the point limits (tests/fuzz/corpus/tf_json/bad-too-many-*) run whole in
# fuzz-smoke, which sets no length limit.
FUZZ_MAXLEN_nrrd_header := 4096
FUZZ_MAXLEN_tf_text := 65536
FUZZ_MAXLEN_tf_json := 16384
FUZZ_MAXLEN_options := 1024
FUZZ_MAXLEN_convert_nifti := 4096
FUZZ_MAXLEN_convert_nrrd := 4096
FUZZ_MAXLEN_convert_meta := 4096
FUZZ_MAXLEN_convert_vtk := 4096
FUZZ_MAXLEN_convert_raw := 8192
FUZZ_MAXLEN_convert_mrc := 4096
FUZZ_MAXLEN_convert_dx := 4096
FUZZ_MAXLEN_convert_vti := 8192
FUZZ_MAXLEN_convert_tiff := 8192
FUZZ_MAXLEN_convert_cube := 4096

FUZZ_BINS := $(patsubst %,$(FUZZ_DIR)/fuzz_%,$(FUZZ_TARGETS))
FUZZ_HEADERS := $(wildcard host/*/*.h tools/convert/*.h tests/fuzz/*.h)

# Library objects: instrumented for coverage, no libFuzzer main.
$(FUZZ_DIR)/obj/%.o: %.c $(FUZZ_HEADERS)
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(FUZZ_CFLAGS) $(FUZZ_SAN) -fsanitize=fuzzer-no-link -c $< -o $@

define FUZZ_TARGET_RULE
$(FUZZ_DIR)/fuzz_$(1): tests/fuzz/fuzz_$(1).c $(patsubst %.c,$(FUZZ_DIR)/obj/%.o,$(FUZZ_SRC_$(1))) $(FUZZ_HEADERS)
	@mkdir -p $$(dir $$@)
	$(FUZZ_CC) $(FUZZ_CFLAGS) $(FUZZ_SAN) -fsanitize=fuzzer tests/fuzz/fuzz_$(1).c \
	    $(patsubst %.c,$(FUZZ_DIR)/obj/%.o,$(FUZZ_SRC_$(1))) $(FUZZ_LIBS_$(1)) -o $$@
endef
$(foreach t,$(FUZZ_TARGETS),$(eval $(call FUZZ_TARGET_RULE,$(t))))

# Sanitizer settings for every run: leaks inside Teem are Teem's (as in
# tests/lsan.supp). Allocations over 1 GiB return NULL, as on a machine
# without the memory, instead of tripping libFuzzer's 2 GiB malloc limit:
# ivr's own readers check a header's sizes against the file before they
# allocate, but Teem's nrrdLoad and nifticlib (for .nii.gz) allocate what a
# header says and then find the data short; that is an error message there,
# not a crash.
FUZZ_ENV := LSAN_OPTIONS=suppressions=$(CURDIR)/tests/lsan.supp:print_suppressions=0 \
            UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
            ASAN_OPTIONS=allocator_may_return_null=1:max_allocation_size_mb=1024:detect_leaks=1

# The targets write their input to a file in a scratch folder (tmpfs when
# there is one), removed when the run ends, crashed or not.
FUZZ_TMP_SETUP := IVR_FUZZ_TMP=$$(mktemp -d /dev/shm/ivr-fuzz.XXXXXX 2>/dev/null || \
                                  { mkdir -p $(FUZZ_DIR)/tmp && \
                                    mktemp -d $(CURDIR)/$(FUZZ_DIR)/tmp/run.XXXXXX; }) && \
                 export IVR_FUZZ_TMP

.PHONY: fuzz fuzz-build fuzz-smoke
fuzz-build: $(FUZZ_BINS)

# One target at a time; each line of the summary is "TARGET: N executions".
fuzz: $(FUZZ_BINS)
	@mkdir -p $(FUZZ_DIR)/artifacts
	@$(FUZZ_TMP_SETUP); failed=""; summary=""; \
	for tm in $(foreach t,$(FUZZ_TARGETS),$(t):$(FUZZ_MAXLEN_$(t))); do \
	    t=$${tm%%:*}; maxlen=$${tm#*:}; \
	    mkdir -p $(FUZZ_DIR)/corpus/$$t $(FUZZ_DIR)/artifacts/$$t; \
	    echo "fuzz $$t for $(FUZZ_SECONDS) s (log: $(FUZZ_DIR)/$$t.log)"; \
	    $(FUZZ_ENV) $(FUZZ_DIR)/fuzz_$$t -max_total_time=$(FUZZ_SECONDS) -timeout=10 \
	        -max_len=$$maxlen -print_final_stats=1 \
	        -artifact_prefix=$(FUZZ_DIR)/artifacts/$$t/ $(FUZZ_DIR)/corpus/$$t \
	        $$(ls -d tests/fuzz/corpus/$$t tests/fuzz/regressions/$$t 2>/dev/null) \
	        > $(FUZZ_DIR)/$$t.log 2>&1; rc=$$?; \
	    runs=$$(sed -n 's/^stat::number_of_executed_units: *//p' $(FUZZ_DIR)/$$t.log | tail -n 1); \
	    if [ $$rc -eq 0 ]; then line="$$t: $${runs:-?} executions, no crash"; \
	    else line="$$t: CRASH after $${runs:-?} executions (exit $$rc; see $(FUZZ_DIR)/$$t.log and $(FUZZ_DIR)/artifacts/$$t/)"; \
	         failed="$$failed $$t"; fi; \
	    echo "  $$line"; summary="$$summary$$line\n"; \
	done; \
	rm -rf "$$IVR_FUZZ_TMP"; \
	printf "fuzz summary ($(FUZZ_SECONDS) s per target):\n$$summary"; \
	[ -z "$$failed" ] || { echo "crashed:$$failed"; exit 1; }

# Every seed and regression once. The first folder receives what libFuzzer
# would add, so it is a scratch one and the source tree stays untouched.
fuzz-smoke: $(FUZZ_BINS)
	@$(FUZZ_TMP_SETUP); failed=""; \
	for t in $(FUZZ_TARGETS); do \
	    rm -rf $(FUZZ_DIR)/smoke/$$t && mkdir -p $(FUZZ_DIR)/smoke/$$t; \
	    seeds=$$(ls -d tests/fuzz/corpus/$$t tests/fuzz/regressions/$$t 2>/dev/null); \
	    n=$$(find $$seeds -type f | wc -l); \
	    if $(FUZZ_ENV) $(FUZZ_DIR)/fuzz_$$t -runs=0 -timeout=30 \
	        -artifact_prefix=$(FUZZ_DIR)/smoke/ $(FUZZ_DIR)/smoke/$$t $$seeds \
	        > $(FUZZ_DIR)/smoke/$$t.log 2>&1; then \
	        echo "PASS fuzz-smoke $$t ($$n inputs)"; \
	    else \
	        echo "FAIL fuzz-smoke $$t (log: $(FUZZ_DIR)/smoke/$$t.log)"; \
	        tail -n 30 $(FUZZ_DIR)/smoke/$$t.log | sed 's/^/    /'; \
	        failed="$$failed $$t"; \
	    fi; \
	done; \
	rm -rf "$$IVR_FUZZ_TMP"; \
	[ -z "$$failed" ] || { echo "fuzz-smoke failed:$$failed"; exit 1; }
