#!/usr/bin/env python3
"""The manual's links hold (tests/lint/doc_links.sh): every relative link in
README.md and docs/*.md names a file that exists and, with #anchor, a
heading of that file (GitHub's anchors: lowercase, punctuation dropped,
spaces to hyphens). Prints each broken link; exits 1 if there is any."""
import glob
import os
import re
import sys


def slug(title):
    s = re.sub(r"[^\w\- ]", "", title.strip().lower())
    return s.replace(" ", "-")


def anchors(path):
    text = open(path).read()
    text = re.sub(r"(?ms)^```.*?^```", "", text)
    return {slug(m.group(1)) for m in re.finditer(r"(?m)^#{1,6} (.+)$", text)}


bad = 0
files = ["README.md"] + sorted(glob.glob("docs/*.md")) + sorted(glob.glob("docs/paper/*.md"))
for f in files:
    text = re.sub(r"(?ms)^```.*?^```", "", open(f).read())
    text = re.sub(r"`[^`\n]*`", "", text)
    for m in re.finditer(r"\]\(([^)\s]+)\)", text):
        link = m.group(1)
        if re.match(r"^[a-z]+:", link):
            continue
        target, _, frag = link.partition("#")
        path = os.path.normpath(os.path.join(os.path.dirname(f), target)) if target else f
        if not os.path.exists(path):
            print(f"{f}: link to {link}: no file {path}")
            bad = 1
        elif frag and path.endswith(".md") and frag not in anchors(path):
            print(f"{f}: link to {link}: {path} has no heading #{frag}")
            bad = 1
print(f"doc-links: {len(files)} files checked" + (", broken links above" if bad else ", every link holds"))
sys.exit(bad)
