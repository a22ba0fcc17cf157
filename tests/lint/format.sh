#!/bin/sh
# The C sources keep the repository's clang-format style (.clang-format;
# `make format` applies it). Lists each file that differs; exits 1 if any.
set -u
bad=0
for f in host/*/*.c host/*/*.h tests/*/*.c tests/*/*.h tools/*/*.c tools/*/*.h; do
    [ -f "$f" ] || continue
    clang-format --dry-run -Werror "$f" > /dev/null 2>&1 || { echo "format: $f differs (make format)"; bad=1; }
done
[ "$bad" -eq 0 ] || exit 1
echo "format: every C source keeps the style"
