#!/usr/bin/env bash
# Path tracer: relative RMSE and image-mean difference against a high-spp reference
# rendered in the same run, against samples per pixel and wall time; 3 runs per
# configuration (different seeds), medians reported. Expected slope of log RMSE against
# log spp: -0.5.
set -euo pipefail
build=$1
out=$2
mkdir -p "$out"
res=${RES:-160x120}
ref_spp=${REF_SPP:-2048}
runs=${RUNS:-3}
csv="$out/pathtracer.csv"
echo "scene,spp,run,seconds,peak_memory_mib,relative_rmse,relative_mean_difference" > "$csv"
for scene in cornell room; do
  file=scenes/$scene/$scene.gltf
  ref="$out/${scene}_ref.exr"
  if [ ! -f "$ref" ]; then
    echo "reference $scene at $ref_spp spp" >&2
    "$build/render-final" "$file" --res "$res" --spp "$ref_spp" --seed 999 -o "$ref" --quiet
  fi
  for spp in 1 4 16 64 256; do
    for run in $(seq 1 "$runs"); do
      img="$out/${scene}_${spp}_${run}.exr"
      json=$("$build/render-final" "$file" --res "$res" --spp "$spp" --seed "$run" -o "$img" --quiet --json)
      err=$("$build/image-error" "$img" "$ref" --json)
      python3 - "$scene" "$spp" "$run" "$json" "$err" >> "$csv" <<'PY'
import json, sys
scene, spp, run, j, e = sys.argv[1], sys.argv[2], sys.argv[3], json.loads(sys.argv[4]), json.loads(sys.argv[5])
print(f"{scene},{spp},{run},{j['seconds']:.4f},{j['peak_memory_mib']:.1f},{e['relative_rmse']:.6f},{e['relative_mean_difference']:.6f}")
PY
      rm -f "$img"
    done
  done
done
python3 "$(dirname "$0")/summarize.py" "$csv" spp > "$out/summary.txt"
cat "$out/summary.txt"
if command -v gnuplot >/dev/null; then
  gnuplot <<GP
set terminal pngcairo size 900,600
set output "$out/pathtracer_error_vs_time.png"
set datafile separator ","
set logscale xy
set xlabel "wall time (s)"
set ylabel "relative RMSE vs reference"
set key top right
plot "< awk -F, '\$1==\"cornell\"' $csv" using 4:6 with points pt 7 title "cornell", \
     "< awk -F, '\$1==\"room\"' $csv" using 4:6 with points pt 5 title "room"
GP
  echo "plot: $out/pathtracer_error_vs_time.png"
fi
