#!/usr/bin/env bash
# Makefile.shots over a frame range is incremental (DESIGN §2): with every output up to date
# (make -t), changing the spec of key 24 of keys 0 24 47 re-runs only that key's apply-edit
# and compress-edits, interp-keys for the frames between its neighbouring keys (1-23, 25-46),
# and their previews and key 24's; no transport, no unedited preview, nothing for frames 0
# and 47. A dry run (make -n) lists what would run; no tool is executed.
set -euo pipefail
src=${1:?usage: incremental.sh SOURCE_DIR}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
mkdir -p "$out/edits" "$out/nobuild"
cp "$src/scenes/anim/edits/walk_keyed.json" "$out/edits/a.json"
cp "$src/scenes/anim/edits/walk_keyed.json" "$out/edits/b.json"
args=(-s -C "$src" -f Makefile.shots OUT="$out/shot" BUILD="$out/nobuild" EDITS="$out/edits" SCENE=anim
      FRAMES=0-47 KEYS="0 24 47" EDIT=a EDIT_24=b)
make "${args[@]}" -t shot >/dev/null
count() { grep -c -- "$1" <<<"$plan" || true; }
plan=$(make "${args[@]}" -n shot)
if [ -n "$(grep -E 'precompute-transport|apply-edit|compress-edits|interp-keys|relight|render-final' <<<"$plan")" ]; then
  echo "FAIL: an up-to-date shot would re-run tools:"; echo "$plan"; exit 1
fi
sleep 1.1  # coarse file systems: the spec must be newer than everything made from it
touch "$out/edits/b.json"
plan=$(make "${args[@]}" -n shot)
fail=0
check() {  # pattern, expected count
  local n; n=$(count "$1")
  if [ "$n" != "$2" ]; then echo "FAIL: '$1' would run $n times, expected $2"; fail=1; fi
}
check 'precompute-transport' 0
check 'apply-edit' 1
check 'apply-edit.*k0024_b.edit' 1
check 'compress-edits.*k0024_b.edit' 1
check 'interp-keys' 45
check 'interp-keys.*f0001.transport' 1
check 'interp-keys.*f0046.transport' 1
check 'unedited.exr' 0
check 'preview.exr' 46
check 'f0000_preview.exr' 0
check 'f0047_preview.exr' 0
check 'f0024_preview.exr' 1
if [ "$fail" = 1 ]; then echo "$plan"; exit 1; fi
# A frame between keys 24 and 47 interpolates from exactly those two.
grep -q -- "f0030.transport $out/shot/anim/k0024_b.cedit $out/shot/anim/k0047_a.cedit --interp linear" <<<"$plan" ||
  { echo "FAIL: frame 30 is not interpolated from keys 24 and 47"; echo "$plan"; exit 1; }
echo "ok"
