#!/bin/sh
# The manual's links hold: every relative link of README.md and docs/ names
# a file that exists and, with an #anchor, one of its headings
# (tests/lint/doc_links.py).
exec python3 tests/lint/doc_links.py
