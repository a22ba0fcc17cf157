# ivr-compare: PSNR, SSIM and max difference of two PNGs (tools/compare/).
TOOLS += ivr-compare
build/opt/ivr-compare: build/opt/tools/compare/ivr-compare.o build/opt/libivr.a
	$(CC) $(OPT_CFLAGS) $^ $(LINK_LIBS) -o $@
build/asan/ivr-compare: build/asan/tools/compare/ivr-compare.o build/asan/libivr.a
	$(CC) $(SAN_CFLAGS) $^ $(LINK_LIBS) -o $@
ivr-compare: build/opt/ivr-compare
	cp $< $@.tmp && mv $@.tmp $@
