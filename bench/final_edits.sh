#!/usr/bin/env bash
# Renderer independence on every bundled edit spec (DESIGN §4): the edit effect ΔL of render-final --edit (the path
# tracer's edit_effect layer, same seed with and without the edit) against relight's (edited_indirect − indirect),
# bounce counts matched (relight --bounces B, apply-edit --bounces B, render-final --max-bounces B+1) and pixels matched
# (render-final --pixel-sampling centre: every camera sample through the point relight's view sample is). Per channel the
# difference of the image means over mean |ΔL| (bound 3%) and the relative RMSE of ΔL (bound 0.25). And the overhead:
# render-final with the edit against without, interleaved runs of the same build, median ratio.
# Usage: bench/final_edits.sh BUILD_DIR OUT_DIR (from the repository root). RES, GATHER, KEEP, EDIT_KEEP (compress-edits),
# RELIGHT_EDIT_KEEP (relight --edit-keep, coefficients per edit row E = D∘T + O, default inputs: as many as the row's T and O hold; 0 keeps every one), SPP,
# BOUNCES (relight's; default 0, i.e. one indirect bounce), PIXEL_SAMPLING (default centre; box compares the
# box-filtered frame), RUNS (overhead repetitions, default 3; 0 skips it) and
# SCENES (default "cornell room stairs") and TRANSPORT_ARGS (precompute-transport's, e.g. "--near-field 2") override.
# Writes OUT_DIR/final_edits.csv and OUT_DIR/overhead.csv.
set -euo pipefail
. "$(dirname "$0")/shot_inputs.sh"
build=$1
out=$2
mkdir -p "$out"
res=${RES:-128x96}
gather=${GATHER:-4096}
keep=${KEEP:-256}
edit_keep=${EDIT_KEEP:-100}
relight_edit_keep=${RELIGHT_EDIT_KEEP:-inputs}
spp=${SPP:-256}
bounces=${BOUNCES:-0}
runs=${RUNS:-3}
pixel_sampling=${PIXEL_SAMPLING:-centre}
max_bounces=$((bounces < 0 ? -1 : bounces + 1))
csv="$out/final_edits.csv"
echo "scene,spec,res,gather,spp,relight_bounces,mean_diff_r,mean_diff_g,mean_diff_b,relative_rmse,mean_abs_r,mean_abs_g,mean_abs_b,final_seconds" > "$csv"
for scene in ${SCENES:-cornell room stairs}; do
  file=scenes/$scene/$scene.gltf
  tag="${scene}_${res}_${gather}${TRANSPORT_ARGS:+_$(echo "$TRANSPORT_ARGS" | tr -c 'a-zA-Z0-9.\n' '_')}"
  shot_inputs "$build" "$file" "$gather" "$res" "$keep" "$out/$tag"
  for spec in scenes/$scene/edits/*.json; do
    name=$(basename "$spec" .json)
    base="$out/${tag}_$name"
    "$build/apply-edit" "$file" "$out/$tag.gather" "$out/$tag.transport" "$spec" --bounces "$bounces" -o "$base.edit" --quiet
    "$build/compress-edits" "$base.edit" --keep "$edit_keep" -o "$base.cedit" --quiet
    "$build/relight" "$file" "$out/$tag.gather" "$out/$tag.transport" --edit "$base.cedit" --bounces "$bounces" \
      --edit-keep "$relight_edit_keep" -o "${base}_preview.exr" --quiet
    start=$(date +%s.%N)
    "$build/render-final" "$file" --res "$res" --spp "$spp" --max-bounces "$max_bounces" --pixel-sampling "$pixel_sampling" \
      --gather "$out/$tag.gather" --edit "$base.cedit" -o "${base}_final.exr" --quiet
    seconds=$(echo "$(date +%s.%N) - $start" | bc)
    err=$("$build/image-error" --effect "${base}_final.exr" "${base}_preview.exr" --json)
    python3 - "$scene" "$name" "$res" "$gather" "$spp" "$bounces" "$err" "$seconds" >> "$csv" <<'PY'
import json, sys
scene, name, res, gather, spp, bounces, err, seconds = sys.argv[1:9]
e = json.loads(err)
d, a = e["mean_difference"], e["mean_abs"]
print(f"{scene},{name},{res},{gather},{spp},{bounces},{d[0]:+.4f},{d[1]:+.4f},{d[2]:+.4f},{e['relative_rmse']:.4f},"
      f"{a[0]:.4g},{a[1]:.4g},{a[2]:.4g},{float(seconds):.1f}")
PY
  done
done
column -s, -t "$csv"

[ "$runs" -gt 0 ] || exit 0
# Overhead: the default shot's edit (cornell fig2b_hue) with and without --edit, interleaved, same seed.
file=scenes/cornell/cornell.gltf
tag="cornell_${res}_${gather}"
ocsv="$out/overhead.csv"
echo "run,seconds_plain,seconds_edit,ratio" > "$ocsv"
for run in $(seq 1 "$runs"); do
  t0=$(date +%s.%N)
  "$build/render-final" "$file" --res "$res" --spp "$spp" -o "$out/plain.exr" --quiet
  t1=$(date +%s.%N)
  "$build/render-final" "$file" --res "$res" --spp "$spp" --gather "$out/$tag.gather" --edit "$out/${tag}_fig2b_hue.cedit" \
    -o "$out/edit.exr" --quiet
  t2=$(date +%s.%N)
  echo "$run,$(echo "$t1 - $t0" | bc),$(echo "$t2 - $t1" | bc),$(echo "scale=4; ($t2 - $t1) / ($t1 - $t0)" | bc)" >> "$ocsv"
done
rm -f "$out/plain.exr" "$out/edit.exr"
column -s, -t "$ocsv"
sort -t, -k4 -g <(tail -n +2 "$ocsv") | awk -F, '{r[NR]=$4} END {print "median ratio (edit / plain):", r[int((NR+1)/2)]}'
