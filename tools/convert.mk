# ivr-convert (tools/convert/): converts NIfTI, NRRD, MetaImage, VTK (legacy
# and .vti), MRC/CCP4, OpenDX, Gaussian cube, TIFF stacks and raw volumes to the raw NRRD ivr reads, and
# generates test volumes. Its sources stay self-contained; from libivr it needs
# only host/base/error.c, host/input/step_path.c (a series' file names, as ivr reads
# them) and ivr's HDF5 header and serial reader (host/input/hdf5_header.c,
# hdf5_read.c, with nrrd_header.c and volume_read.c for the voxel types: the
# same datasets and geometry as ivr), linked as
# objects so that other modules' work in progress cannot break this tool.

TOOLS += ivr-convert

CONVERT_SRC := $(filter-out tools/convert/main.c,$(wildcard tools/convert/*.c))
CONVERT_TEST_SRC := $(wildcard tests/convert/test_*.c)
# nifti2_io.h includes <znzlib.h> from its own folder; Teem is <teem/nrrd.h>;
# libtiff (TIFF stacks) through pkg-config.
CONVERT_CFLAGS := -Itools/convert -I/usr/include/nifti $(shell pkg-config --cflags libtiff-4)
CONVERT_LIBS := -lnifti2 -lznz -lteem $(shell pkg-config --libs libtiff-4) \
                $(shell pkg-config --libs hdf5-openmpi) -lz -lm
CONVERT_HOST = $(patsubst %,build/$(1)/host/%.o,base/error input/step_path input/hdf5_header \
                          input/hdf5_read input/nrrd_header input/volume_read)

CONVERT_OBJ = $(patsubst %.c,build/$(1)/%.o,$(CONVERT_SRC))
CONVERT_TESTS = $(patsubst tests/%.c,build/$(1)/tests/%,$(CONVERT_TEST_SRC))

# Per variant (the root Makefile's VARIANTS); the tests' static pattern rule
# is explicit so that it wins over the root's build/<variant>/tests/% rule.
define CONVERT_RULES
build/$(1)/tools/convert/%.o build/$(1)/tests/convert/%.o: BASE_CFLAGS += $$(CONVERT_CFLAGS)
build/$(1)/tools/convert/libconvert.a: $$(call CONVERT_OBJ,$(1))
	rm -f $$@ && ar rcs $$@ $$^
build/$(1)/ivr-convert: build/$(1)/tools/convert/main.o build/$(1)/tools/convert/libconvert.a \
                        $$(call CONVERT_HOST,$(1))
	$$(CC) $$(FLAGS_$(1)) $$^ $$(CONVERT_LIBS) -o $$@
$$(call CONVERT_TESTS,$(1)): build/$(1)/tests/convert/%: build/$(1)/tests/convert/%.o \
                           build/$(1)/tools/convert/libconvert.a \
                           $$(call CONVERT_HOST,$(1))
	$$(CC) $$(FLAGS_$(1)) $$^ $$(CONVERT_LIBS) $$(TEST_LIBS) -o $$@
endef
$(foreach v,$(VARIANTS),$(eval $(call CONVERT_RULES,$(v))))

ivr-convert: build/opt/ivr-convert
	cp $< $@.tmp && mv $@.tmp $@

build-normal: $(call CONVERT_TESTS,opt) build/opt/ivr-convert
build-asan: $(call CONVERT_TESTS,asan) build/asan/ivr-convert

# Public test data: the Colin27 MRI from Debian's mricron-data and the
# generated volumes, with their render presets (datasets/*.args, datasets/tf/).
datasets: ivr-convert
	sh tools/install-datasets.sh

# The volumes of other kinds that tools/ivr-quality compares the member-lattice
# filters on (a head CT, an MRI template, a float simulation, a density map,
# thin plates), each fetched by package name (tools/install-datasets.sh).
quality-datasets: ivr-convert
	sh tools/install-datasets.sh quality
