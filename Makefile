# ivr — see README.md. `make deps` installs what is missing, `make demo`
# renders the demo volume, `make check` runs every test (normal and
# AddressSanitizer/UBSan builds).

PREFIX ?= /usr/local
CC := mpicc
PKGS := libpng libcjson OpenCL zlib libmicrohttpd libjpeg hdf5-openmpi
PKG_CFLAGS := $(shell pkg-config --cflags $(PKGS) 2>/dev/null)
PKG_LIBS := $(shell pkg-config --libs $(PKGS) 2>/dev/null)
# cmocka is for the tests only: ivr itself does not link it.
TEST_LIBS := $(shell pkg-config --libs cmocka 2>/dev/null)
# Teem and nifticlib ship no .pc file on Debian.
EXTRA_LIBS := -lteem -lm

WARN := -Wall -Wextra -Werror
BASE_CFLAGS := -std=c11 -D_POSIX_C_SOURCE=200809L -DCL_TARGET_OPENCL_VERSION=120 \
               -Ihost -Iinclude -Ibuild/gen $(WARN) $(PKG_CFLAGS)
# The build variants: build/<variant>/... with these compiler flags.
VARIANTS := opt asan
# -fvect-cost-model=dynamic: GCC's -O2 vectorises only loops whose trip count
# it knows; the load stage's filter passes run over rows of any length
# (vectorising keeps each element's operations and their order, so results
# are bit-identical: no float reduction is reordered without -ffast-math).
# -fPIC: the same objects make libivr.so (make lib, docs/library.md).
FLAGS_opt := -O2 -g -fvect-cost-model=dynamic -fPIC
FLAGS_asan := -O1 -g -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined
OPT_CFLAGS := $(FLAGS_opt)
SAN_CFLAGS := $(FLAGS_asan)

