# ivr-compare: PSNR, SSIM and max difference of two PNGs (tools/compare/).
TOOLS += ivr-compare
define COMPARE_RULES
build/$(1)/ivr-compare: build/$(1)/tools/compare/ivr-compare.o build/$(1)/libivr.a
	$$(CC) $$(FLAGS_$(1)) $$^ $$(LINK_LIBS) -o $$@
endef
$(foreach v,$(VARIANTS),$(eval $(call COMPARE_RULES,$(v))))
ivr-compare: build/opt/ivr-compare
	cp $< $@.tmp && mv $@.tmp $@
