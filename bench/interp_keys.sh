#!/usr/bin/env bash
# interp-keys and the animated shot (Makefile.shots over FRAMES). Usage: bench/interp_keys.sh BUILD_DIR OUT_DIR
# (from the repository root). Three parts, each against a baseline of the same run:
#  1. The anim walk (48 frames, keys 0 24 47, scenes/anim/edits/walk_keyed.json) through Makefile.shots with -j1 and
#     with -j2: wall times, and every output of the two runs compared byte for byte.
#  2. Ground truth per frame: the shot's preview (the interpolated edit, relit) against the spec applied directly at
#     that frame (apply-edit + compress-edits there, relit): the edit effect edited_indirect − indirect, its
#     relative RMSE and image-mean difference (the effect is positive here, so the mean difference is relative to
#     the mean |effect|); CSV and a gnuplot plot against the frame.
#  3. interp-keys' time per frame at TRES × TGATHER (default 320x240 × 16384) with two keys, against apply-edit +
#     compress-edits at that frame (what a key costs), medians of 3.
# SHOT_RES / SHOT_GATHER (default 128x72, 2048) size parts 1-2: the shared 2-core machine cannot run 96 full-size
# transports in a benchmark; FRAMES overrides the range.
set -euo pipefail
build=$1
out=$2
mkdir -p "$out"
res=${SHOT_RES:-128x72}
gather=${SHOT_GATHER:-2048}
frames=${FRAMES:-0-47}
keys="0 24 47"
scene=scenes/anim/anim.gltf
spec=scenes/anim/edits/walk_keyed.json
shot() {  # OUT_DIR JOBS
  make -s -f Makefile.shots BUILD="$build" OUT="$1" SCENE=anim FRAMES="$frames" KEYS="$keys" EDIT=walk_keyed \
    RES="$res" GATHER="$gather" KEEP=256 JOBS=2 -j"$2" shot >/dev/null
}
now() { date +%s.%N; }
# -- 1. the whole shot, -j1 and -j2
# Both runs write to the same folder (headers record command lines, output paths included), then move aside.
for j in 1 2; do
  rm -rf "$out/shot" "$out/j$j"
  t0=$(now); shot "$out/shot" "$j"; t1=$(now)
  mv "$out/shot" "$out/j$j"
  eval "wall_j$j=$(echo "$t1 - $t0" | bc)"
