#!/usr/bin/env bash
# Final gathering against the path tracer, one run (DESIGN §10, "Final gathering"):
#  1. error against time on room and cornell at RES (320x240): relative RMSE of the beauty
#     against a REF_SPP path-traced reference (rendered once and kept in OUT), for a ladder of
#     path tracer spp and of fg settings, RUNS (3) interleaved runs each, wall and CPU time;
#     the equal-time ratio: fg's RMSE over the path tracer's at fg's time (the path tracer's
#     RMSE scaled from its nearest rung by sqrt(t_pt/t_fg), its measured slope is -0.5,
#     bench/pathtracer.sh), by wall and by CPU time, from the medians over the runs;
#  2. bias: fg's image mean against the reference on cornell, room, stairs and vinc3r-cornell
#     (BIAS_RES, default 160x120) with fg's default settings at 16 spp;
#  3. light leaks: relative RMSE of fg in 16x16 windows at the inner corners of room and stairs
#     over the image's (target <= 3);
#  4. memory: photon map and cache bytes and the process's peak at 640x480 on room;
#  5. edit overhead: cornell fg with and without the fig2b edit (same seed), wall time ratio.
# SCENES (default "cornell room") limits part 1; PARTS (default "time bias memory edit")
# picks among 1 (with 3's room windows), 2 (with 3's stairs windows), 4 and 5.
# Writes $out/fg.csv, $out/fg_median.csv, $out/fg_bias.csv, $out/summary.txt and
# $out/fg_error_vs_time.png (gnuplot: error against wall and against CPU time).
set -euo pipefail
build=$1
out=$2
mkdir -p "$out"
res=${RES:-320x240}
bias_res=${BIAS_RES:-160x120}
ref_spp=${REF_SPP:-4096}
parts=" ${PARTS:-time bias memory edit} "
part() { [[ $parts == *" $1 "* ]]; }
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

