# ivr-convert (tools/convert/): converts NIfTI, NRRD, MetaImage, VTK (legacy
# and .vti), MRC/CCP4, OpenDX and raw volumes to the raw NRRD ivr reads, and
# generates test volumes. Its sources stay self-contained; from libivr it needs
# only host/error.c, linked as the object so that other modules' work in
# progress cannot break this tool.

TOOLS += ivr-convert

CONVERT_SRC := $(filter-out tools/convert/main.c,$(wildcard tools/convert/*.c))
CONVERT_TEST_SRC := $(wildcard tests/convert/test_*.c)
# nifti2_io.h includes <znzlib.h> from its own folder; Teem is <teem/nrrd.h>.
CONVERT_CFLAGS := -Itools/convert -I/usr/include/nifti
CONVERT_LIBS := -lnifti2 -lznz -lteem -lz -lm

build/opt/tools/convert/%.o build/asan/tools/convert/%.o: BASE_CFLAGS += $(CONVERT_CFLAGS)
build/opt/tests/convert/%.o build/asan/tests/convert/%.o: BASE_CFLAGS += $(CONVERT_CFLAGS)

CONVERT_OBJ = $(patsubst %.c,build/$(1)/%.o,$(CONVERT_SRC))
CONVERT_TESTS = $(patsubst tests/%.c,build/$(1)/tests/%,$(CONVERT_TEST_SRC))

build/opt/tools/convert/libconvert.a: $(call CONVERT_OBJ,opt)
	rm -f $@ && ar rcs $@ $^
build/asan/tools/convert/libconvert.a: $(call CONVERT_OBJ,asan)
	rm -f $@ && ar rcs $@ $^

build/opt/ivr-convert: build/opt/tools/convert/main.o build/opt/tools/convert/libconvert.a \
                       build/opt/host/error.o
	$(CC) $(OPT_CFLAGS) $^ $(CONVERT_LIBS) -o $@
build/asan/ivr-convert: build/asan/tools/convert/main.o build/asan/tools/convert/libconvert.a \
                        build/asan/host/error.o
	$(CC) $(SAN_CFLAGS) $^ $(CONVERT_LIBS) -o $@
ivr-convert: build/opt/ivr-convert
	cp $< $@.tmp && mv $@.tmp $@

# Static pattern rules: explicit, so they win over the root's tests/% rule.
$(call CONVERT_TESTS,opt): build/opt/tests/convert/%: build/opt/tests/convert/%.o \
                           build/opt/tools/convert/libconvert.a build/opt/host/error.o
	$(CC) $(OPT_CFLAGS) $^ $(CONVERT_LIBS) -lcmocka -o $@
$(call CONVERT_TESTS,asan): build/asan/tests/convert/%: build/asan/tests/convert/%.o \
                            build/asan/tools/convert/libconvert.a build/asan/host/error.o
	$(CC) $(SAN_CFLAGS) $^ $(CONVERT_LIBS) -lcmocka -o $@

check-normal: $(call CONVERT_TESTS,opt) build/opt/ivr-convert
check-asan: $(call CONVERT_TESTS,asan) build/asan/ivr-convert

# Public test data: the Colin27 MRI from Debian's mricron-data and the
# generated volumes, with their render presets (datasets/*.args, datasets/tf/).
datasets: ivr-convert
	sh tools/install-datasets.sh
