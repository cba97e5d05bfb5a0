#!/usr/bin/env bash
# relight's edit-row keep (DESIGN §4, "Estimators that must agree"): the default `--edit-keep inputs` (each row of
# E = D∘T + O keeps as many coefficients as its T and O rows hold) against a fixed count (BASELINE, default 256), on
# the shots bench/final_edits.sh leaves in its OUT_DIR. Per spec: E's coefficients per row and culling error, the
# matrix update's seconds and a frame's seconds (median of RUNS interleaved runs, default 3, and their ratio), and
# the edit effect against the path tracer's (render-final's edit_effect, as final_edits.csv has it) for both.
# Usage: bench/edit_keep.sh BUILD_DIR FINAL_EDITS_OUT_DIR (from the repository root); BASELINE, RUNS, BOUNCES override.
# Writes FINAL_EDITS_OUT_DIR/edit_keep.csv.
set -euo pipefail
build=$1
dir=$2
baseline=${BASELINE:-256}
runs=${RUNS:-3}
bounces=${BOUNCES:-0}
csv="$dir/edit_keep.csv"
echo "shot,spec,keep,e_coefficients_per_row,e_mean_row_error,update_seconds,frame_seconds,update_ratio,frame_ratio,mean_diff_r,mean_diff_g,mean_diff_b,relative_rmse" > "$csv"
for final in "$dir"/*_final.exr; do
  base=${final%_final.exr}
  name=$(basename "$base")
  shot=${name%_fig*}
  spec=${name#"$shot"_}
  scene=${shot%%_*}
  file=scenes/$scene/$scene.gltf
  declare -A update frame
  for run in $(seq 1 "$runs"); do
    for keep in "$baseline" inputs; do
      "$build/relight" "$file" "$dir/$shot.gather" "$dir/$shot.transport" --edit "$base.cedit" --bounces "$bounces" \
        --edit-keep "$keep" -o "$dir/keep_$keep.exr" --quiet --json > "$dir/keep_$keep.json"
      read -r u f e c < <(python3 -c "import json,sys; d=json.load(open(sys.argv[1])); e=d['edit']
print(e['matrix_update_seconds'], d['timings']['total'], e['mean_row_error'], e['coefficients_per_row'])" "$dir/keep_$keep.json")
      update[$keep]+="$u "
      frame[$keep]+="$f "
      echo "$e $c" > "$dir/keep_$keep.cull"
    done
  done
  median() { tr ' ' '\n' <<< "$1" | grep . | sort -g | awk '{v[NR]=$1} END {print v[int((NR+1)/2)]}'; }
  ub=$(median "${update[$baseline]}") fb=$(median "${frame[$baseline]}")
  for keep in "$baseline" inputs; do
    u=$(median "${update[$keep]}") f=$(median "${frame[$keep]}")
    read -r e c < "$dir/keep_$keep.cull"
    err=$("$build/image-error" --effect "$final" "$dir/keep_$keep.exr" --json)
    python3 - "$shot" "$spec" "$keep" "$c" "$e" "$u" "$f" "$ub" "$fb" "$err" >> "$csv" <<'PY'
import json, sys
shot, spec, keep, c, e, u, f, ub, fb, err = sys.argv[1:11]
r = json.loads(err)
d = r["mean_difference"]
print(f"{shot},{spec},{keep},{float(c):.1f},{float(e):.4f},{float(u):.3f},{float(f):.4f},{float(u) / float(ub):.2f},"
      f"{float(f) / float(fb):.2f},{d[0]:+.4f},{d[1]:+.4f},{d[2]:+.4f},{r['relative_rmse']:.4f}")
PY
  done
  unset update frame
done
rm -f "$dir"/keep_*.exr "$dir"/keep_*.json "$dir"/keep_*.cull
column -s, -t "$csv"
