#!/usr/bin/env bash
# Final gathering against the path tracer, one run (DESIGN §10, "Final gathering"):
#  1. error against time on room and cornell at RES (320x240): relative RMSE of the beauty
#     against a REF_SPP path-traced reference rendered in the same run, for a ladder of path
#     tracer spp and of fg settings; the equal-time ratio: fg's RMSE over the path tracer's at
#     fg's time (the path tracer's RMSE scaled from its nearest run by sqrt(t_pt/t_fg), its
#     measured slope is -0.5, bench/pathtracer.sh);
#  2. bias: fg's image mean against the reference on cornell, room, stairs and vinc3r-cornell
#     (BIAS_RES, default 160x120) with fg's default settings at 16 spp;
#  3. light leaks: relative RMSE of fg in 16x16 windows at the inner corners of room and stairs
#     over the image's (target <= 3);
#  4. memory: photon map and cache bytes and the process's peak at 640x480 on room;
#  5. edit overhead: cornell fg with and without the fig2b edit (same seed), wall time ratio.
# Writes $out/fg.csv, $out/fg_bias.csv, $out/summary.txt and $out/fg_error_vs_time.png (gnuplot).
set -euo pipefail
build=$1
out=$2
mkdir -p "$out"
res=${RES:-320x240}
bias_res=${BIAS_RES:-160x120}
ref_spp=${REF_SPP:-4096}
rf=$build/render-final
ie=$build/image-error
err() { "$ie" "$1" "$2" --json "${@:3}" | python3 -c 'import json,sys; j=json.load(sys.stdin); print("%.6f,%.6f" % (j["relative_rmse"], j["relative_mean_difference"]))'; }
secs() { python3 -c 'import json,sys; j=json.load(sys.stdin); print("%.4f" % j["seconds"])'; }
# 16x16 windows at inner corners, placed on the 320x240 frame and scaled to RES's width:
# room's back-right wall corner under the ceiling and above the floor; stairs' step corners.
windows() {
  local w=${res%x*} list
  case $1 in room) list="172,4 172,100" ;; stairs) list="56,128 100,80" ;; esac
  for p in $list; do echo "$(( ${p%,*} * w / 320 )),$(( ${p#*,} * w / 320 ))"; done
}
scene_file() { case $1 in vinc3r-cornell) echo scenes/vinc3r-cornell/cornellBox-2.80-Eevee-gltf.gltf ;; *) echo "scenes/$1/$1.gltf" ;; esac; }

csv=$out/fg.csv
echo "scene,integrator,setting,seconds,relative_rmse,relative_mean_difference" > "$csv"
for scene in cornell room; do
  file=$(scene_file $scene)
  ref=$out/${scene}_ref_${res}.exr
  [ -f "$ref" ] || "$rf" "$file" --res "$res" --spp "$ref_spp" --seed 999 -o "$ref" --quiet
  for spp in 4 16 64; do
    t=$("$rf" "$file" --res "$res" --spp $spp --seed 1 -o "$out/img.exr" --quiet --json | secs)
    echo "$scene,path,spp=$spp,$t,$(err "$out/img.exr" "$ref")" >> "$csv"
  done
  # fg's camera samples are cheap (direct light and a cache lookup each): its ladder raises
  # spp with the gather rays.
  for setting in "4 64" "16 128" "64 256"; do
    set -- $setting
    t=$("$rf" "$file" --res "$res" --integrator fg --spp $1 --fg-rays $2 --seed 1 -o "$out/img.exr" --quiet --json | secs)
    echo "$scene,fg,spp=$1 rays=$2,$t,$(err "$out/img.exr" "$ref")" >> "$csv"
    if [ "$1" = 16 ] && [ "$scene" = room ]; then
      for w in $(windows room); do
        echo "$scene,fg-window,${w/,/:},$t,$(err "$out/img.exr" "$ref" --window "$w,16,16")" >> "$csv"
      done
    fi
  done
done

bias=$out/fg_bias.csv
echo "scene,fg_seconds,relative_mean_difference,relative_rmse,indirect_relative_mean_difference" > "$bias"
for scene in cornell room stairs vinc3r-cornell; do
  file=$(scene_file $scene)
  ref=$out/${scene}_ref_${bias_res}.exr
  [ -f "$ref" ] || "$rf" "$file" --res "$bias_res" --spp "$ref_spp" --seed 999 -o "$ref" --quiet
  t=$("$rf" "$file" --res "$bias_res" --integrator fg --spp 16 --seed 1 -o "$out/img.exr" --quiet --json | secs)
  e=$(err "$out/img.exr" "$ref")
  ei=$(err "$out/img.exr" "$ref" --layer indirect)
  echo "$scene,$t,${e#*,},${e%,*},${ei#*,}" >> "$bias"
  if [ "$scene" = stairs ] && [ "$bias_res" = "$res" ]; then
    for w in $(windows stairs); do
      echo "stairs,fg-window,${w/,/:},$t,$(err "$out/img.exr" "$ref" --window "$w,16,16")" >> "$csv"
    done
  fi
done

memory=$("$rf" scenes/room/room.gltf --res 640x480 --integrator fg --spp 1 -o "$out/img.exr" --quiet --json |
  python3 -c 'import json,sys; j=json.load(sys.stdin); f=j["fg"]; print("%.1f,%.1f,%.1f" % (f["photon_map_bytes"] / 2**20, f["cache_bytes"] / 2**20, j["peak_memory_mib"]))')

