#!/usr/bin/env bash
# same_data.sh BUILD DIR_A DIR_B: the two shot folders hold the same files (DIR_B's farm/
# aside), every container file (.gather .transport .edit .cedit) with the same sections
# and section checksums (inspect --json), every PNG the same bytes. Headers may differ
# (they record the output paths). Prints what it compared; exit 1 on a difference.
# same_data.sh BUILD FILE_A FILE_B: the same for two container files.
set -euo pipefail
build="$1" a="$2" b="$3"
if [ -f "$a" ]; then
  d="$(mktemp -d)"; trap 'rm -rf "$d"' EXIT
  mkdir "$d/a" "$d/b"; ln -s "$(realpath "$a")" "$d/a/x.${a##*.}"; ln -s "$(realpath "$b")" "$d/b/x.${a##*.}"
  exec "$0" "$build" "$d/a" "$d/b"
fi
(cd "$a" && find -L . -path ./farm -prune -o -type f -print | sort) > "$b.files.a"
(cd "$b" && find -L . -path ./farm -prune -o -type f -print | sort) > "$b.files.b"
diff "$b.files.a" "$b.files.b" || { echo "same_data: $b holds other files than $a" >&2; exit 1; }
sections() {
  "$build/inspect" --json "$1" | python3 -c '
import json, sys
for s in json.load(sys.stdin)["files"][0]["sections"]: print(s["name"], s["checksum"])'
}
containers=0 images=0
while read -r f; do
  case "$f" in
    *.gather|*.transport|*.edit|*.cedit)
      sa="$(sections "$a/$f")"; sb="$(sections "$b/$f")"
      [ -n "$sa" ] && [ "$sa" = "$sb" ] || { echo "same_data: $b/$f: sections differ from $a/$f:"; diff <(echo "$sa") <(echo "$sb"); exit 1; } >&2
      containers=$((containers + 1)) ;;
    *.png) cmp "$a/$f" "$b/$f" >&2 || exit 1; images=$((images + 1)) ;;
  esac
done < "$b.files.a"
rm -f "$b.files.a" "$b.files.b"
echo "$containers containers $images images"
