#!/usr/bin/env bash
# compress-edits: K against the edited image's error against cedit size against time, per storage (half / float),
# all against the uncompressed edit of the same run (relight --edit EDIT.edit, the sample-domain formula).
# Defaults: cornell at 320x240 with m = 16384 and the Fig. 2(b) hue edit; SCENE, RES, GATHER, SPEC and KS override
# (GATHER=65536 RES=640x480 is the paper's scale: a 7-minute transport, a 1 GB raw edit). Issue 5's targets: the
# edited indirect within 1% at K = 100; the Fig. 2(b) cedit at 640x480 x 65536 at most 7 MB; compress-edits at
# >= 50K rows/s per matrix at m = 65536. Usage: bench/edits.sh BUILD_DIR OUT_DIR (from the repository root).
set -euo pipefail
build=$1
out=$2
mkdir -p "$out"
scene=${SCENE:-cornell}
res=${RES:-320x240}
gather=${GATHER:-16384}
spec=${SPEC:-scenes/$scene/edits/fig2b_hue.json}
ks=${KS:-"10 25 50 100 200 400"}
file=scenes/$scene/$scene.gltf
tag="${scene}_${res}_${gather}"
[ -f "$out/$tag.gather" ] || "$build/precompute-transport" --make-gather "$file" --gather "$gather" -o "$out/$tag.gather" --quiet
[ -f "$out/$tag.transport" ] || "$build/precompute-transport" "$file" "$out/$tag.gather" --res "$res" -o "$out/$tag.transport" --quiet
"$build/apply-edit" "$file" "$out/$tag.gather" "$out/$tag.transport" "$spec" -o "$out/$tag.edit" --quiet
"$build/relight" "$file" "$out/$tag.gather" "$out/$tag.transport" --edit "$out/$tag.edit" -o "$out/${tag}_exact.exr" --quiet
raw_mib=$(python3 -c "import os; print(f'{os.path.getsize(\"$out/$tag.edit\") / 2**20:.1f}')")
# Baseline of the same run: opening and verifying the raw edit (inspect --verify reads and checksums every byte),
# the floor under any tool that reads it; median of 3.
verify_s=$(python3 - "$build/inspect" "$out/$tag.edit" <<'PY'
import statistics, subprocess, sys, time
t = []
for _ in range(3):
    t0 = time.perf_counter(); subprocess.run([sys.argv[1], "--verify", sys.argv[2]], check=True, capture_output=True)
    t.append(time.perf_counter() - t0)
print(f"{statistics.median(t):.4f}")
PY
)
csv="$out/edits.csv"
echo "scene,res,gather,storage,keep,rows,coefficients,cedit_bytes,seconds,rows_per_second,wall_seconds,verify_seconds,peak_mib,mean_row_error,max_row_error,image_relative_rmse" > "$csv"
for storage in half float; do
  for k in $ks; do
    cedit="$out/${tag}_${storage}_k$k.cedit"
    # Three runs (the machine is shared): the compression's and the tool's times are the medians.
    runs=()
    walls=()
    for run in 1 2 3; do
      t0=$(date +%s.%N)
      runs+=("$("$build/compress-edits" "$out/$tag.edit" --keep "$k" --storage "$storage" -o "$cedit" --quiet --json)")
      walls+=("$(python3 -c "print($(date +%s.%N) - $t0)")")
    done
    json=$(python3 - "${runs[@]}" <<'PY'
import json, statistics, sys
runs = [json.loads(r) for r in sys.argv[1:]]
median = statistics.median(r["seconds"] for r in runs)
print(json.dumps(next(r for r in runs if r["seconds"] == median)))
PY
)
    wall=$(python3 -c "import statistics, sys; print(statistics.median(map(float, sys.argv[1:])))" "${walls[@]}")
    "$build/relight" "$file" "$out/$tag.gather" "$out/$tag.transport" --edit "$cedit" -o "$out/${tag}_k$k.exr" --quiet
    err=$("$build/image-error" "$out/${tag}_k$k.exr" "$out/${tag}_exact.exr" --layer edited_indirect --json)
    python3 - "$scene" "$res" "$gather" "$storage" "$k" "$json" "$err" "$(stat -c %s "$cedit")" "$wall" "$verify_s" >> "$csv" <<'PY'
