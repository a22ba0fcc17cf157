# `make paper`: the paper's measurements (docs/paper.md) in about
# 7 minutes on two cores (432 s, docs/paper.md): a reduced ivr-bench sweep (the paper's three
# volumes at 1024x1024, shaded, N = 1, 2, 4, 8, every i, one warm-up and
# PAPER_RUNS timed runs of PAPER_FRAMES frames a point), the ivr-plot charts
# and tables, and the ivr-quality PSNR/SSIM table and montage (N = 8,
# 512x512), all in PAPER_DIR.
# `make paper-docs` copies the charts that docs/paper.md shows to docs/paper/.
# The tools themselves: tools/ivr-bench (stdlib Python), tools/ivr-plot and
# tools/ivr-quality (matplotlib; Debian's /usr/bin/python3 has it).

PAPER_DIR ?= build/paper
PAPER_DATASETS ?= hipip:64,shockwave:128,skull:256
PAPER_SIZES ?= 1024
PAPER_RUNS ?= 3
PAPER_FRAMES ?= 3
PAPER_QUALITY_DATASETS ?= hipip:64,shockwave:128,skull:256,mri-brain
PAPER_QUALITY_SIZE ?= 512
# Figure 8 reproduces the paper: its tent filter (the default is opacity).
PAPER_QUALITY_FILTERS ?= tent
PAPER_PYTHON ?= /usr/bin/python3
PAPER_DOCS := docs/paper

.PHONY: paper paper-docs quality

# `make quality`: the member-lattice filters compared (docs/paper.md: Member-
# lattice filters beyond the paper): PSNR and SSIM of i = 1, 2, 3 against
# i = 0 at N = 8, unshaded, 256x256, for every filter on the bundled, the
# generated and the packaged volumes (make datasets quality-datasets), with
# a montage of the first three; about 15 minutes on two cores.
QUALITY_DIR ?= build/quality
QUALITY_FILTERS ?= opacity,lsq,tent,none
QUALITY_DATASETS ?= datasets/plate-64.nrrd,datasets/ct-head.nrrd,mri-brain,datasets/mni152.nrrd,\
datasets/apbs-pot.nrrd,datasets/density-1jzv.nrrd,datasets/skull-128.nrrd,datasets/hipip-64.nrrd,\
datasets/shockwave-128.nrrd,datasets/marschner-lobb-64.nrrd
QUALITY_MONTAGE ?= datasets/plate-64.nrrd,datasets/ct-head.nrrd,mri-brain
quality: ivr ivr-convert ivr-compare
	$(PAPER_PYTHON) tools/ivr-quality --ranks 8 --datasets $(QUALITY_DATASETS) --size 256 \
	    --shade off --filters $(QUALITY_FILTERS) --out-dir $(QUALITY_DIR) \
	    --montage $(QUALITY_DIR)/all-montage.png
	$(PAPER_PYTHON) tools/ivr-quality --ranks 8 --datasets $(QUALITY_MONTAGE) --size 256 \
	    --shade off --filters opacity,tent,none --out-dir $(QUALITY_DIR)/montage \
	    --montage $(QUALITY_DIR)/montage.png
paper: ivr ivr-convert ivr-compare
	@mkdir -p $(PAPER_DIR)
	@start=$$(date +%s); \
	{ echo "date: $$(date -u +%Y-%m-%dT%H:%M:%SZ)"; \
	  echo "host: $$(hostname)"; echo "nproc: $$(nproc)"; \
	  echo "cpu: $$(sed -n 's/^model name[[:space:]]*: //p' /proc/cpuinfo | head -n 1)"; \
	  echo "memory: $$(awk '/^MemTotal/ {printf "%.1f GiB", $$2 / 1048576}' /proc/meminfo)"; \
	  echo "load average at start: $$(cut -d' ' -f1-3 /proc/loadavg)"; \
	  echo "ivr: $$(./ivr --version 2>/dev/null | head -n 1)"; \
	  echo "git: $$(git rev-parse --short HEAD 2>/dev/null)$$(git diff --quiet 2>/dev/null || echo ' (modified tree)')"; \
	} > $(PAPER_DIR)/machine.txt; \
	$(PAPER_PYTHON) tools/ivr-bench --datasets $(PAPER_DATASETS) --sizes $(PAPER_SIZES) \
	    --shade on --runs $(PAPER_RUNS) --warmup 1 --frames $(PAPER_FRAMES) --out $(PAPER_DIR)/bench.csv || exit 1; \
	$(PAPER_PYTHON) tools/ivr-plot $(PAPER_DIR)/bench.csv --out-dir $(PAPER_DIR) || exit 1; \
	$(PAPER_PYTHON) tools/ivr-quality --ranks 8 --datasets $(PAPER_QUALITY_DATASETS) \
	    --size $(PAPER_QUALITY_SIZE) --filters $(PAPER_QUALITY_FILTERS) --out-dir $(PAPER_DIR)/quality \
	    --montage $(PAPER_DIR)/montage.png || exit 1; \
	end=$$(date +%s); \
	echo "load average at end: $$(cut -d' ' -f1-3 /proc/loadavg)" >> $(PAPER_DIR)/machine.txt; \
	echo "make paper: $$((end - start)) s" >> $(PAPER_DIR)/machine.txt; \
	cat $(PAPER_DIR)/machine.txt; \
	echo "make paper: $$((end - start)) s; CSV, charts, tables.md, quality/quality.md and montage.png are in $(PAPER_DIR)/"

# The charts docs/paper.md embeds, from the last `make paper`.
paper-docs:
	@test -f $(PAPER_DIR)/bench.csv || { echo "paper-docs: run make paper first"; exit 1; }
	@mkdir -p $(PAPER_DOCS)
	cp $(PAPER_DIR)/speedup-skull-256-1024x1024-shaded.png $(PAPER_DOCS)/fig4-speedup.png
	cp $(PAPER_DIR)/imbalance-1024x1024-shaded.png $(PAPER_DOCS)/fig5-imbalance.png
	cp $(PAPER_DIR)/breakdown-hipip-64-1024x1024-shaded.png $(PAPER_DOCS)/fig7-breakdown.png
	cp $(PAPER_DIR)/composite-skull-256-1024x1024-shaded.png $(PAPER_DOCS)/table3-composite.png
	cp $(PAPER_DIR)/bytes-skull-256-1024x1024-shaded.png $(PAPER_DOCS)/bytes-bound.png
	cp $(PAPER_DIR)/montage.png $(PAPER_DOCS)/fig8-montage.png
	cp $(PAPER_DIR)/tables.md $(PAPER_DOCS)/tables.md
	cp $(PAPER_DIR)/quality/quality.md $(PAPER_DOCS)/quality.md
	cp $(PAPER_DIR)/machine.txt $(PAPER_DOCS)/machine.txt
	cp $(PAPER_DIR)/bench.csv $(PAPER_DOCS)/bench.csv

# `make bench-series`: steps per second of a time series with the next step
# loaded while this one is drawn, against the separate load and frame times
# (tools/bench-series.sh explains the figures).
.PHONY: bench-series
bench-series: ivr ivr-convert
	sh tools/bench-series.sh
