# ivr-roofline (tools/roofline/): this machine's limits for `make bench`
# (docs/benchmarks.md: Roofline). A benchmark, not a tool: neither copied
# to the top folder nor installed; `make check` builds it (both variants,
# tests/tools/roofline.sh runs it). Built for the machine it runs on
# (-march=native: the packet loop takes the widest vector ISA there), and
# without MPI or libivr; the kernels are read from tools/roofline/roofline.cl.
ROOFLINE_SRC := $(wildcard tools/roofline/*.c)
define ROOFLINE_RULES
build/$(1)/tools/roofline/%.o: FLAGS_$(1) += -march=native
build/$(1)/ivr-roofline: $$(patsubst %.c,build/$(1)/%.o,$$(ROOFLINE_SRC))
	$$(CC) $$(FLAGS_$(1)) -march=native $$^ $$(shell pkg-config --libs OpenCL) -lm -o $$@
build-$(if $(filter opt,$(1)),normal,asan): build/$(1)/ivr-roofline
endef
$(foreach v,$(VARIANTS),$(eval $(call ROOFLINE_RULES,$(v))))
build/opt/tools/roofline/%.o: FLAGS_opt += -O3