tmp=$out/edit
mkdir -p "$tmp"
g=$tmp/shot.gather
pt=$build/precompute-transport
if [ ! -f "$tmp/k.cedit" ]; then
  "$pt" --make-gather scenes/cornell/cornell.gltf --gather 4096 -o "$g" --quiet
  "$pt" scenes/cornell/cornell.gltf "$g" --res "$bias_res" --keep 256 -o "$tmp/f.transport" --quiet
  "$build/apply-edit" scenes/cornell/cornell.gltf "$g" "$tmp/f.transport" scenes/cornell/edits/fig2b_hue.json -o "$tmp/k.edit" --quiet
  "$build/compress-edits" "$tmp/k.edit" --keep 100 -o "$tmp/k.cedit" --quiet
fi
plain=() edited=()
for run in 1 2 3; do
  plain+=("$("$rf" scenes/cornell/cornell.gltf --res "$bias_res" --integrator fg --spp 16 -o "$tmp/plain.exr" --quiet --json | secs)")
  edited+=("$("$rf" scenes/cornell/cornell.gltf --res "$bias_res" --integrator fg --spp 16 --gather "$g" --edit "$tmp/k.cedit" -o "$tmp/edited.exr" --quiet --json | secs)")
done

python3 - "$csv" "$bias" "$memory" "${plain[*]}" "${edited[*]}" > "$out/summary.txt" <<'PY'
import csv, math, statistics, sys
rows = list(csv.DictReader(open(sys.argv[1])))
print("error against time (relative RMSE of the beauty against the reference):")
for r in rows:
    print(f"  {r['scene']:8s} {r['integrator']:9s} {r['setting']:16s} {float(r['seconds']):8.2f} s  rmse {float(r['relative_rmse']):.4f}  mean {float(r['relative_mean_difference']):+.4f}")
print("equal time (path tracer's RMSE scaled to fg's time from its nearest run, slope -0.5):")
for scene in ("cornell", "room"):
    pt = [r for r in rows if r["scene"] == scene and r["integrator"] == "path"]
    for f in (r for r in rows if r["scene"] == scene and r["integrator"] == "fg"):
        t = float(f["seconds"])
        near = min(pt, key=lambda r: abs(math.log(float(r["seconds"]) / t)))
        rmse_pt = float(near["relative_rmse"]) * math.sqrt(float(near["seconds"]) / t)
        print(f"  {scene:8s} {f['setting']:16s} fg/path RMSE at equal time {float(f['relative_rmse']) / rmse_pt:.2f} (target <= 0.5)")
    whole = [r for r in rows if r["scene"] == scene and r["integrator"] == "fg" and r["setting"].startswith("spp=16")]
    for w in (r for r in rows if r["scene"] == scene and r["integrator"] == "fg-window"):
        print(f"  {scene:8s} corner window {w['setting']}: RMSE {float(w['relative_rmse']):.4f} = {float(w['relative_rmse']) / float(whole[0]['relative_rmse']):.2f}x the image's (target <= 3)" if whole else "")
bias_rows = list(csv.DictReader(open(sys.argv[2])))
for w in (r for r in rows if r["scene"] == "stairs"):
    image = [b for b in bias_rows if b["scene"] == "stairs"][0]
    print(f"  stairs   corner window {w['setting']}: RMSE {float(w['relative_rmse']):.4f} = {float(w['relative_rmse']) / float(image['relative_rmse']):.2f}x the image's (target <= 3)")
print("bias (fg defaults, --spp 16, against the reference):")
for r in bias_rows:
    print(f"  {r['scene']:15s} mean {float(r['relative_mean_difference']):+.4f} (indirect {float(r['indirect_relative_mean_difference']):+.4f})  rmse {float(r['relative_rmse']):.4f}  {float(r['fg_seconds']):.2f} s")
pm, cache, peak = sys.argv[3].split(",")
print(f"room 640x480: photon map {pm} MiB, cache {cache} MiB, process peak {peak} MiB (target < 2048)")
plain = statistics.median(map(float, sys.argv[4].split())); edited = statistics.median(map(float, sys.argv[5].split()))
print(f"edit overhead (cornell fig2b, median of 3): {edited:.2f} s / {plain:.2f} s = {edited / plain:.2f}x (target <= 1.10)")
PY
cat "$out/summary.txt"
if command -v gnuplot >/dev/null; then
  gnuplot <<GP
set terminal pngcairo size 900,600
set output "$out/fg_error_vs_time.png"
set datafile separator ","
set logscale xy
set xlabel "wall time (s)"
set ylabel "relative RMSE vs reference"
set key top right
plot "< awk -F, '\$1==\"cornell\" && \$2==\"path\"' $csv" using 4:5 with linespoints pt 7 title "cornell path", \
     "< awk -F, '\$1==\"cornell\" && \$2==\"fg\"' $csv" using 4:5 with linespoints pt 5 title "cornell fg", \
     "< awk -F, '\$1==\"room\" && \$2==\"path\"' $csv" using 4:5 with linespoints pt 9 title "room path", \
     "< awk -F, '\$1==\"room\" && \$2==\"fg\"' $csv" using 4:5 with linespoints pt 11 title "room fg"
GP
  echo "plot: $out/fg_error_vs_time.png"
fi
