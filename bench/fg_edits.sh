#!/usr/bin/env bash
# Final gathering applies edits as the path tracer does (DESIGN §4, §10): on every bundled edit spec, the edit effect ΔL
# of render-final --integrator fg --edit (its edit_effect layer) against the path tracer's, same edit file, one indirect
# bounce in both (--max-bounces 1), both box-filtered (fg has no centre sampling). Per channel the difference of the
# image means over mean |ΔL| (bound 3%) and the relative RMSE of ΔL (bound 0.25), for each fg seed against one path
# reference (seed 1). Time is fg's render seconds from its --json.
# Usage: bench/fg_edits.sh BUILD_DIR OUT_DIR (from the repository root). RES (default 128x96), GATHER (4096), KEEP (256),
# EDIT_KEEP (compress-edits, 100), PATH_SPP (2048), FG_SPP (16), SEEDS (fg seeds, default "1 2 3"), FG_ARGS (extra fg
# options, e.g. "--fg-rays 1024") and SCENES (default "cornell room stairs") override.
# Writes OUT_DIR/fg_edits.csv.
set -euo pipefail
. "$(dirname "$0")/shot_inputs.sh"
build=$1
out=$2
mkdir -p "$out"
res=${RES:-128x96}
gather=${GATHER:-4096}
keep=${KEEP:-256}
edit_keep=${EDIT_KEEP:-100}
path_spp=${PATH_SPP:-2048}
fg_spp=${FG_SPP:-16}
read -r -a fg_args <<< "${FG_ARGS:-}"
csv="$out/fg_edits.csv"
echo "scene,spec,res,path_spp,fg_spp,fg_args,seed,mean_diff_r,mean_diff_g,mean_diff_b,relative_rmse,fg_seconds" > "$csv"
for scene in ${SCENES:-cornell room stairs}; do
  file=scenes/$scene/$scene.gltf
  tag="${scene}_${res}_${gather}"
  shot_inputs "$build" "$file" "$gather" "$res" "$keep" "$out/$tag"
  for spec in scenes/$scene/edits/*.json; do
    name=$(basename "$spec" .json)
    base="$out/${tag}_$name"
    [ -f "$base.cedit" ] || {
      "$build/apply-edit" "$file" "$out/$tag.gather" "$out/$tag.transport" "$spec" -o "$base.edit" --quiet
      "$build/compress-edits" "$base.edit" --keep "$edit_keep" -o "$base.cedit" --quiet
    }
    path="${base}_path${path_spp}.exr"
    [ -f "$path" ] || "$build/render-final" "$file" --res "$res" --spp "$path_spp" --max-bounces 1 \
      --gather "$out/$tag.gather" --edit "$base.cedit" -o "$path" --quiet
    for seed in ${SEEDS:-1 2 3}; do
      fg="${base}_fg.exr"
      seconds=$("$build/render-final" "$file" --res "$res" --integrator fg --spp "$fg_spp" --seed "$seed" --max-bounces 1 \
        --gather "$out/$tag.gather" --edit "$base.cedit" -o "$fg" --quiet --json "${fg_args[@]}" |
        python3 -c 'import json,sys; print("%.2f" % json.load(sys.stdin)["seconds"])')
      err=$("$build/image-error" --effect --final-reference "$fg" "$path" --json)
      python3 - "$scene" "$name" "$res" "$path_spp" "$fg_spp" "${FG_ARGS:-}" "$seed" "$err" "$seconds" >> "$csv" <<'PY'
import json, sys
scene, name, res, path_spp, fg_spp, fg_args, seed, err, seconds = sys.argv[1:10]
e = json.loads(err)
d = e["mean_difference"]
print(f"{scene},{name},{res},{path_spp},{fg_spp},{fg_args},{seed},{d[0]:+.4f},{d[1]:+.4f},{d[2]:+.4f},"
      f"{e['relative_rmse']:.4f},{seconds}")
PY
    done
  done
done
column -s, -t "$csv"