# A render's wall and CPU time (all threads), both from scene load to the finished image (--json).
timed() { "$@" | python3 -c 'import json,sys; j=json.load(sys.stdin); print("%.4f,%.4f" % (j["seconds"], j["cpu_seconds"]))'; }
runs=${RUNS:-3}
# The ladders: rung i of the path tracer and of fg run one after the other (interleaved, so a
# load change on a shared machine falls on both), RUNS times over seeds 1..RUNS.
path_ladder=(${PATH_LADDER:-4 16 64})
# fg's rungs, render-final options each; FG_LADDER overrides them (';' between rungs). A quick
# frame takes fewer of everything fg spends before its pixels: 64 rays a record, 20k photons
# and 8 glossy rays a pixel; the other rungs raise spp and rays at fg's defaults.
fg_ladder_default="--spp 4 --fg-rays 64 --fg-photons 20000 --fg-glossy-rays 8;--spp 16 --fg-rays 128;--spp 64 --fg-rays 256"
IFS=';' read -r -a fg_ladder <<< "${FG_LADDER:-$fg_ladder_default}"
[ ${#fg_ladder[@]} -eq ${#path_ladder[@]} ] || { echo "fg.sh: PATH_LADDER and FG_LADDER need as many rungs" >&2; exit 2; }

csv=$out/fg.csv
echo "scene,integrator,setting,run,seconds,cpu_seconds,relative_rmse,relative_mean_difference" > "$csv"
part time && for scene in ${SCENES:-cornell room}; do
  file=$(scene_file $scene)
  ref=$out/${scene}_ref_${res}.exr
  [ -f "$ref" ] || "$rf" "$file" --res "$res" --spp "$ref_spp" --seed 999 -o "$ref" --quiet
  for run in $(seq 1 "$runs"); do
    for i in "${!path_ladder[@]}"; do
      spp=${path_ladder[$i]}
      t=$(timed "$rf" "$file" --res "$res" --spp $spp --seed $run -o "$out/img.exr" --quiet --json)
      echo "$scene,path,spp=$spp,$run,$t,$(err "$out/img.exr" "$ref")" >> "$csv"
      setting=${fg_ladder[$i]}
      img=$out/img.exr
      [ "$run" = 1 ] && img=$out/${scene}_fg_rung$i.exr
      t=$(timed "$rf" "$file" --res "$res" --integrator fg $setting --seed $run -o "$img" --quiet --json)
      echo "$scene,fg,$(echo $setting | sed 's/--fg-//g; s/--//g; s/ \([0-9]\)/=\1/g'),$run,$t,$(err "$img" "$ref")" >> "$csv"
    done
  done
done
# Light leaks at room's corners: fg at its defaults and 16 spp.
part time && [[ " ${SCENES:-room} " == *" room "* ]] && {
"$rf" scenes/room/room.gltf --res "$res" --integrator fg --spp 16 --seed 1 -o "$out/room_fg_defaults.exr" --quiet
echo "room,fg-defaults,spp=16,1,0,0,$(err "$out/room_fg_defaults.exr" "$out/room_ref_${res}.exr")" >> "$csv"
for w in $(windows room); do
  echo "room,fg-window,${w/,/:},1,0,0,$(err "$out/room_fg_defaults.exr" "$out/room_ref_${res}.exr" --window "$w,16,16")" >> "$csv"
done
}

bias=$out/fg_bias.csv
echo "scene,fg_seconds,relative_mean_difference,relative_rmse,indirect_relative_mean_difference" > "$bias"
part bias && for scene in cornell room stairs vinc3r-cornell; do
  file=$(scene_file $scene)
  ref=$out/${scene}_ref_${bias_res}.exr
  [ -f "$ref" ] || "$rf" "$file" --res "$bias_res" --spp "$ref_spp" --seed 999 -o "$ref" --quiet
  t=$("$rf" "$file" --res "$bias_res" --integrator fg --spp 16 --seed 1 -o "$out/img.exr" --quiet --json | secs)
  e=$(err "$out/img.exr" "$ref")
  ei=$(err "$out/img.exr" "$ref" --layer indirect)
  echo "$scene,$t,${e#*,},${e%,*},${ei#*,}" >> "$bias"
  if [ "$scene" = stairs ] && [ "$bias_res" = "$res" ]; then
    for w in $(windows stairs); do
      echo "stairs,fg-window,${w/,/:},1,$t,0,$(err "$out/img.exr" "$ref" --window "$w,16,16")" >> "$csv"
    done
  fi
done

memory=
part memory && memory=$("$rf" scenes/room/room.gltf --res 640x480 --integrator fg --spp 1 -o "$out/img.exr" --quiet --json |
  python3 -c 'import json,sys; j=json.load(sys.stdin); f=j["fg"]; print("%.1f,%.1f,%.1f" % (f["photon_map_bytes"] / 2**20, f["cache_bytes"] / 2**20, j["peak_memory_mib"]))')

plain=() edited=()
if part edit; then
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
for run in 1 2 3; do
  plain+=("$("$rf" scenes/cornell/cornell.gltf --res "$bias_res" --integrator fg --spp 16 -o "$tmp/plain.exr" --quiet --json | secs)")
  edited+=("$("$rf" scenes/cornell/cornell.gltf --res "$bias_res" --integrator fg --spp 16 --gather "$g" --edit "$tmp/k.cedit" -o "$tmp/edited.exr" --quiet --json | secs)")
done
fi

python3 - "$csv" "$bias" "$memory" "${plain[*]}" "${edited[*]}" "$out/fg_median.csv" > "$out/summary.txt" <<'PY'
import csv, math, statistics, sys
rows = list(csv.DictReader(open(sys.argv[1])))
med = statistics.median
# Medians over the runs of each (scene, integrator, setting), in ladder order.
groups = {}
for r in rows:
    if r["integrator"] in ("path", "fg"):
        groups.setdefault((r["scene"], r["integrator"], r["setting"]), []).append(r)
median = []
for (scene, integ, setting), rs in groups.items():
    median.append(dict(scene=scene, integrator=integ, setting=setting, runs=len(rs),
                       seconds=med(float(r["seconds"]) for r in rs), cpu=med(float(r["cpu_seconds"]) for r in rs),
                       rmse=med(float(r["relative_rmse"]) for r in rs), mean=med(float(r["relative_mean_difference"]) for r in rs)))
with open(sys.argv[6], "w") as f:
    f.write("scene,integrator,setting,runs,seconds,cpu_seconds,relative_rmse,relative_mean_difference\n")
    for m in median:
        f.write(f"{m['scene']},{m['integrator']},{m['setting']},{m['runs']},{m['seconds']:.4f},{m['cpu']:.4f},{m['rmse']:.6f},{m['mean']:.6f}\n")
print("error against time (relative RMSE of the beauty against the reference; medians over the runs):")
for m in median:
    print(f"  {m['scene']:8s} {m['integrator']:5s} {m['setting']:44s} wall {m['seconds']:7.2f} s  cpu {m['cpu']:7.2f} s  rmse {m['rmse']:.4f}  mean {m['mean']:+.4f}")
print("equal time, fg/path RMSE (the path tracer's RMSE scaled to fg's time from its nearest rung, slope -0.5):")
for scene in ("cornell", "room"):
    if not any(m["scene"] == scene for m in median): continue
    pt = [m for m in median if m["scene"] == scene and m["integrator"] == "path"]
    for f in (m for m in median if m["scene"] == scene and m["integrator"] == "fg"):
        ratio = {}
        for key in ("seconds", "cpu"):
            t = f[key]
            near = min(pt, key=lambda m: abs(math.log(m[key] / t)))
            ratio[key] = f["rmse"] / (near["rmse"] * math.sqrt(near[key] / t))
        print(f"  {scene:8s} {f['setting']:44s} by wall {ratio['seconds']:.2f}  by cpu {ratio['cpu']:.2f}  (target <= 0.5)")
bias_rows = list(csv.DictReader(open(sys.argv[2])))
whole = {r["scene"]: float(r["relative_rmse"]) for r in rows if r["integrator"] == "fg-defaults"}
whole.update({b["scene"]: float(b["relative_rmse"]) for b in bias_rows if b["scene"] == "stairs"})
for w in (r for r in rows if r["integrator"] == "fg-window"):
    print(f"  {w['scene']:8s} corner window {w['setting']}: RMSE {float(w['relative_rmse']):.4f} = {float(w['relative_rmse']) / whole[w['scene']]:.2f}x the image's (target <= 3)")
if bias_rows: print("bias (fg defaults, --spp 16, against the reference):")
for r in bias_rows:
    print(f"  {r['scene']:15s} mean {float(r['relative_mean_difference']):+.4f} (indirect {float(r['indirect_relative_mean_difference']):+.4f})  rmse {float(r['relative_rmse']):.4f}  {float(r['fg_seconds']):.2f} s")
if sys.argv[3]:
    pm, cache, peak = sys.argv[3].split(",")
    print(f"room 640x480: photon map {pm} MiB, cache {cache} MiB, process peak {peak} MiB (target < 2048)")
if sys.argv[4]:
    plain = med(map(float, sys.argv[4].split())); edited = med(map(float, sys.argv[5].split()))
    print(f"edit overhead (cornell fig2b, median of 3): {edited:.2f} s / {plain:.2f} s = {edited / plain:.2f}x (target <= 1.10)")
PY
cat "$out/summary.txt"
if part time && command -v gnuplot >/dev/null; then
  m=$out/fg_median.csv
  gnuplot <<GP
set terminal pngcairo size 1400,600
set output "$out/fg_error_vs_time.png"
set datafile separator ","
set logscale xy
set ylabel "relative RMSE vs the ${ref_spp}-spp path reference"
set key top right
set grid
set multiplot layout 1,2 title "fg and the path tracer at $res (medians of $runs interleaved runs)"
do for [col in "5 6"] {
  set xlabel (col eq "5" ? "wall time (s)" : "CPU time, user + system (s)")
  c = int(col)
  plot "< awk -F, '\$1==\"cornell\" && \$2==\"path\"' $m" using c:7 with linespoints pt 7 lc 1 title "cornell path", \
       "< awk -F, '\$1==\"cornell\" && \$2==\"fg\"' $m" using c:7 with linespoints pt 5 lc 2 title "cornell fg", \
       "< awk -F, '\$1==\"room\" && \$2==\"path\"' $m" using c:7 with linespoints pt 9 lc 3 title "room path", \
       "< awk -F, '\$1==\"room\" && \$2==\"fg\"' $m" using c:7 with linespoints pt 11 lc 4 title "room fg"
}
unset multiplot
GP
  echo "plot: $out/fg_error_vs_time.png"
fi