HOST_SRC := $(filter-out host/driver/main.c,$(wildcard host/*/*.c))
KERNELS := $(sort $(wildcard kernels/*.cl kernels/*.h))
# The page of --serve (web/), inlined into one HTML document and embedded
# like the kernels.
WEB := web/index.html web/style.css web/app.js
GEN_SRC := build/gen/kernels_embedded.c build/gen/web_embedded.c

# Tools and test groups register themselves in fragments (tools/*.mk, tests/*.mk).
TOOLS :=

.SECONDARY:
.PHONY: FORCE lib examples valgrind all deps demo check check-normal check-asan check-quick build-normal build-asan mutate bench install clean format datasets \
        quality-datasets
all: ivr

build/gen/kernels_embedded.c: $(KERNELS) tools/embed-kernels.sh
	@mkdir -p $(dir $@)
	sh tools/embed-kernels.sh $(KERNELS) > $@.tmp && mv $@.tmp $@
build/gen/web_embedded.c: $(WEB) tools/embed-web.sh
	@mkdir -p $(dir $@)
	sh tools/embed-web.sh $(WEB) > $@.tmp && mv $@.tmp $@

LINK_LIBS := $(PKG_LIBS) $(EXTRA_LIBS)
LIB_OBJ = $(patsubst %.c,build/$(1)/%.o,$(HOST_SRC) $(GEN_SRC))

# ---- one set of rules per variant ----
# Objects, libivr.a, ivr, and the cmocka programs tests/{unit,kernel,e2e}/
# test_*.c (kernel and end-to-end tests also link the C reference renderer).
# Tests see tests/kernel (the reference's header); production code does not.
define VARIANT_RULES
# The variant's compiler flags, rewritten only when they change: every
# object depends on them, so a change of flags rebuilds the objects.
build/$(1)/flags: FORCE
	@mkdir -p $$(dir $$@)
	@echo '$$(BASE_CFLAGS) $$(FLAGS_$(1))' | cmp -s - $$@ || echo '$$(BASE_CFLAGS) $$(FLAGS_$(1))' > $$@
build/$(1)/%.o: %.c build/$(1)/flags | $(GEN_SRC)
	@mkdir -p $$(dir $$@)
	$$(CC) $$(BASE_CFLAGS) $$(FLAGS_$(1)) -MMD -MP -c $$< -o $$@
build/$(1)/tests/%.o: BASE_CFLAGS += -Itests/kernel
build/$(1)/libivr.a: $$(call LIB_OBJ,$(1))
	ar rcs $$@ $$^
build/$(1)/ivr: build/$(1)/host/driver/main.o build/$(1)/libivr.a
	$$(CC) $$(FLAGS_$(1)) $$^ $$(LINK_LIBS) -o $$@
build/$(1)/examples/c/%: build/$(1)/examples/c/%.o build/$(1)/libivr.a
	$$(CC) $$(FLAGS_$(1)) $$^ $$(LINK_LIBS) -o $$@
build/$(1)/tests/%: build/$(1)/tests/%.o build/$(1)/libivr.a
	$$(CC) $$(FLAGS_$(1)) $$^ $$(LINK_LIBS) $$(TEST_LIBS) -o $$@
build/$(1)/tests/kernel/%: build/$(1)/tests/kernel/%.o build/$(1)/tests/kernel/reference.o build/$(1)/libivr.a
	$$(CC) $$(FLAGS_$(1)) $$^ $$(LINK_LIBS) $$(TEST_LIBS) -o $$@
build/$(1)/tests/e2e/%: build/$(1)/tests/e2e/%.o build/$(1)/tests/kernel/reference.o build/$(1)/libivr.a
	$$(CC) $$(FLAGS_$(1)) $$^ $$(LINK_LIBS) $$(TEST_LIBS) -o $$@
endef
$(foreach v,$(VARIANTS),$(eval $(call VARIANT_RULES,$(v))))

ivr: build/opt/ivr
	cp $< $@.tmp && mv $@.tmp $@

# libivr (include/ivr.h, docs/library.md): the static library every build
# makes, and a shared one exporting the public API only (include/ivr.map).
lib: build/opt/libivr.a build/opt/libivr.so
build/opt/libivr.so: $(call LIB_OBJ,opt) include/ivr.map
	$(CC) -shared -Wl,--version-script=include/ivr.map -Wl,-soname,libivr.so.$(IVR_ABI) \
		$(call LIB_OBJ,opt) $(LINK_LIBS) -o $@
IVR_ABI := 1

-include tools/*.mk tests/*.mk
all: $(TOOLS)

TEST_BINS = $(patsubst tests/%.c,build/$(1)/tests/%,$(wildcard tests/unit/test_*.c tests/kernel/test_*.c tests/e2e/test_*.c))
check: check-normal check-asan
# The programs of examples/c: users of the library (docs/library.md), built
# and run by the tests.
EXAMPLES = $(patsubst %.c,build/$(1)/%,$(wildcard examples/c/*.c))
# MPI programs the test scripts run (tests/mpi/*.c: the load, compositing
# and library checks), linked by the generic rule against libivr.a.
MPI_TEST_PROGS = $(patsubst %.c,build/$(1)/%,$(wildcard tests/mpi/*.c))
build-normal: build/opt/ivr $(call TEST_BINS,opt) $(patsubst %,build/opt/%,$(TOOLS)) $(call EXAMPLES,opt) \
              $(call MPI_TEST_PROGS,opt)
build-asan: build/asan/ivr $(call TEST_BINS,asan) $(patsubst %,build/asan/%,$(TOOLS)) $(call EXAMPLES,asan) \
            $(call MPI_TEST_PROGS,asan)
examples: $(call EXAMPLES,opt)
check-normal: build-normal
	sh tests/run-tests.sh build/opt
check-asan: build-asan
	sh tests/run-tests.sh build/asan
# The edit loop's tier: the cmocka programs of the normal build (seconds).
check-quick: build-normal
	sh tests/run-tests.sh build/opt --quick
# Planted bugs, one per important invariant, each against the test that owns
# it (tests/mutate/*.plant; not part of check): every one must be caught.
mutate: build-normal
	python3 tests/mutate/run.py $(PLANTS)

deps:
	sh tools/install-deps.sh

demo: deps
	$(MAKE) all
	sh tools/demo.sh

bench: ivr ivr-convert build/opt/ivr-roofline
	sh tools/bench-single.sh

# Binaries; the manual (README.md with the figures it links) in
# share/doc/ivr; the transfer-function examples and the dataset flags in
# share/ivr, laid out as in datasets/ so that `ivr VOLUME --args
# $(PREFIX)/share/ivr/NAME.args` finds tf/NAME.tf beside it.
DOC_DIR = $(DESTDIR)$(PREFIX)/share/doc/ivr
DATA_DIR = $(DESTDIR)$(PREFIX)/share/ivr
install: all lib
	install -d $(DESTDIR)$(PREFIX)/bin $(DOC_DIR)/docs/paper $(DATA_DIR)/tf
	install -d $(DESTDIR)$(PREFIX)/include $(DESTDIR)$(PREFIX)/lib/pkgconfig
	install -m 644 include/ivr.h $(DESTDIR)$(PREFIX)/include
	install -m 644 build/opt/libivr.a $(DESTDIR)$(PREFIX)/lib
	install -m 755 build/opt/libivr.so $(DESTDIR)$(PREFIX)/lib/libivr.so.$(IVR_ABI)
	ln -sf libivr.so.$(IVR_ABI) $(DESTDIR)$(PREFIX)/lib/libivr.so
	sed -e 's|@PREFIX@|$(PREFIX)|' -e 's|@LIBS@|$(LINK_LIBS)|' include/ivr.pc.in \
		> $(DESTDIR)$(PREFIX)/lib/pkgconfig/ivr.pc
	install -m 755 ivr $(TOOLS) $(DESTDIR)$(PREFIX)/bin
	install -m 644 README.md $(DOC_DIR)
	install -m 644 $(wildcard docs/*.md docs/*.png) $(DOC_DIR)/docs
	install -m 644 $(wildcard docs/paper/*.png docs/paper/*.md) $(DOC_DIR)/docs/paper
	install -m 644 $(wildcard datasets/tf/*) $(DATA_DIR)/tf
	install -m 644 $(wildcard datasets/*.args) $(DATA_DIR)

format:
	clang-format -i host/*/*.c host/*/*.h $(wildcard tests/*/*.c tests/*/*.h tools/*/*.c tools/*/*.h)

clean:
	rm -rf build ivr $(TOOLS)

-include $(shell find build -name '*.d' 2>/dev/null)

# The host code under valgrind's memcheck (slow; not part of check).
valgrind: build/opt/ivr $(call TEST_BINS,opt)
	sh tests/valgrind.sh
