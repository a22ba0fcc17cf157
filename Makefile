# ivr — see README.md. `make deps` installs what is missing, `make demo`
# renders the demo volume, `make check` runs every test (normal and
# AddressSanitizer/UBSan builds).

PREFIX ?= /usr/local
CC := mpicc
PKGS := libpng libcjson OpenCL zlib cmocka
PKG_CFLAGS := $(shell pkg-config --cflags $(PKGS) 2>/dev/null)
PKG_LIBS := $(shell pkg-config --libs $(PKGS) 2>/dev/null)
# Teem and nifticlib ship no .pc file on Debian.
EXTRA_LIBS := -lteem -lm

WARN := -Wall -Wextra -Werror
BASE_CFLAGS := -std=c11 -D_POSIX_C_SOURCE=200809L -DCL_TARGET_OPENCL_VERSION=120 \
               -Ihost -Ibuild/gen -Itests/kernel $(WARN) $(PKG_CFLAGS)
OPT_CFLAGS := -O2 -g
SAN_CFLAGS := -O1 -g -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined

HOST_SRC := $(filter-out host/main.c,$(wildcard host/*.c))
KERNELS := $(sort $(wildcard kernels/*.cl kernels/*.h))
GEN_SRC := build/gen/kernels_embedded.c

# Tools and test groups register themselves in fragments (tools/*.mk, tests/*.mk).
TOOLS :=

.SECONDARY:
.PHONY: valgrind all deps demo check check-normal check-asan bench install clean format datasets
all: ivr

# ---- objects: build/<variant>/... for variant in opt, asan ----
build/opt/%.o: %.c | build/gen/kernels_embedded.c
	@mkdir -p $(dir $@)
	$(CC) $(BASE_CFLAGS) $(OPT_CFLAGS) -MMD -MP -c $< -o $@
build/asan/%.o: %.c | build/gen/kernels_embedded.c
	@mkdir -p $(dir $@)
	$(CC) $(BASE_CFLAGS) $(SAN_CFLAGS) -MMD -MP -c $< -o $@

$(GEN_SRC): $(KERNELS) tools/embed-kernels.sh
	@mkdir -p $(dir $@)
	sh tools/embed-kernels.sh $(KERNELS) > $@.tmp && mv $@.tmp $@

LIB_OBJ = $(patsubst %.c,build/$(1)/%.o,$(HOST_SRC) $(GEN_SRC))
build/opt/libivr.a: $(call LIB_OBJ,opt)
	ar rcs $@ $^
build/asan/libivr.a: $(call LIB_OBJ,asan)
	ar rcs $@ $^

LINK_LIBS := $(PKG_LIBS) $(EXTRA_LIBS)
build/opt/ivr: build/opt/host/main.o build/opt/libivr.a
	$(CC) $(OPT_CFLAGS) $^ $(LINK_LIBS) -o $@
build/asan/ivr: build/asan/host/main.o build/asan/libivr.a
	$(CC) $(SAN_CFLAGS) $^ $(LINK_LIBS) -o $@
ivr: build/opt/ivr
	cp $< $@.tmp && mv $@.tmp $@

# ---- tests: one cmocka program per tests/{unit,kernel}/test_*.c ----
build/opt/tests/%: build/opt/tests/%.o build/opt/libivr.a
	$(CC) $(OPT_CFLAGS) $^ $(LINK_LIBS) -o $@
build/asan/tests/%: build/asan/tests/%.o build/asan/libivr.a
	$(CC) $(SAN_CFLAGS) $^ $(LINK_LIBS) -o $@
# Kernel and end-to-end tests compare with the C reference renderer.
define REFERENCE_TESTS
build/$(1)/tests/$(2)/%: build/$(1)/tests/$(2)/%.o build/$(1)/tests/kernel/reference.o build/$(1)/libivr.a
	$$(CC) $(3) $$^ $$(LINK_LIBS) -o $$@
endef
$(eval $(call REFERENCE_TESTS,opt,kernel,$(OPT_CFLAGS)))
$(eval $(call REFERENCE_TESTS,opt,e2e,$(OPT_CFLAGS)))
$(eval $(call REFERENCE_TESTS,asan,kernel,$(SAN_CFLAGS)))
$(eval $(call REFERENCE_TESTS,asan,e2e,$(SAN_CFLAGS)))

-include tools/*.mk tests/*.mk
all: $(TOOLS)

TEST_BINS = $(patsubst tests/%.c,build/$(1)/tests/%,$(wildcard tests/unit/test_*.c tests/kernel/test_*.c tests/e2e/test_*.c))
check: check-normal check-asan
check-normal: build/opt/ivr $(call TEST_BINS,opt) $(patsubst %,build/opt/%,$(TOOLS))
	sh tests/run-tests.sh build/opt
check-asan: build/asan/ivr $(call TEST_BINS,asan) $(patsubst %,build/asan/%,$(TOOLS))
	sh tests/run-tests.sh build/asan

deps:
	sh tools/install-deps.sh

demo: deps
	$(MAKE) all
	sh tools/demo.sh

bench: ivr ivr-convert
	sh tools/bench-single.sh

# Binaries; the manual (README.md with the figures it links) in
# share/doc/ivr; the transfer-function examples and the dataset flags in
# share/ivr, laid out as in datasets/ so that `ivr VOLUME --args
# $(PREFIX)/share/ivr/NAME.args` finds tf/NAME.tf beside it.
DOC_DIR = $(DESTDIR)$(PREFIX)/share/doc/ivr
DATA_DIR = $(DESTDIR)$(PREFIX)/share/ivr
install: all
	install -d $(DESTDIR)$(PREFIX)/bin $(DOC_DIR)/docs/paper $(DATA_DIR)/tf
	install -m 755 ivr $(TOOLS) $(DESTDIR)$(PREFIX)/bin
	install -m 644 README.md $(DOC_DIR)
	install -m 644 docs/paper.md docs/mri-brain.png $(DOC_DIR)/docs
	install -m 644 $(wildcard docs/paper/*.png docs/paper/*.md) $(DOC_DIR)/docs/paper
	install -m 644 $(wildcard datasets/tf/*) $(DATA_DIR)/tf
	install -m 644 $(wildcard datasets/*.args) $(DATA_DIR)

format:
	clang-format -i host/*.c host/*.h tests/*/*.c $(wildcard tools/*/*.c tools/*/*.h)

clean:
	rm -rf build ivr $(TOOLS)

-include $(shell find build -name '*.d' 2>/dev/null)

# The host code under valgrind's memcheck (slow; not part of check).
valgrind: build/opt/ivr $(call TEST_BINS,opt)
	sh tests/valgrind.sh