done
same=yes
for f in "$out"/j1/anim/*; do
  name=$(basename "$f")
  case "$name" in *.png|*.mp4) continue ;; esac  # images: the EXRs are compared; PNG/MP4 encoders add no data
  cmp -s "$f" "$out/j2/anim/$name" || { same=no; echo "differs: $name" >&2; }
done
transports=$(ls "$out"/j1/anim/f*.transport | wc -l)
# -- 2. ground truth per frame
d="$out/j1/anim"
csv="$out/interp_keys_frames.csv"
echo "frame,keys,rows,disoccluded_some,disoccluded_all,max_row_error,effect_relative_rmse,effect_relative_mean_difference" > "$csv"
effect() {  # relight EXR -> the edit effect as R,G,B
  oiiotool "$1" --ch edited_indirect.R,edited_indirect.G,edited_indirect.B --chnames R,G,B \
    "$1" --ch indirect.R,indirect.G,indirect.B --chnames R,G,B --sub -o "$2"
}
for t in $(awk -v frames="$frames" -v keys="$keys" -v interp=linear -f scripts/shot_frames.awk); do
  fp=${t%%:*}
  f=$((10#$fp))
  if [ -f "$d/f${fp}_interp.cedit" ]; then edit="$d/f${fp}_interp.cedit"; else edit="$d/k${fp}_walk_keyed.cedit"; fi
  "$build/apply-edit" "$scene" "$d/shot.gather" "$d/f$fp.transport" "$spec" -o "$out/direct.edit" --quiet
  "$build/compress-edits" "$out/direct.edit" -o "$out/direct.cedit" --quiet
  "$build/relight" "$scene" "$d/shot.gather" "$d/f$fp.transport" --edit "$out/direct.cedit" -o "$out/direct.exr" --quiet
  effect "$d/f${fp}_preview.exr" "$out/effect_interp.exr"
  effect "$out/direct.exr" "$out/effect_direct.exr"
  err=$("$build/image-error" "$out/effect_interp.exr" "$out/effect_direct.exr" --json)
  info=$("$build/inspect" "$edit" --json)
  python3 - "$f" "${t#*:}" "$err" "$info" >> "$csv" <<'PY'
import json, sys
frame, keys, err, info = sys.argv[1], sys.argv[2], json.loads(sys.argv[3]), json.loads(sys.argv[4])
h = info["files"][0]["header"]
i = h.get("interpolation", {})
print(f"{frame},{keys.replace('+', ' ')},{h.get('edited_rows', '')},{i.get('disoccluded_in_some_keys', 0)},"
      f"{i.get('disoccluded_in_all_keys', 0)},{i.get('max_row_error', 0):.3g},{err['relative_rmse']:.4g},"
      f"{err['relative_mean_difference']:.4g}")
PY
done
gnuplot <<EOF2
set terminal pngcairo size 800,400
set output "$out/interp_keys_frames.png"
set datafile separator ","
set key top right
set xlabel "frame (keys 0, 24, 47)"
set ylabel "edit effect error vs the spec applied at the frame"
set yrange [0:*]
plot "$csv" using 1:7 skip 1 with linespoints title "relative RMSE", \
     "$csv" using 1:(abs(\$8)) skip 1 with linespoints title "|mean difference| / mean effect"
EOF2
# -- 3. interp-keys at full size, two keys
tres=${TRES:-320x240}
tgather=${TGATHER:-16384}
t="$out/full"
mkdir -p "$t"
[ -f "$t/shot.gather" ] || "$build/precompute-transport" --make-gather "$scene" --gather "$tgather" -o "$t/shot.gather" --quiet
for f in 0 12 24; do
  [ -f "$t/f$f.transport" ] || "$build/precompute-transport" "$scene" "$t/shot.gather" --res "$tres" --frame $f -o "$t/f$f.transport" --quiet
done
for f in 0 24; do
  "$build/apply-edit" "$scene" "$t/shot.gather" "$t/f$f.transport" "$spec" -o "$t/k$f.edit" --quiet
  "$build/compress-edits" "$t/k$f.edit" -o "$t/k$f.cedit" --quiet
done
timing=$(python3 - "$build" "$t" "$scene" "$spec" <<'PY'
import json, statistics, subprocess, sys, time
build, t, scene, spec = sys.argv[1:]
def wall(cmd):
    t0 = time.perf_counter(); r = subprocess.run(cmd, check=True, capture_output=True, text=True); return time.perf_counter() - t0, r.stdout
interp, inner, load, write, key = [], [], [], [], []
for _ in range(3):
    s, o = wall([f"{build}/interp-keys", scene, f"{t}/shot.gather", f"{t}/f12.transport", f"{t}/k0.cedit", f"{t}/k24.cedit", "-o", f"{t}/f12.cedit", "--json"])
    j = json.loads(o)
    interp.append(s); inner.append(j["seconds"]); load.append(j["seconds_load"]); write.append(j["seconds_write"])
    a, _ = wall([f"{build}/apply-edit", scene, f"{t}/shot.gather", f"{t}/f12.transport", spec, "-o", f"{t}/d12.edit", "-q"])
    c, _ = wall([f"{build}/compress-edits", f"{t}/d12.edit", "-o", f"{t}/d12.cedit", "-q"])
    key.append(a + c)
m = statistics.median
print(f"{m(interp):.3f} {m(inner):.3f} {m(key):.3f} {m(load):.3f} {m(write):.3f}")
PY
)
read -r interp_wall interp_inner key_wall interp_load interp_write <<<"$timing"
summary="$out/summary.txt"
{
  echo "anim walk, FRAMES=$frames, KEYS=$keys, RES=$res, GATHER=$gather"
  echo "  whole shot: -j1 ${wall_j1} s, -j2 ${wall_j2} s (speed-up $(echo "scale=2; $wall_j1 / $wall_j2" | bc)x); transports computed: $transports"
  echo "  -j2 output bytes equal -j1: $same"
  echo "  per-frame ground truth: $csv (plot interp_keys_frames.png)"
  python3 - "$csv" <<'PY'
import csv, sys
rows = [r for r in csv.DictReader(open(sys.argv[1]))]
inb = [r for r in rows if " " in r["keys"]]
if inb:
    print(f"  in-between frames: worst relative RMSE {max(float(r['effect_relative_rmse']) for r in inb):.4f}, "
          f"worst |mean difference| {max(abs(float(r['effect_relative_mean_difference'])) for r in inb):.4f}")
ks = [r for r in rows if " " not in r["keys"]]
if ks:
    print(f"  key frames: worst relative RMSE {max(float(r['effect_relative_rmse']) for r in ks):.2e}")
PY
  echo "interp-keys at $tres x $tgather, two keys (anim frame 12 from keys 0 and 24), medians of 3:"
  echo "  interp-keys wall ${interp_wall} s: loading ${interp_load} s, interpolation ${interp_inner} s, writing ${interp_write} s; apply-edit + compress-edits at the frame ${key_wall} s;" \
       "ratio $(echo "scale=3; $interp_wall / $key_wall" | bc)"
} | tee "$summary"
