#!/usr/bin/env bash
# Resolution independence of an edit (DESIGN §4): an edit made on a KEY-sized keyframe, applied by render-final at
# FINAL size, its edit effect ΔL box-filtered to KEY size, against the same edit rendered at KEY size. Both frames are
# box-filtered path traces with their own paths (their noise does not cancel), so the KEY-size frame gets FINAL/KEY
# times the samples per pixel: equal samples per unit of image area. Per channel the difference of the image means
# over mean |ΔL| (bound 3%) and the relative RMSE of ΔL (bound 0.25), as bench/final_edits.sh reports them.
# Usage: bench/final_edit_resolution.sh BUILD_DIR OUT_DIR (from the repository root). SCENE (default cornell), SPEC
# (default scenes/cornell/edits/fig2b_hue.json), KEY (320x240), FINAL (640x480), GATHER (4096), KEEP (256),
# EDIT_KEEP (100), SPP (at FINAL size, default 256) and BOUNCES (relight's and apply-edit's, default 0) override.
# Writes OUT_DIR/final_edit_resolution.json.
set -euo pipefail
build=$1
out=$2
mkdir -p "$out"
scene=${SCENE:-cornell}
spec=${SPEC:-scenes/cornell/edits/fig2b_hue.json}
key=${KEY:-320x240}
final=${FINAL:-640x480}
gather=${GATHER:-4096}
keep=${KEEP:-256}
edit_keep=${EDIT_KEEP:-100}
spp=${SPP:-256}
bounces=${BOUNCES:-0}
max_bounces=$((bounces < 0 ? -1 : bounces + 1))
file=scenes/$scene/$scene.gltf
kw=${key%x*} kh=${key#*x} fw=${final%x*} fh=${final#*x}
key_spp=$((spp * fw * fh / (kw * kh)))
"$build/precompute-transport" --make-gather "$file" --gather "$gather" -o "$out/shot.gather" --quiet
"$build/precompute-transport" "$file" "$out/shot.gather" --res "$key" --keep "$keep" -o "$out/key.transport" --quiet
"$build/apply-edit" "$file" "$out/shot.gather" "$out/key.transport" "$spec" --bounces "$bounces" -o "$out/key.edit" --quiet
"$build/compress-edits" "$out/key.edit" --keep "$edit_keep" -o "$out/key.cedit" --quiet
t0=$(date +%s.%N)
"$build/render-final" "$file" --res "$key" --spp "$key_spp" --max-bounces "$max_bounces" --gather "$out/shot.gather" \
  --edit "$out/key.cedit" -o "$out/key_final.exr" --quiet
t1=$(date +%s.%N)
"$build/render-final" "$file" --res "$final" --spp "$spp" --max-bounces "$max_bounces" --gather "$out/shot.gather" \
  --edit "$out/key.cedit" -o "$out/final.exr" --quiet
t2=$(date +%s.%N)
err=$("$build/image-error" --effect --final-reference "$out/final.exr" "$out/key_final.exr" --json)
python3 - "$key" "$final" "$key_spp" "$spp" "$(echo "$t1 - $t0" | bc)" "$(echo "$t2 - $t1" | bc)" "$err" \
  > "$out/final_edit_resolution.json" <<'PY'
import json, sys
key, final, key_spp, spp, key_s, final_s, err = sys.argv[1:8]
e = json.loads(err)
print(json.dumps({"key": key, "final": final, "key_spp": int(key_spp), "final_spp": int(spp),
                  "key_seconds": float(key_s), "final_seconds": float(final_s),
                  "mean_difference": e["mean_difference"], "relative_rmse": e["relative_rmse"]}, indent=1))
PY
cat "$out/final_edit_resolution.json"
