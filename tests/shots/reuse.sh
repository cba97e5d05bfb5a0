#!/usr/bin/env bash
# Transport reuse in Makefile.shots (DESIGN §2): the anim walk ends at frame 47 (1.9583 s) and
# holds still after it, so frames 47-52 have one state key (camera and geometry).
#  1. precompute-transport --state-keys: 44-46 differ from each other and from 47; 47-52 agree.
#  2. A dry run (make -n) of FRAMES=44-52 KEYS="44 52": four transports (44-47), and frames
#     48-52 (key 52's apply-edit, interp-keys, both relights) read f0047.transport as
#     themselves (--frame N); REUSE=0 computes nine.
#  3. A real run at 32x18 x 256 of FRAMES=46-48: two transports; frame 48's transport computed
#     on its own has the same sections as f0047.transport (only the header's frame and
#     command line differ), and relight of it gives the shot's frame-48 previews pixel for
#     pixel; reading f0046.transport as frame 48 is exit 3.
# usage: reuse.sh SOURCE_DIR BUILD_DIR
set -euo pipefail
src=${1:?usage: reuse.sh SOURCE_DIR BUILD_DIR} build=$(cd "${2:?usage: reuse.sh SOURCE_DIR BUILD_DIR}" && pwd)
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
cd "$src"
scene=scenes/anim/anim.gltf
fail() { echo "FAIL: $*" >&2; exit 1; }

# -- 1
keys=$("$build/precompute-transport" "$scene" --state-keys 44-52)
[ "$(wc -l <<<"$keys")" = 9 ] || fail "--state-keys 44-52 printed: $keys"
key() { awk -v f="$1" '$1 == f { print $2 }' <<<"$keys"; }
[ "$(key 44)" != "$(key 45)" ] && [ "$(key 45)" != "$(key 46)" ] && [ "$(key 46)" != "$(key 47)" ] ||
  fail "walking frames share a state key: $keys"
for f in 48 49 50 51 52; do [ "$(key $f)" = "$(key 47)" ] || fail "frame $f's state key differs from frame 47's: $keys"; done

# -- 2
args=(-s -f Makefile.shots BUILD="$build" OUT="$out/dry" SCENE=anim EDIT=walk_keyed FRAMES=44-52 KEYS="44 52")
plan=$(make "${args[@]}" -n shot)
count() { grep -c -- "$1" <<<"$plan" || true; }
check() {  # pattern, expected count
  local n; n=$(count "$1")
  [ "$n" = "$2" ] || { echo "$plan"; fail "'$1' would run $n times, expected $2"; }
}
check 'precompute-transport .*--frame' 4
for f in 44 45 46 47; do check "precompute-transport .*--frame \$(expr 00$f + 0)" 1; done
check "apply-edit .*f0047.transport .*--frame 52" 1
check "interp-keys .*f0047.transport .*--frame" 4
for f in 48 49 50 51; do check "interp-keys .*f0047.transport .*--frame $f " 1; done
check "relight .*f0047.transport --frame" 10
check "relight .*f0047.transport --frame 52 .*f0052_unedited.exr" 1
check "relight .*f0047.transport  *--bounce-cache [^ ]*f0047.bounce -o .*f0047_unedited.exr" 1
plan=$(make "${args[@]}" OUT="$out/dry0" REUSE=0 -n shot)
check 'precompute-transport .*--frame' 9
check '--frame [0-9]' 0

# -- 3
run=(-s -f Makefile.shots -o build -o setup BUILD="$build" OUT="$out/shot" SCENE=anim EDIT=walk_keyed FRAMES=46-48 KEYS=46
     RES=32x18 GATHER=256 KEEP=64 EDIT_KEEP=32 QUIET=-q)
make "${run[@]}" shot >/dev/null
d="$out/shot/anim"
ls "$d"/*.transport >"$out/transports"
[ "$(sed 's|.*/||' "$out/transports" | paste -sd' ')" = "f0046.transport f0047.transport" ] ||
  fail "transports made: $(cat "$out/transports")"
"$build/precompute-transport" "$scene" "$d/shot.gather" --res 32x18 --frame 48 --keep 64 -o "$out/f0048.transport" -q
bash tests/farm/same_data.sh "$build" "$d/f0047.transport" "$out/f0048.transport" >/dev/null ||
  fail "frame 48's own transport differs from frame 47's"
"$build/relight" "$scene" "$d/shot.gather" "$out/f0048.transport" -o "$out/own.exr" -q
idiff -q -fail 0 -warn 0 "$d/f0048_unedited.exr" "$out/own.exr" >/dev/null ||
  fail "frame 48 relit from the shared transport differs from its own transport's"
"$build/interp-keys" "$scene" "$d/shot.gather" "$out/f0048.transport" "$d/k0046_walk_keyed.cedit" -o "$out/own.cedit" -q
"$build/relight" "$scene" "$d/shot.gather" "$out/f0048.transport" --edit "$out/own.cedit" -o "$out/own_preview.exr" -q
idiff -q -fail 0 -warn 0 "$d/f0048_preview.exr" "$out/own_preview.exr" >/dev/null ||
  fail "frame 48's preview from the shared transport differs from its own transport's"
set +e
err=$("$build/relight" "$scene" "$d/shot.gather" "$d/f0046.transport" --frame 48 -o "$out/bad.exr" 2>&1)
code=$?
set -e
[ "$code" = 3 ] || fail "relight of frame 46's transport as frame 48: exit $code, expected 3 ($err)"
grep -q 'state key' <<<"$err" || fail "the error does not say why: $err"
[ ! -e "$out/bad.exr" ] || fail "a refused relight left its output"
echo "ok"