import json, sys
scene, res, gather, storage, k = sys.argv[1:6]
j, e, size = json.loads(sys.argv[6]), json.loads(sys.argv[7]), int(sys.argv[8])
wall, verify, peak = float(sys.argv[9]), float(sys.argv[10]), j["peak_memory_mib"]
print(f"{scene},{res},{gather},{storage},{k},{j['rows']},{j['coefficients']},{size},{j['seconds']:.4f},"
      f"{j['rows'] / j['seconds'] if j['seconds'] > 0 else 0:.0f},{wall:.3f},{verify:.4f},{peak:.0f},"
      f"{j['mean_row_error']:.5f},{j['max_row_error']:.5f},{e['relative_rmse']:.6f}")
PY
    rm -f "$out/${tag}_k$k.exr"
  done
done
python3 - "$csv" "$raw_mib" > "$out/summary.txt" <<'PY'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
base = {r["storage"]: r for r in rows if r["keep"] == "100"}
r0 = rows[0]
print(f"compress-edits bench: {r0['scene']} {r0['res']} m={r0['gather']}, {r0['rows']} edited rows, raw edit {sys.argv[2]} MiB;")
print("  error = relit edited indirect against the uncompressed edit; size and compression time as ratios against K=100")
print("  with the same storage; rows/s = edited rows (RGB rows of D) per second of compression (median of 3 runs), x3 per channel matrix;")
print(f"  wall = the whole tool (median of 3), against the baseline of the same run: inspect --verify of the raw edit, {float(r0['verify_seconds']):.3f} s")
print(f"  {'storage':>7} {'K':>5} {'KiB':>9} {'size/K100':>9} {'seconds':>8} {'t/K100':>7} {'rows/s':>8} {'ch-rows/s':>9} "
      f"{'wall':>6} {'/verify':>7} {'MiB':>6} {'mean row err':>12} {'image RMSE':>11}")
for r in rows:
    b = base.get(r["storage"], r)
    print(f"  {r['storage']:>7} {r['keep']:>5} {int(r['cedit_bytes']) / 1024:>9.1f} {int(r['cedit_bytes']) / int(b['cedit_bytes']):>9.2f} "
          f"{float(r['seconds']):>8.3f} {float(r['seconds']) / max(float(b['seconds']), 1e-9):>7.2f} {r['rows_per_second']:>8} "
          f"{3 * int(r['rows_per_second']):>9} {float(r['wall_seconds']):>6.2f} "
          f"{float(r['wall_seconds']) / max(float(r['verify_seconds']), 1e-9):>7.2f} {r['peak_mib']:>6} "
          f"{float(r['mean_row_error']):>12.4f} {float(r['image_relative_rmse']):>11.2e}")
PY
cat "$out/summary.txt"
if command -v gnuplot >/dev/null; then
  gnuplot <<GP
set terminal pngcairo size 1200,500
set output "$out/edits_error.png"
set datafile separator ","
set multiplot layout 1,2
set logscale xy
set ylabel "edited indirect: relative RMSE vs uncompressed"
set xlabel "K (coefficients per row)"
plot "< grep ',half,' $csv" using 5:16 with linespoints pt 7 title "half storage", \
     "< grep ',float,' $csv" using 5:16 with linespoints pt 5 title "float storage"
set xlabel "cedit size (bytes)"
plot "< grep ',half,' $csv" using 8:16 with linespoints pt 7 title "half storage", \
     "< grep ',float,' $csv" using 8:16 with linespoints pt 5 title "float storage"
unset multiplot
GP
  echo "plot: $out/edits_error.png"
fi
