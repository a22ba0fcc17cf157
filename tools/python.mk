# The Python layer over libivr (python/ivr, docs/library.md: Python).
# `make python` installs the package for the system's python3 (Debian's
# numpy and mpi4py), with build/opt/libivr.so copied beside it, where the
# package looks first: into PYTHON_SITE, by default
# $(PREFIX)/lib/python3.X/dist-packages, which Debian's /usr/bin/python3
# searches for PREFIX=/usr/local. No pip needed; or, in the source tree,
# PYTHONPATH=python finds build/opt/libivr.so by itself.
PYTHON ?= /usr/bin/python3
PYTHON_SITE ?= $(shell $(PYTHON) -c 'import sys; print("$(PREFIX)/lib/python%d.%d/dist-packages" % sys.version_info[:2])' 2>/dev/null)
.PHONY: python
python: build/opt/libivr.so
	@[ -n "$(PYTHON_SITE)" ] || { echo "make python: cannot run $(PYTHON); set PYTHON or PYTHON_SITE" >&2; exit 1; }
	install -d $(DESTDIR)$(PYTHON_SITE)/ivr
	install -m 644 python/ivr/__init__.py $(DESTDIR)$(PYTHON_SITE)/ivr
	install -m 755 build/opt/libivr.so $(DESTDIR)$(PYTHON_SITE)/ivr
# tests/python load the normal build's shared library.
build-normal: build/opt/libivr.so
