#!/bin/sh
# The layering rule of host/ (host/LAYERS, docs/design.md: Code layout):
# every C file and header lives in a folder that host/LAYERS lists, and
# includes project headers only as "FOLDER/NAME.h" from its own folder or a
# folder listed before it; a header named *_internal.h is included only from
# its own folder. Prints each violation; exits 1 if there is any.
set -u
LAYERS=host/LAYERS
folders=$(grep -v '^#' "$LAYERS" | awk 'NF { print $1 }')
bad=0
violation() { echo "layering: $*"; bad=1; }
rank_of() { echo "$folders" | awk -v f="$1" '$1 == f { print NR; exit }'; }
for f in host/*.c host/*.h; do
    [ -e "$f" ] && violation "$f: every file lives in a folder of $LAYERS"
done
for d in host/*/; do
    d=${d%/}
    [ -n "$(rank_of "${d#host/}")" ] || violation "$d: a folder $LAYERS does not list"
done
for f in host/*/*.c host/*/*.h; do
    own=${f#host/}
    own=${own%%/*}
    mine=$(rank_of "$own")
    [ -n "$mine" ] || continue
    # Quoted includes: FOLDER/NAME.h, or the kernels' shared parameters.
    grep -n '^[[:space:]]*#[[:space:]]*include[[:space:]]*"' "$f" | while IFS= read -r line; do
        inc=$(echo "$line" | sed 's/.*include[[:space:]]*"\([^"]*\)".*/\1/')
        case $inc in
        ../../kernels/*.h) continue ;;
        */*.h) ;;
        *)
            echo "layering: $f:${line%%:*}: \"$inc\" names no folder (write \"FOLDER/$inc\")"
            continue
            ;;
        esac
        to=${inc%%/*}
        theirs=$(rank_of "$to")
        if [ -z "$theirs" ]; then
            echo "layering: $f:${line%%:*}: \"$inc\": no folder $to in $LAYERS"
        elif [ "$theirs" -gt "$mine" ]; then
            echo "layering: $f:${line%%:*}: $own includes \"$inc\" from $to, a folder listed after it in $LAYERS"
        elif [ "$to" != "$own" ] && [ "${inc%_internal.h}" != "$inc" ]; then
            echo "layering: $f:${line%%:*}: \"$inc\" is private to $to"
        fi
    done
done > "${TMPDIR:-/tmp}/layering.$$"
if [ -s "${TMPDIR:-/tmp}/layering.$$" ]; then
    cat "${TMPDIR:-/tmp}/layering.$$"
    bad=1
fi
rm -f "${TMPDIR:-/tmp}/layering.$$"
[ "$bad" -eq 0 ] || exit 1
echo "layering: $(ls host/*/*.c host/*/*.h | wc -l) files in $(echo "$folders" | wc -l) folders keep the rule"
