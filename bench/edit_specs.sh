#!/usr/bin/env bash
# Every bundled edit spec through apply-edit and compress-edits: the cedit's bytes and the relit edited indirect
# with the committed (compressed) edit against the raw edit of the same run (relight reads both; the raw edit is the
# sample-domain formula, so the difference is what compression costs). One transport per scene, made once and kept.
# Usage: bench/edit_specs.sh BUILD_DIR OUT_DIR (from the repository root); RES, GATHER, KEEP (transport), EDIT_KEEP
# override the shot defaults. Writes OUT_DIR/edit_specs.csv.
set -euo pipefail
. "$(dirname "$0")/shot_inputs.sh"
build=$1
out=$2
mkdir -p "$out"
res=${RES:-320x240}
gather=${GATHER:-16384}
keep=${KEEP:-1024}
edit_keep=${EDIT_KEEP:-100}
csv="$out/edit_specs.csv"
echo "scene,spec,res,gather,edit_keep,edited_rows,raw_bytes,cedit_bytes,coefficients,edited_relative_rmse,edited_relative_mean_difference" > "$csv"
for scene in cornell room stairs; do
  file=scenes/$scene/$scene.gltf
  tag="${scene}_${res}_${gather}"
  shot_inputs "$build" "$file" "$gather" "$res" "$keep" "$out/$tag"
  for spec in scenes/$scene/edits/*.json; do
    name=$(basename "$spec" .json)
    base="$out/${tag}_$name"
    apply=$("$build/apply-edit" "$file" "$out/$tag.gather" "$out/$tag.transport" "$spec" -o "$base.edit" --quiet --json)
    comp=$("$build/compress-edits" "$base.edit" --keep "$edit_keep" -o "$base.cedit" --quiet --json)
    "$build/relight" "$file" "$out/$tag.gather" "$out/$tag.transport" --edit "$base.edit" -o "${base}_raw.exr" --quiet
    "$build/relight" "$file" "$out/$tag.gather" "$out/$tag.transport" --edit "$base.cedit" -o "${base}_cedit.exr" --quiet
    err=$("$build/image-error" "${base}_cedit.exr" "${base}_raw.exr" --layer edited_indirect --json)
    python3 - "$scene" "$name" "$res" "$gather" "$edit_keep" "$apply" "$comp" "$err" "$(stat -c %s "$base.edit")" \
      "$(stat -c %s "$base.cedit")" >> "$csv" <<'PY'
import json, sys
scene, name, res, gather, k = sys.argv[1:6]
apply, comp, err = (json.loads(a) for a in sys.argv[6:9])
print(f"{scene},{name},{res},{gather},{k},{apply['edited_rows']},{sys.argv[9]},{sys.argv[10]},{comp['coefficients']},"
      f"{err['relative_rmse']:.6f},{err['relative_mean_difference']:+.6f}")
PY
    rm -f "${base}_raw.exr" "${base}_cedit.exr"
  done
done
column -s, -t "$csv"
